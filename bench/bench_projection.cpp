// The projection on in-memory float rows: texels per second against order and threads.
//
//   RowKernel/N          the row kernel alone on one core (geometry built once, outside the loop);
//   Geometry/N/R         the exact texel-integral tables of a 4096×2048 map (LatLongGeometry), with
//                        the row factors (R = 1) or the column factors alone (R = 0);
//   Projector/N/T        the whole LatLongProjector on a 4096×2048 map, as a bake uses it: built inside
//                        the timed loop (geometry, T − 1 worker threads), fed bands of the height the
//                        bake's reader hands out (8 MiB of float RGB: 160 rows), compensated row sums,
//                        result(). T is the number of threads that project: the caller plus T − 1
//                        workers (T = 1: the caller alone). The same work on any T. Its CPU column is
//                        the CPU time of every thread (so T = 2 costing no more CPU than T = 1 shows
//                        that the threads add no work, whatever the machine's load).
//   ProjectorHot/N/T     the same with every band in cache, as a just-decoded band is in a bake.
//   RowKernel/N/…/threads:2  the row kernel on two threads at once, each on rows of its own.
//   CubeProjector/F/N/G/T  the CubeProjector on six F×F float RGB faces fed one after another in
//                        the bake reader's bands, at order N, on T threads, with the face grid's geometry kept for all six faces
//                        (G = 1, the default up to 2287-texel faces) or computed for each (G = 0).
//
// After the runs it prints a table of Projector/N/T and ProjectorHot/N/T in Mtexel/s with the
// speed-up of 2 threads over 1 (and writes it to --table FILE as markdown); with
// --benchmark_repetitions it takes the medians.
#include <shprobe/bake.h>
#include <shprobe/cube.h>
#include <shprobe/disc.h>
#include <shprobe/projection.h>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "testing.h"  // src/: the cube geometry-table switch

namespace {

constexpr int map_width = 4096, map_height = 2048;

std::vector<float> random_map(int w, int h) {
    std::vector<float> px(static_cast<std::size_t>(w) * h * 3);
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0, 4);
    for (float& v : px) v = u(rng);
    return px;
}

const std::vector<float>& shared_map() {
    static const std::vector<float> px = random_map(map_width, map_height);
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

// The rows of a band of the bake's reader for a float RGB map of width w (ReadOptions::band_bytes,
// a multiple of 32 rows: PIZ's chunk).
int bake_band_rows(int w) {
    const std::size_t rows = shprobe::ReadOptions{}.band_bytes / (static_cast<std::size_t>(w) * 3 * sizeof(float));
    return std::max(32, static_cast<int>(rows / 32 * 32));
}

void RowKernel(benchmark::State& state) {
    const int order = static_cast<int>(state.range(0));
    const int w = map_width, h = 64;
    const std::vector<float> px = random_map(w, h);
    const shprobe::LatLongGeometry geo(w, map_height, order);
    shprobe::RowKernel kernel(geo);
    std::vector<double> out(static_cast<std::size_t>(3 * shprobe::coefficient_count(order)));
    const shprobe::RowBand band = band_of(px, w, 0, h);
    for (auto _ : state) {
        for (int r = 0; r < h; ++r) kernel.project_row(band, r, {}, out.data());
        benchmark::DoNotOptimize(out.data());
    }
    state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(w) * h);
    state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(w) * h * 12);
    state.counters["Mtexel/s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(RowKernel)->DenseRange(1, 8)->Arg(16)->Unit(benchmark::kMillisecond);
// The same kernel on 1 and 2 threads at once, each on rows of its own (Mtexel/s counts both).
BENCHMARK(RowKernel)->Arg(2)->Arg(8)->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);

// Geometry/N/1: every table, the row factors too, in the constructor (RowFactors::now);
// Geometry/N/0: the column factors alone (RowFactors::on_demand: what is left before the first band,
// the rows being computed by the threads that project them).
void Geometry(benchmark::State& state) {
    const int order = static_cast<int>(state.range(0));
    const auto rows = state.range(1) ? shprobe::RowFactors::now : shprobe::RowFactors::on_demand;
    for (auto _ : state) {
        const shprobe::LatLongGeometry geo(map_width, map_height, order, shprobe::LatLongConvention::cells, rows);
        benchmark::DoNotOptimize(geo.row_factor(map_height - 1, order, order));
    }
}
BENCHMARK(Geometry)->ArgsProduct({{2, 8}, {0, 1}})->Unit(benchmark::kMillisecond);

