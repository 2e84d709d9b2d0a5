// The memory a JSON input may take: nesting and the values held at once are bounded for every reader
// (lights, results, manifests), unknown keys are read without being built, a large lights file bakes
// in memory proportional to what is kept, and the streamed result is the DOM's text byte for byte.
#include <shprobe/bake.h>
#include <shprobe/error.h>
#include <shprobe/lights.h>
#include <shprobe/manifest.h>
#include <shprobe/result.h>
#include <shprobe/result_reader.h>

#include "json_strict.h"
#include "result_fixture.h"
#include "support.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

namespace shprobe {
namespace {

// `n` empty objects, comma-separated: 3 bytes a value.
std::string empty_objects(std::size_t n) {
    std::string out;
    out.reserve(3 * n);
    for (std::size_t i = 0; i < n; ++i) out += i ? ",{}" : "{}";
    return out;
}

template <class Parse>
std::string message_of(Parse parse) {
    try {
        parse();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        return e.what();
    }
    ADD_FAILURE() << "no error";
    return "";
}

const std::string values_cap = "more than " + std::to_string(detail::max_json_values) + " JSON values to hold at once";

// An unknown key is refused by name, however much it holds: its value is read, never built.
TEST(JsonBounds, AnUnknownKeyIsRefusedByNameWhateverItHolds) {
    const std::string bomb = "[" + empty_objects(2 * detail::max_json_values) + "]";
    const std::string lights = R"({"format": "shprobe.lights/1", "lights": [)";
    EXPECT_EQ(message_of([&] { parse_lights(lights + R"(], "extra": )" + bomb + "}", "l.json"); }),
              R"(lights: "l.json": /extra: unknown field for a shprobe.lights/1 document (known: format, probe_position, lights))");
    EXPECT_EQ(message_of([&] { parse_lights(lights + R"({"type": "ambient", "x": )" + bomb + "}]}", "l.json"); }),
              R"(lights: "l.json": /lights/0/x: unknown field for an ambient light)");
    EXPECT_NE(message_of([&] { parse_manifest(R"({"format": "shprobe.batch/1", "maps": [{"input": "a.exr", "extra": )" + bomb + "}]}", "m.json"); })
                  .find(R"(manifest: "m.json": /maps/0/extra: unknown field)"),
              std::string::npos);
    EXPECT_NE(message_of([&] { parse_manifest(R"({"format": "shprobe.batch/1", "maps": [{"input": "a.exr"}], "extra": )" + bomb + "}", "m.json"); })
                  .find(R"(manifest: "m.json": /extra: unknown field)"),
              std::string::npos);
    // A result's unknown keys are not refused (a later writer may add some): read, not built, and the
    // document is checked as if they were not there.
    const BakeResult r = test::sample_bake(2);
    std::string text = to_text(r);
    text.insert(text.find('{') + 1, R"("later": )" + bomb + ",");
    const ResultDocument d = parse_result(text, "r.json");
    EXPECT_EQ(d.order, 2);
}

// What a reader keeps is bounded: a bomb where a value is built is refused before it is built whole.
TEST(JsonBounds, ABombWhereAValueIsBuiltIsRefusedAtTheCap) {
    const std::string bomb = "[" + empty_objects(detail::max_json_values + 1) + "]";
    EXPECT_EQ(message_of([&] { parse_lights(R"({"format": "shprobe.lights/1", "lights": [], "probe_position": )" + bomb + "}", "l.json"); }),
              R"(lights: "l.json": /probe_position: )" + values_cap + " (keys counted); a JSON input may hold at most " +
                  std::to_string(detail::max_json_values));
    const std::string in_light = message_of([&] { parse_lights(R"({"format": "shprobe.lights/1", "lights": [{"type": "ambient", "color": )" + bomb + "}]}", "l.json"); });
    EXPECT_NE(in_light.find("/lights/0/color: " + values_cap), std::string::npos) << in_light;
    EXPECT_NE(message_of([&] { parse_result(R"({"format": "shprobe.sh/1", "options": )" + bomb + "}", "r.json"); }).find("result: \"r.json\": /options: " + values_cap),
              std::string::npos);
    const std::string in_map = message_of([&] { parse_manifest(R"({"format": "shprobe.batch/1", "maps": [{"input": "a.exr", "args": )" + bomb + "}]}", "m.json"); });
    EXPECT_NE(in_map.find("manifest: \"m.json\": /maps/0/args: " + values_cap), std::string::npos) << in_map;
    // Just under the cap is no error of the cap's.
    const std::string under = "[" + empty_objects(detail::max_json_values / 2) + "]";
    EXPECT_EQ(message_of([&] { parse_lights(R"({"format": "shprobe.lights/1", "lights": [], "probe_position": )" + under + "}", "l.json"); }).find(values_cap),
              std::string::npos);
}

// Nesting is bounded in what is skipped too, as in what is built.
TEST(JsonBounds, NestingIsBoundedInSkippedParts) {
    std::string deep(100, '[');
    deep += std::string(100, ']');
    EXPECT_NE(message_of([&] { parse_lights(R"({"format": "shprobe.lights/1", "lights": [], "extra": )" + deep + "}", "l.json"); })
                  .find("nested more than 64 levels deep"),
              std::string::npos);
    EXPECT_NE(message_of([&] { parse_result(R"({"format": "shprobe.sh/1", "later": )" + deep + "}", "r.json"); }).find("nested more than 64 levels deep"),
              std::string::npos);
}

// A peak-RSS bound of `mib` MiB for a Release build. Under AddressSanitizer the process also holds
// shadow memory, redzones round every allocation and a quarantine of freed blocks (a 200 000-light
// bake peaks near 1 GiB there), none of them shprobe's: the bound is then only a blow-up check.
long rss_bound_kib(long mib) {
#if defined(__SANITIZE_ADDRESS__)
    return 16 * mib * 1024;
#else
    return mib * 1024;
#endif
}

// The CLI refuses a 16 MiB unknown key of empty objects without building them.
TEST(JsonBounds, ABombUnderAnUnknownKeyIsRefusedInLittleMemory) {
    test::TempDir dir;
    const std::string lights = dir.file("bomb.json"), out = dir.file("out.json");
    {
        std::ofstream f(lights, std::ios::binary);
        f << R"({"format": "shprobe.lights/1", "lights": [], "extra": [)" << empty_objects((std::size_t{16} << 20) / 3) << "]}";
    }
    test::RunOptions run;
    run.own_peak_rss = true;
    const test::ProcessResult r = test::run_shprobe({"bake", "--lights", lights, "-o", out, "-q"}, run);
    EXPECT_EQ(r.exit_code, static_cast<int>(ExitCode::bad_input)) << r.err;
    EXPECT_NE(r.err.find("/extra: unknown field"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out));
    // 75 MiB here: its text (16 MiB), the process and the parser's buffers. The DOM of its 5.6
    // million objects took 590 MiB.
    EXPECT_LT(r.max_rss_kib, rss_bound_kib(128)) << "peak RSS " << r.max_rss_kib / 1024 << " MiB";
}

// A lights file of many lights bakes in memory proportional to what is kept (its text and some
// 100 bytes a light), not to a Light value and a DOM per light (some 2 KiB a light).
TEST(JsonBounds, ManyLightsBakeWithinAPeakRssBound) {
    test::TempDir dir;
    const std::string lights = dir.file("many.json"), out = dir.file("out.json");
    constexpr int n = 200000;
    {
        std::ofstream f(lights, std::ios::binary);
        f << R"({"format":"shprobe.lights/1","lights":[)";
        for (int i = 0; i < n; ++i)
            f << (i ? "," : "") << R"({"type":"point","position":[)" << (i % 97) + 1 << "," << (i % 89) - 44 << "," << (i % 83) - 41
              << R"(],"intensity":)" << (i % 7) + 1 << "}";
        f << "]}";
    }
    test::RunOptions run;
    run.own_peak_rss = true;
    run.timeout_seconds = 600;
    const test::ProcessResult r = test::run_shprobe({"bake", "--lights", lights, "--keep", "3", "-o", out, "-q"}, run);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::printf("[ lights   ] %d lights (%ju bytes): baked in %.1f s, peak RSS %ld MiB, result %ju bytes\n", n,
                static_cast<std::uintmax_t>(std::filesystem::file_size(lights)), r.seconds, r.max_rss_kib / 1024,
                static_cast<std::uintmax_t>(std::filesystem::file_size(out)));
    // 40 MiB here: 10 MiB of text, 100 bytes a light (20 MiB), the process. The DOM path (a Light
    // and a DOM per light) took 460 MiB.
    EXPECT_LT(r.max_rss_kib, rss_bound_kib(128)) << "peak RSS " << r.max_rss_kib / 1024 << " MiB";
    std::ifstream in(out, std::ios::binary);
    const nlohmann::json j = nlohmann::json::parse(in);
    EXPECT_EQ(j.at("lights").at("count"), n);
    EXPECT_EQ(j.at("lights").at("kept").size(), 3u);
    EXPECT_EQ(j.at("lights").at("folded").size(), static_cast<std::size_t>(n - 3));
}

// A random scene: every light type, names (some not ASCII, some with escapes), pins, falloffs.
std::string random_scene(std::mt19937& rng, int n) {
    std::uniform_real_distribution<double> u(-5, 5), pos(0.5, 3);
    const auto num = [&](double v) {
        char s[32];
        std::snprintf(s, sizeof s, "%.17g", v);
        return std::string(s);
    };
    const auto triple = [&](double a, double b, double c) { return "[" + num(a) + ", " + num(b) + ", " + num(c) + "]"; };
    const char* names[] = {"key", "rim \"light\"", "s\\t\u00e9", "\xe5\x85\x89", "tab\there"};
    std::string out = R"({"format": "shprobe.lights/1", "probe_position": [0.25, 0, -0.5], "lights": [)";
    for (int i = 0; i < n; ++i) {
        std::string l = "{";
        switch (rng() % 7) {
            case 0: l += R"("type": "directional", "direction": )" + triple(u(rng), u(rng), 1); break;
            case 1: l += R"("type": "point", "position": )" + triple(pos(rng), u(rng), u(rng)) + R"(, "range": )" + num(pos(rng) * 10); break;
            case 2:
                l += R"("type": "spot", "position": )" + triple(u(rng), pos(rng), u(rng)) + R"(, "constant": 1, "quadratic": 0.5, "outer_cone_angle": 0.9)";
                break;
            case 3: l += R"("type": "sphere", "position": )" + triple(pos(rng) + 2, u(rng), u(rng)) + R"(, "radius": 0.5)"; break;
            case 4: l += R"("type": "cone", "direction": )" + triple(1, u(rng), u(rng)) + R"(, "angle": 0.3)"; break;
            case 5: l += R"("type": "hemisphere", "sky_color": [0.2, 0.3, 1], "ground_color": [0.1, 0.1, 0])"; break;
            default: l += R"("type": "ambient")"; break;
        }
        if (l.find("hemisphere") == std::string::npos) l += R"(, "color": )" + triple(pos(rng), pos(rng), pos(rng));
        l += R"(, "intensity": )" + num(pos(rng) * 4);
        if (rng() % 3 == 0) l += R"(, "name": )" + nlohmann::json(names[rng() % 5]).dump();
        if (rng() % 9 == 0) l += R"(, "keep": true)";
        else if (rng() % 8 == 0) l += R"(, "fold": true)";
        out += (i ? ", " : "") + l + "}";
    }
    return out + "]}";
}

// The streamed result is the DOM's text (to_json, written by pretty_text) byte for byte, whether
// written whole (to_text) or a piece at a time (write_result).
TEST(JsonBounds, StreamedResultIsTheDomsTextOnRandomScenes) {
    test::TempDir dir;
    std::mt19937 rng(17);
    for (int trial = 0; trial < 12; ++trial) {
        const std::string lights = dir.file("scene" + std::to_string(trial) + ".json");
        const int n = trial == 0 ? 0 : trial == 1 ? 1 : static_cast<int>(rng() % 300) + 2;
        {
            std::ofstream f(lights, std::ios::binary);
            f << random_scene(rng, n);
        }
        BakeOptions o;
        o.lights = lights;
        o.keep = static_cast<int>(rng() % 6);
        o.order = 2 + static_cast<int>(rng() % 3);
        const BakeResult r = bake(o);
        const std::string dom = pretty_text(to_json(r));
        EXPECT_EQ(to_text(r), dom) << "trial " << trial;
        std::string pieces;
        write_result(r, [&](std::string_view piece) { pieces.append(piece); });
        EXPECT_EQ(pieces, dom) << "trial " << trial;
        // Read back, the kept lights are the file's objects.
        const nlohmann::json back = nlohmann::json::parse(dom);
        EXPECT_EQ(back.at("lights").at("count"), n);
        std::ifstream in(lights, std::ios::binary);
        const nlohmann::json scene = nlohmann::json::parse(in);
        for (const nlohmann::json& k : back.at("lights").at("kept")) EXPECT_EQ(k.at("light"), scene.at("lights").at(k.at("index").get<std::size_t>()));
    }
}

}  // namespace
}  // namespace shprobe
