// Analytical lights: the cost of folding N lights into the SH at bake time, and the point of doing so:
// the cost of evaluating the stored coefficients at render time does not depend on N.
//
//   FoldLights/N/K         fold_lights() of an in-memory scene of N lights (ranking + closed-form
//                          projection to order K + the sum), K = 8 as a default bake (order 2 and the
//                          bands up to 8 for the truncation estimate), K = 2 with --no-truncation-estimate;
//   EvaluateIrradiance/N   the stored order-2 irradiance of that scene (folded at order 8, truncated, as
//                          a bake stores it) evaluated at 4096 directions, per evaluation.
//
// The scene: a fixed mix of point (50 %), spot (20 %), directional (20 %) and sphere (10 %) lights at
// pseudo-random positions and directions (numbers of 2 significant digits, as the JSON writes them).
//
//   bench_lights --write-scene FILE N   writes that scene of N lights as shprobe.lights/1 JSON (for
//                                       the CLI figure: `shprobe bake --lights FILE`, parse included).
#include <shprobe/lights.h>
#include <shprobe/sh.h>

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace {

// A number as the JSON holds it (2 significant digits, so that 1 000 000 lights fit in the 64 MiB a
// lights file may hold), and its text.
struct Number {
    double value;
    std::string text;
};
Number rounded(double v) {
    char s[32];
    std::snprintf(s, sizeof s, "%.2g", v);
    return {std::strtod(s, nullptr), s};
}

struct GeneratedScene {
    shprobe::LightScene scene;
    std::vector<std::string> json;  // each light's object
    // The shprobe.lights/1 document of those lights.
    std::string text() const {
        std::string out = R"({"format":"shprobe.lights/1","probe_position":[0,0,0],"lights":[)";
        for (std::size_t i = 0; i < json.size(); ++i) out.append(i ? "," : "").append(json[i]);
        return out + "\n]}\n";
    }
};

GeneratedScene generate(int n) {
    GeneratedScene g;
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> pos(-50, 50), unit(-1, 1), bright(1, 100);
    auto triple = [&](std::uniform_real_distribution<double>& d, shprobe::Vec3& v, std::string& text) {
        const Number x = rounded(d(rng)), y = rounded(d(rng)), z = rounded(d(rng));
        v = {x.value, y.value, z.value};
        text = "[" + x.text + "," + y.text + "," + z.text + "]";
    };
    auto direction = [&](shprobe::Vec3& v, std::string& text) {
        do triple(unit, v, text);
        while (v.x * v.x + v.y * v.y + v.z * v.z < 0.01);
    };
    for (int i = 0; i < n; ++i) {
        shprobe::Light l;
        l.index = i;
        std::string p, d, json;
        const Number intensity = rounded(bright(rng));
        l.intensity = intensity.value;
        const int kind = i % 10;
        if (kind < 5) {
            l.type = shprobe::LightType::point;
            triple(pos, l.position, p);
            json = R"({"type":"point","position":)" + p + R"(,"intensity":)" + intensity.text + "}";
        } else if (kind < 7) {
            l.type = shprobe::LightType::spot;
            triple(pos, l.position, p);
            direction(l.direction, d);
            l.direction = shprobe::normalized(l.direction);
            json = R"({"type":"spot","position":)" + p + R"(,"direction":)" + d + R"(,"intensity":)" + intensity.text + "}";
        } else if (kind < 9) {
            l.type = shprobe::LightType::directional;
            direction(l.direction, d);
            l.direction = shprobe::normalized(l.direction);
            const Number irradiance = rounded(intensity.value / 100);  // lux, beside candela at 1–70 m
            l.intensity = irradiance.value;
            json = R"({"type":"directional","direction":)" + d + R"(,"intensity":)" + irradiance.text + "}";
        } else {
            l.type = shprobe::LightType::sphere;
            triple(pos, l.position, p);
            l.radius = 0.5;
            json = R"({"type":"sphere","position":)" + p + R"(,"radius":0.5,"intensity":)" + intensity.text + "}";
        }
        // A light at the probe's own position would be refused by the parser: left out (so a scene
        // may hold a few lights fewer than asked for).
        if (l.type != shprobe::LightType::directional && l.position.x == 0 && l.position.y == 0 && l.position.z == 0) continue;
        g.json.push_back(std::move(json));
    }
    g.scene = shprobe::parse_lights(g.text(), "generated");
    return g;
}

const shprobe::LightScene& scene_of(int n) {
    static std::map<int, GeneratedScene> scenes;
    auto it = scenes.find(n);
    if (it == scenes.end()) it = scenes.emplace(n, generate(n)).first;
    return it->second.scene;
}

void FoldLights(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    const int order = static_cast<int>(state.range(1));
    const shprobe::LightScene& scene = scene_of(n);
    for (auto _ : state) {
        shprobe::FoldedLights f = shprobe::fold_lights(scene, shprobe::SHCoefficients(order), 0.7, 0.3, 0);
        benchmark::DoNotOptimize(f.coefficients.values.data());
    }
    state.counters["lights/s"] = benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(FoldLights)
    ->ArgsProduct({{1, 100, 10000, 1000000}, {2, 8}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(0.3);

void EvaluateIrradiance(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    const shprobe::FoldedLights f = shprobe::fold_lights(scene_of(n), shprobe::SHCoefficients(8), 0.7, 0.3, 0);
    const shprobe::SHCoefficients irradiance = shprobe::irradiance_from_radiance(f.coefficients.truncated(2));
    std::vector<shprobe::Vec3> dirs;
    std::mt19937 rng(7);
    std::normal_distribution<double> g;
    for (int i = 0; i < 4096; ++i) dirs.push_back(shprobe::normalized({g(rng), g(rng), g(rng)}));
    for (auto _ : state) {
        double sum = 0;
        for (const shprobe::Vec3& d : dirs) sum += shprobe::evaluate(irradiance, d)[0];
        benchmark::DoNotOptimize(sum);
    }
    state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(dirs.size()));
    state.counters["ns/eval"] =
        benchmark::Counter(static_cast<double>(dirs.size()) * 1e-9, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(EvaluateIrradiance)->Arg(1)->Arg(1000000)->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
    if (argc == 4 && std::strcmp(argv[1], "--write-scene") == 0) {
        const GeneratedScene g = generate(std::atoi(argv[3]));
        std::ofstream out(argv[2], std::ios::binary);
        out << g.text();
        return out ? 0 : 1;
    }
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
