// The projection kernel on in-memory float rows: texels per second against order and threads.
#include <shprobe/bake.h>
#include <shprobe/projection.h>

#include <benchmark/benchmark.h>

#include <random>
#include <vector>

namespace {

std::vector<float> random_map(int w, int h) {
    std::vector<float> px(static_cast<std::size_t>(w) * h * 3);
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0, 4);
    for (float& v : px) v = u(rng);
    return px;
}

shprobe::RowBand band_of(const std::vector<float>& px, int w, int first, int rows) {
    shprobe::RowBand b;
    b.first_row = first;
    b.rows = rows;
    b.end_column = w;
    b.channels = 3;
    b.row_stride = static_cast<std::size_t>(w) * 3;
    b.data = px.data() + static_cast<std::size_t>(first) * b.row_stride;
    return b;
}

// One core: the row kernel alone over a 4096-wide map's rows (geometry built once, outside the loop).
void RowKernel(benchmark::State& state) {
    const int order = static_cast<int>(state.range(0));
    const int w = 4096, h = 64;
    const std::vector<float> px = random_map(w, h);
    const shprobe::LatLongGeometry geo(w, 2048, order);
    shprobe::RowKernel kernel(geo);
    std::vector<double> out(static_cast<std::size_t>(3 * shprobe::coefficient_count(order)));
    const shprobe::RowBand band = band_of(px, w, 0, h);
    for (auto _ : state) {
        for (int r = 0; r < h; ++r) {
            shprobe::RowBand b = band;
            b.first_row = 0;
            kernel.project_row(b, r, {}, out.data());
        }
        benchmark::DoNotOptimize(out.data());
    }
    state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(w) * h);
    state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(w) * h * 12);
    state.counters["Mtexel/s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(RowKernel)->DenseRange(1, 8)->Arg(16)->Unit(benchmark::kMillisecond);

// The whole projector (workers, compensated row sums) on a 4096×2048 map held in memory.
void Projector(benchmark::State& state) {
    const int order = static_cast<int>(state.range(0));
    const int workers = static_cast<int>(state.range(1));
    const int w = 4096, h = 2048;
    static const std::vector<float> px = random_map(w, h);
    for (auto _ : state) {
        shprobe::LatLongProjector p(w, h, order, workers);
        for (int y = 0; y < h; y += 64) p.submit(band_of(px, w, y, 64));
        benchmark::DoNotOptimize(p.result());
    }
    state.counters["Mtexel/s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(Projector)->Args({2, 0})->Args({2, 1})->Args({2, 2})->Args({8, 0})->Args({8, 2})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