// N = 1 … 8, each with T = 1 and then T = 2 right after it: the two runs that a speed-up compares are
// measured next to each other (this machine kind's per-core speed drifts over tens of seconds).
void orders_then_threads(benchmark::internal::Benchmark* b) {
    for (int order = 1; order <= 8; ++order)
        for (int threads = 1; threads <= 2; ++threads) b->Args({order, threads});
}

// Projects the map once per iteration, on `threads` = the caller + threads − 1 workers. With
// `same_band`, every band is the same block of memory (the map's first rows, handed out as each band
// in turn), as in a bake, where a band has just been decoded and is still in the cache when it is
// projected; otherwise the bands stream the 100 MB map from main memory.
void project_map(benchmark::State& state, bool same_band) {
    const int order = static_cast<int>(state.range(0));
    const int threads = static_cast<int>(state.range(1));
    const int w = map_width, h = map_height, rows = bake_band_rows(w);
    const std::vector<float>& px = shared_map();
    for (auto _ : state) {
        shprobe::LatLongProjector p(w, h, order, threads - 1);
        for (int y = 0; y < h; y += rows) {
            shprobe::RowBand b = band_of(px, w, same_band ? 0 : y, std::min(rows, h - y));
            b.first_row = y;
            p.submit(b);
        }
        benchmark::DoNotOptimize(p.result());
    }
    state.counters["Mtexel/s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}

void Projector(benchmark::State& state) { project_map(state, false); }
BENCHMARK(Projector)->Apply(orders_then_threads)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// ProjectorHot/N/T: the same with every band in cache.
void ProjectorHot(benchmark::State& state) { project_map(state, true); }
BENCHMARK(ProjectorHot)->Apply(orders_then_threads)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// CubeProjector/F/N/G/T: six faces of F×F texels (random, in memory), fed face after face in the
// bands of the bake's reader (8 MiB: whole 256² faces, 672 rows of a 1024² one) as face files
// arrive, projected on T threads (the caller and
// T − 1 workers, the projector built inside the timed loop); G = 0 computes the face grid's geometry
// for every face and vertex row instead of keeping it. T = 1 and T = 2 are measured next to each other.
void CubeProjector(benchmark::State& state) {
    const int f = static_cast<int>(state.range(0)), order = static_cast<int>(state.range(1));
    const int threads = static_cast<int>(state.range(3)), rows = bake_band_rows(f);
    const std::size_t limit = shprobe::detail::set_cube_geometry_table_limit(state.range(2) ? shprobe::cube_geometry_table_bytes : 0);
    const std::vector<float> px = random_map(f, f);
    std::array<shprobe::Mat3, 6> frames;
    for (int i = 0; i < 6; ++i) frames[static_cast<std::size_t>(i)] = shprobe::standard_face_frame(i);
    for (auto _ : state) {
        shprobe::CubeProjector p(f, order, frames, shprobe::CubeGrid::cells, {}, threads - 1);
        for (int face = 0; face < 6; ++face)
            for (int y = 0; y < f; y += rows) {
                const shprobe::CubeProjector::FaceRows band{face, band_of(px, f, y, std::min(rows, f - y))};
                p.submit(std::span(&band, 1));
            }
        benchmark::DoNotOptimize(p.result());
    }
    shprobe::detail::set_cube_geometry_table_limit(limit);
    state.counters["Mtexel/s"] = benchmark::Counter(6.0 * f * f * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
void cube_then_threads(benchmark::internal::Benchmark* b) {
    for (int f : {256, 1024})
        for (int order : {2, 8})
            for (int g : {1, 0})
                for (int threads = 1; threads <= 2; ++threads) b->Args({f, order, g, threads});
}
BENCHMARK(CubeProjector)
    ->Apply(cube_then_threads)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();

// DiscProjector/mirror:M/size:S/order:N/threads:T: the DiscProjector on an S×S disc image (M = 0 the
// angular probe, 1 the mirror ball; random float RGB), order N, on T threads (the caller + T − 1
// workers), built inside the timed loop and fed bands of the bake's height for an S-wide float RGB map,
// every band the same memory (in cache, as a just-decoded band). Mtexel/s counts the S² texels of the
// image (the disc is π/4 of them); T = 1 and T = 2 run next to each other; the CPU column is every
// thread's.
void DiscProjector(benchmark::State& state) {
    const auto mapping = state.range(0) ? shprobe::DiscMapping::mirrorball : shprobe::DiscMapping::angular;
    const int s = static_cast<int>(state.range(1)), order = static_cast<int>(state.range(2));
    const int threads = static_cast<int>(state.range(3)), rows = bake_band_rows(s);
    const std::vector<float> px = random_map(s, std::min(s, rows));
    for (auto _ : state) {
        shprobe::DiscProjector p(s, order, mapping, threads - 1);
        for (int y = 0; y < s; y += rows) {
            shprobe::RowBand b = band_of(px, s, 0, std::min(rows, s - y));  // every band the same memory, as a just-decoded band
            b.first_row = y;
            p.submit(b);
        }
        benchmark::DoNotOptimize(p.result());
    }
    state.counters["Mtexel/s"] = benchmark::Counter(static_cast<double>(s) * s * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
void disc_cases(benchmark::internal::Benchmark* b) {
    b->ArgNames({"mirror", "size", "order", "threads"});
    for (int mirror : {0, 1})
        for (int size : {1024, 4096})
            for (int order : {2, 8})
                for (int threads : {1, 2}) b->Args({mirror, size, order, threads});
}
BENCHMARK(DiscProjector)
    ->Apply(disc_cases)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();

// Collects the Projector runs (wall-clock seconds per iteration) while the console reporter prints.
class TableReporter : public benchmark::ConsoleReporter {
public:
    std::map<std::pair<int, int>, double> seconds, hot;  // (order, threads) → s per map
    void ReportRuns(const std::vector<Run>& runs) override {
        ConsoleReporter::ReportRuns(runs);
        for (const Run& r : runs) {
            const std::string name = r.benchmark_name();
            int order = 0, threads = 0;
            // With --benchmark_repetitions, the median of the repetitions; else the one run.
            if (r.run_type == Run::RT_Aggregate ? r.aggregate_name != "median" : r.run_type != Run::RT_Iteration) continue;
            if (std::sscanf(name.c_str(), "Projector/%d/%d", &order, &threads) == 2)
                seconds[{order, threads}] = r.GetAdjustedRealTime() * 1e-3;  // the unit is ms
            else if (std::sscanf(name.c_str(), "ProjectorHot/%d/%d", &order, &threads) == 2)
                hot[{order, threads}] = r.GetAdjustedRealTime() * 1e-3;
        }
    }
};

}  // namespace

int main(int argc, char** argv) {
    std::string table_path;
    std::vector<char*> args;
    for (int i = 0; i < argc; ++i) {
        if (std::strncmp(argv[i], "--table=", 8) == 0)
            table_path = argv[i] + 8;
        else
            args.push_back(argv[i]);
    }
    int n = static_cast<int>(args.size());
    benchmark::Initialize(&n, args.data());
    TableReporter reporter;
    benchmark::RunSpecifiedBenchmarks(&reporter);
    benchmark::Shutdown();
    if (reporter.seconds.empty()) return 0;

    const double mtexels = static_cast<double>(map_width) * map_height * 1e-6;
    std::string table =
        "| order | bands in cache: 1 thread (Mtexel/s) | 2 threads | speed-up | map in memory: 1 thread (Mtexel/s) | 2 threads | speed-up |\n"
        "|---|---|---|---|---|---|---|\n";
    const auto cells = [&](const std::map<std::pair<int, int>, double>& m, int order) {
        const auto one = m.find({order, 1}), two = m.find({order, 2});
        if (one == m.end() || two == m.end()) return std::string(" – | – | – |");
        char c[96];
        std::snprintf(c, sizeof c, " %.0f | %.0f | %.2f |", mtexels / one->second, mtexels / two->second, one->second / two->second);
        return std::string(c);
    };
    for (int order = 1; order <= 8; ++order) table += "| " + std::to_string(order) + " |" + cells(reporter.hot, order) + cells(reporter.seconds, order) + "\n";
    std::printf("\nProjector, %dx%d map, bands of %d rows (threads = the caller + threads - 1 workers):\n%s", map_width, map_height,
                bake_band_rows(map_width), table.c_str());
    if (!table_path.empty()) std::ofstream(table_path) << table;
    return 0;
}
