// The pipeline commands end to end through the binary: `compare`, `bake --check` / `--update-golden`,
// manifests and --export. Outputs are parsed, never matched with a regex.
#include <shprobe/error.h>
#include <shprobe/exports.h>
#include <shprobe/sha256.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include <sys/stat.h>
#include <unistd.h>

#include "support.h"

namespace shprobe {
namespace {

namespace fs = std::filesystem;
using test::run_shprobe;
using ordered = nlohmann::ordered_json;

constexpr int usage = static_cast<int>(ExitCode::usage);
constexpr int bad_input = static_cast<int>(ExitCode::bad_input);
constexpr int differ = static_cast<int>(ExitCode::comparison_failed);

using test::sky;

using test::write_text_file;

// A baked result, plus ways to edit copies of it.
class Pipeline : public ::testing::Test {
protected:
    void SetUp() override {
        map = dir.file("sky.exr");
        test::write_image(map, sky(64, 32));
        golden = dir.file("golden.json");
        ASSERT_EQ(run_shprobe({"bake", map, "-o", golden, "--order", "4"}).exit_code, 0);
        doc = ordered::parse(test::read_text_file(golden));
    }
    std::string edited(const std::string& name, const std::function<void(ordered&)>& edit) {
        ordered copy = doc;
        edit(copy);
        const std::string path = dir.file(name);
        write_text_file(path, copy.dump(2));
        return path;
    }
    test::TempDir dir;
    std::string map, golden;
    ordered doc;
};

TEST_F(Pipeline, CompareEqualResultsMatch) {
    const test::ProcessResult r = run_shprobe({"compare", golden, edited("same.json", [](ordered&) {})});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.out.rfind("MATCH", 0), 0u) << r.out;
    EXPECT_TRUE(r.err.empty()) << r.err;
    const test::ProcessResult q = run_shprobe({"compare", golden, golden, "-q"});
    EXPECT_EQ(q.exit_code, 0);
    EXPECT_TRUE(q.out.empty());
}

TEST_F(Pipeline, CompareListsExactlyTheCoefficientsOutsideTheTolerance) {
    const double l00 = doc["radiance"][0][1].get<double>();
    const std::string near = edited("near.json", [&](ordered& d) { d["radiance"][5][1] = d["radiance"][5][1].get<double>() + 1e-7 * l00; });
    // Outside the default 1e-9 · |L00|, inside 1e-6 · |L00|.
    test::ProcessResult r = run_shprobe({"compare", golden, near, "--json"});
    ASSERT_EQ(r.exit_code, differ) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j.at("format"), "shprobe.compare/1");
    EXPECT_FALSE(j.at("match").get<bool>());
    ASSERT_EQ(j.at("coefficients").size(), 1u);
    const nlohmann::json& row = j.at("coefficients").at(0);
    EXPECT_EQ(row.at("index"), 5);
    EXPECT_EQ(row.at("l"), 2);
    EXPECT_EQ(row.at("m"), -1);
    EXPECT_EQ(row.at("channel"), "g");
    EXPECT_EQ(run_shprobe({"compare", golden, near, "--rel", "1e-6"}).exit_code, 0);
    EXPECT_EQ(run_shprobe({"compare", golden, near, "--abs", "1e-6"}).exit_code, 0);  // 1e-7 · L00 < 1e-6 here
    ASSERT_LT(1e-7 * l00, 1e-6);
    // The table names the same row on stdout.
    r = run_shprobe({"compare", golden, near});
    EXPECT_EQ(r.exit_code, differ);
    EXPECT_NE(r.out.find("MISMATCH: 1 of 75 values outside tolerance"), std::string::npos) << r.out;
}

TEST_F(Pipeline, TheIrradianceMetricForgivesTinyHighBands) {
    // 2e-3 · L00 more in L40: the coefficient metric sees 2e-3 relative; the irradiance barely moves,
    // Â_4 = π/24 and |Y40| ≤ 0.85 giving |ΔE| ≤ 2.2e-4 · L00, against E ≥ 0.3 · L00 for this sky.
    const double l00 = doc["radiance"][0][0].get<double>();
    const std::string high = edited("high.json", [&](ordered& d) {
        d["radiance"][20][0] = d["radiance"][20][0].get<double>() + 2e-3 * l00;
        d["irradiance"][20][0] = d["irradiance"][20][0].get<double>() + 2e-3 * l00 * irradiance_factor(4);
    });
    EXPECT_EQ(run_shprobe({"compare", golden, high, "--rel", "1e-3"}).exit_code, differ);
    EXPECT_EQ(run_shprobe({"compare", golden, high, "--rel", "3e-3"}).exit_code, 0);
    const test::ProcessResult r = run_shprobe({"compare", golden, high, "--rel", "1e-3", "--metric", "irradiance", "--json"});
    EXPECT_EQ(r.exit_code, 0) << r.out;
    const double worst = nlohmann::json::parse(r.out).at("max_rel_difference").get<double>();
    EXPECT_GT(worst, 1e-5);
    EXPECT_LT(worst, 1e-3);
    EXPECT_EQ(run_shprobe({"compare", golden, high, "--rel", "1e-5", "--metric", "irradiance"}).exit_code, differ);
}

TEST_F(Pipeline, MetadataDifferencesFailUnlessIgnored) {
    const std::string other = edited("cs.json", [](ordered& d) { d["colorspace"]["name"] = "ACEScg"; });
    test::ProcessResult r = run_shprobe({"compare", golden, other, "--json"});
    EXPECT_EQ(r.exit_code, differ);
    const nlohmann::json j = nlohmann::json::parse(r.out);
    ASSERT_EQ(j.at("metadata").size(), 1u);
    EXPECT_EQ(j.at("metadata").at(0).at("field"), "colorspace.name");
    EXPECT_EQ(run_shprobe({"compare", golden, other, "--ignore", "colorspace"}).exit_code, 0);
    EXPECT_EQ(run_shprobe({"compare", golden, other, "--ignore", "frame,colorspace"}).exit_code, 0);

    // A different order fails; ignored, the common bands are compared.
    const std::string order2 = dir.file("order2.json");
    ASSERT_EQ(run_shprobe({"bake", map, "-o", order2}).exit_code, 0);
    EXPECT_EQ(run_shprobe({"compare", golden, order2}).exit_code, differ);
    EXPECT_EQ(run_shprobe({"compare", golden, order2, "--ignore", "order"}).exit_code, 0);
}

TEST_F(Pipeline, CompareRefusesWhatIsNotAResult) {
    struct Case {
        std::string name, text, fragment;
    };
    const std::vector<Case> cases = {
        {"syntax.json", "{\"format\": ", "parse error at line 1"},
        {"version.json", R"({"format": "shprobe.sh/2"})", "unsupported format version \"shprobe.sh/2\""},
        {"lights.json", R"({"format": "shprobe.lights/1", "lights": []})", "not a shprobe result"},
        {"short.json", "", "parse error"},
    };
    for (const Case& c : cases) {
        const std::string path = dir.file(c.name);
        write_text_file(path, c.text);
        const test::ProcessResult r = run_shprobe({"compare", golden, path});
        EXPECT_EQ(r.exit_code, bad_input) << c.name;
        EXPECT_NE(r.err.find("result: " + quote(path) + ": "), std::string::npos) << r.err;
        EXPECT_NE(r.err.find(c.fragment), std::string::npos) << r.err;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
        EXPECT_TRUE(r.out.empty()) << r.out;
    }
    const std::string bad = edited("nan.json", [](ordered& d) { d["radiance"][3][2] = "x"; });
    const test::ProcessResult r = run_shprobe({"compare", bad, golden});
    EXPECT_EQ(r.exit_code, bad_input);
    EXPECT_NE(r.err.find("/radiance/3/2: expected a finite number"), std::string::npos) << r.err;
    EXPECT_EQ(run_shprobe({"compare", golden, dir.file("missing.json")}).exit_code, bad_input);
    EXPECT_EQ(run_shprobe({"compare", golden, dir.path().string()}).exit_code, bad_input);

    // Unreadable: as root permissions do not bind, so the compare runs as an unprivileged user.
    const std::string locked = dir.file("locked.json");
    fs::copy_file(golden, locked);
    ASSERT_EQ(chmod(locked.c_str(), 0), 0);
    const int uid = geteuid() == 0 ? 65534 : -1;
    if (uid >= 0) {
        ASSERT_EQ(chmod(dir.path().c_str(), 0777), 0);
        ASSERT_EQ(chmod(golden.c_str(), 0644), 0);
    }
    const test::ProcessResult locked_run = run_shprobe({"compare", golden, locked}, uid);
    EXPECT_EQ(locked_run.exit_code, bad_input) << locked_run.err;
    EXPECT_NE(locked_run.err.find("cannot open: Permission denied"), std::string::npos) << locked_run.err;
}

TEST_F(Pipeline, CompareUsageErrors) {
    EXPECT_EQ(run_shprobe({"compare", golden}).exit_code, usage);
    const test::ProcessResult r = run_shprobe({"compare", golden, golden, "--ignore", "colour"});
    EXPECT_EQ(r.exit_code, usage);
    EXPECT_NE(r.err.find("--ignore: unknown field \"colour\""), std::string::npos) << r.err;
    EXPECT_EQ(run_shprobe({"compare", golden, golden, "--rel", "-1"}).exit_code, usage);
    EXPECT_EQ(run_shprobe({"compare", golden, golden, "--metric", "pixels"}).exit_code, usage);
}

TEST_F(Pipeline, BakeCheckPassesFailsAndUpdatesOnPurpose) {
    // Matching: exit 0 and nothing on stdout (no -o: the result is not written).
    test::ProcessResult r = run_shprobe({"bake", map, "--order", "4", "--check", golden});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(r.out.empty());

    // A different bake: exit 5, the table on stderr, the golden file untouched.
    const std::string before = test::read_text_file(golden);
    const std::string actual = dir.file("actual.json");
    r = run_shprobe({"bake", map, "--order", "4", "--yaw", "45", "--check", golden, "-o", actual});
    EXPECT_EQ(r.exit_code, differ) << r.err;
    EXPECT_NE(r.err.find("frame.yaw_degrees"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("MISMATCH"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("shprobe: check: " + quote(map) + ": the result differs from " + quote(golden)), std::string::npos) << r.err;
    EXPECT_EQ(test::read_text_file(golden), before);
    EXPECT_EQ(test::read_json_file(actual).at("frame").at("yaw_degrees"), 45.0);  // -o is still written
    // Within a tolerance that ignores the frame, the irradiance still differs by far more than 1 %.
    EXPECT_EQ(run_shprobe({"bake", map, "--order", "4", "--yaw", "45", "--check", golden, "--check-ignore", "frame", "--check-metric",
                           "irradiance", "--check-rel", "0.01"})
                  .exit_code,
              differ);

    // --update-golden rewrites it with exactly the new result; it and --check are one or the other.
    EXPECT_EQ(run_shprobe({"bake", map, "--order", "4", "--check", golden, "--update-golden", golden}).exit_code, usage);
    EXPECT_EQ(test::read_text_file(golden), before);
    r = run_shprobe({"bake", map, "--order", "4", "--yaw", "45", "--update-golden", golden});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("check: " + quote(golden) + ": updated"), std::string::npos) << r.err;
    EXPECT_EQ(test::read_text_file(golden), test::read_text_file(actual));
    EXPECT_EQ(run_shprobe({"bake", map, "--order", "4", "--yaw", "45", "--check", golden}).exit_code, 0);

    // A missing golden is bad input; --update-golden creates it; --update-golden needs its path.
    const std::string fresh = dir.file("fresh.json");
    EXPECT_EQ(run_shprobe({"bake", map, "--check", fresh}).exit_code, bad_input);
    EXPECT_FALSE(fs::exists(fresh));
    EXPECT_EQ(run_shprobe({"bake", map, "--update-golden", fresh}).exit_code, 0);
    EXPECT_EQ(test::read_json_file(fresh).at("format"), "shprobe.sh/1");
    EXPECT_EQ(run_shprobe({"bake", map, "--update-golden"}).exit_code, usage);
    EXPECT_EQ(run_shprobe({"bake", map, "--update-golden", map}).exit_code, usage);  // never overwrite the map
    // --check never writes the golden, even when -o names it: the golden is an input of the check.
    const std::string golden_before = test::read_text_file(golden);
    r = run_shprobe({"bake", map, "--order", "4", "--check", golden, "-o", golden});
    EXPECT_EQ(r.exit_code, usage) << r.err;
    EXPECT_NE(r.err.find("is the golden of --check"), std::string::npos) << r.err;
    EXPECT_EQ(test::read_text_file(golden), golden_before);
}

TEST_F(Pipeline, ManifestMapsCarryTheirOwnOutputsAndFlags) {
    fs::create_directories(dir.path() / "set");
    test::write_image(dir.file("set/noon.exr"), sky(32, 16));
    const std::string manifest = dir.file("set/maps.json");
    write_text_file(manifest, R"({"format": "shprobe.batch/1", "maps": [
        {"input": "noon.exr"},
        {"input": "noon.exr", "output": "turned/noon90.json", "args": ["--yaw", "90", "--order", "3"]}]})");
    const std::string out = dir.file("out");
    const test::ProcessResult r = run_shprobe({"bake", "--manifest", manifest, "--output-dir", out, "--mirror-x"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json plain = test::read_json_file(out + "/noon.json");
    const nlohmann::json turned = test::read_json_file(out + "/turned/noon90.json");
    EXPECT_EQ(plain.at("source").at("files").at(0).at("path"), dir.file("set/noon.exr"));  // relative to the manifest
    EXPECT_EQ(plain.at("frame").at("yaw_degrees"), 0.0);
    EXPECT_EQ(plain.at("frame").at("mirror_x"), true);  // the command line's flags apply to every map
    EXPECT_EQ(turned.at("frame").at("yaw_degrees"), 90.0);
    EXPECT_EQ(turned.at("frame").at("mirror_x"), true);
    EXPECT_EQ(turned.at("basis").at("order"), 3);
}

TEST_F(Pipeline, BadManifestsAreRefusedBeforeAnythingIsBaked) {
    struct Case {
        std::string name, text, fragment;
    };
    const std::string entry = R"({"input": ")" + map + R"("})";
    const std::vector<Case> cases = {
        {"escape.json", R"({"format": "shprobe.batch/1", "maps": [{"input": "sky.exr", "output": "../x.json"}]})", "/maps/0/output: expected a relative file path"},
        {"absolute.json", R"({"format": "shprobe.batch/1", "maps": [{"input": "sky.exr", "output": "/tmp/x.json"}]})", "/maps/0/output"},
        {"args.json", R"({"format": "shprobe.batch/1", "maps": [{"input": "sky.exr", "args": ["--jobs", "2"]}]})", "/maps/0/args"},
        {"policy.json", R"({"format": "shprobe.batch/1", "maps": [{"input": "sky.exr", "args": ["--nonfinite", "maybe"]}]})", "/maps/0: --nonfinite"},
        {"unknown.json", R"({"format": "shprobe.batch/1", "maps": [{"input": "sky.exr", "flags": []}]})", "/maps/0/flags: unknown field"},
        {"duplicate.json", R"({"format": "shprobe.batch/1", "maps": [{"input": "sky.exr", "input": "sky.exr"}]})", "/maps/0/input: duplicate key"},
        {"format.json", R"({"format": "shprobe.batch/2", "maps": []})", "/format: expected \"shprobe.batch/1\""},
        {"empty.json", R"({"format": "shprobe.batch/1", "maps": []})", "/maps: no maps"},
        {"five.json", R"({"format": "shprobe.batch/1", "maps": [{"input": ["a", "b", "c", "d", "e"]}]})", "/maps/0/input: expected a path, or an array of six"},
        {"syntax.json", R"({"format": "shprobe.batch/1", "maps": [)", "parse error at line 1"},
    };
    const std::string out = dir.file("out");
    for (const Case& c : cases) {
        const std::string path = dir.file(c.name);
        write_text_file(path, c.text);
        const test::ProcessResult r = run_shprobe({"bake", "--manifest", path, "--output-dir", out});
        EXPECT_EQ(r.exit_code, bad_input) << c.name << ": " << r.err;
        EXPECT_NE(r.err.find("manifest: " + quote(path) + ": "), std::string::npos) << r.err;
        EXPECT_NE(r.err.find(c.fragment), std::string::npos) << c.name << ": " << r.err;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
        EXPECT_FALSE(fs::exists(out)) << c.name;
    }
    EXPECT_EQ(run_shprobe({"bake", "--manifest", dir.file("escape.json")}).exit_code, usage);  // needs --output-dir
}

TEST_F(Pipeline, ExportsAreWrittenBesideTheResultExactlyAsTheLibraryMakesThem) {
    const std::string out = dir.file("sky.json");
    std::vector<std::string> args = {"bake", map, "-o", out};
    for (ExportFormat f : all_export_formats) args.insert(args.end(), {"--export", to_string(f)});
    args.insert(args.end(), {"--export", "rh-matrix=" + dir.file("matrices.json")});
    EXPECT_EQ(run_shprobe(args).exit_code, usage);  // rh-matrix twice
    args.resize(args.size() - 2);
    ASSERT_EQ(run_shprobe(args).exit_code, 0);
    const nlohmann::json j = test::read_json_file(out);
    const SHCoefficients radiance = test::coefficients_from_json(j.at("radiance"), 2);
    for (ExportFormat f : all_export_formats) {
        const std::string path = dir.file("sky" + default_export_suffix(f));
        ASSERT_TRUE(fs::exists(path)) << path;
        EXPECT_EQ(test::read_text_file(path), export_text(f, radiance, {"sky.json", j.at("colorspace").at("name").get<std::string>()})) << path;
    }
    // An explicit path; and the errors.
    ASSERT_EQ(run_shprobe({"bake", map, "-o", out, "--export", "unity=" + dir.file("u.json")}).exit_code, 0);
    EXPECT_TRUE(fs::exists(dir.file("u.json")));
    EXPECT_EQ(run_shprobe({"bake", map, "--export", "glsl"}).exit_code, usage);  // no -o to name it after
    EXPECT_EQ(run_shprobe({"bake", map, "-o", out, "--export", "unreal"}).exit_code, usage);
    EXPECT_EQ(run_shprobe({"bake", map, "-o", out, "--order", "1", "--export", "glsl"}).exit_code, usage);
    EXPECT_EQ(run_shprobe({"bake", map, "--output-dir", dir.file("b"), "--export", "glsl=x.glsl"}).exit_code, usage);
    EXPECT_EQ(run_shprobe({"bake", map, "-o", out, "--export", "glsl=" + map}).exit_code, usage);  // never overwrite the map
}

// JSON inputs may be pipes (`--lights <(make_lights)`), read once (the recorded hash is of the bytes
// read); a FIFO that nothing writes to is refused after a wait, never waited on for ever.
TEST_F(Pipeline, LightsFromAPipeAndAFifoWithNoWriter) {
    const std::string lights = std::string(SHPROBE_SOURCE_DIR) + "/testdata/lights_seed.json";
    const std::string fifo = dir.file("lights.fifo");
    ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
    std::thread writer([&] {
        std::ofstream out(fifo, std::ios::binary);  // blocks until shprobe opens the FIFO
        out << test::read_text_file(lights);
    });
    test::RunOptions o;
    o.timeout_seconds = 60;
    const test::ProcessResult r = run_shprobe({"bake", "--lights", fifo, "-o", "-", "-q"}, o);
    writer.join();
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out).at("lights").at("file").at("sha256"), sha256_file(lights));

    const std::string silent = dir.file("silent.fifo");
    ASSERT_EQ(mkfifo(silent.c_str(), 0600), 0);
    const test::ProcessResult s = run_shprobe({"bake", "--lights", silent, "-o", dir.file("never.json")}, o);
    EXPECT_FALSE(s.timed_out);
    EXPECT_EQ(s.exit_code, bad_input) << s.err;
    EXPECT_NE(s.err.find("lights: " + quote(silent) + ": a FIFO that nothing wrote to for 10 s"), std::string::npos) << s.err;
    EXPECT_FALSE(fs::exists(dir.file("never.json")));
}

// --skip-unchanged cannot hash a FIFO without eating what the bake must read: the map is baked again,
// from the bytes the FIFO delivers, and the result is the same as from the regular file.
TEST_F(Pipeline, SkipUnchangedWithLightsFromAFifoBakesAgain) {
    const std::string lights = std::string(SHPROBE_SOURCE_DIR) + "/testdata/lights_seed.json";
    const std::string out = dir.file("lit.json");
    test::RunOptions o;
    o.timeout_seconds = 60;
    ASSERT_EQ(run_shprobe({"bake", "--lights", lights, "-o", out, "-q"}, o).exit_code, 0);
    const nlohmann::json first = nlohmann::json::parse(test::read_text_file(out));
    const std::string fifo = dir.file("lights.fifo");
    ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
    std::thread writer([&] {
        std::ofstream w(fifo, std::ios::binary);
        w << test::read_text_file(lights);
    });
    const test::ProcessResult r = run_shprobe({"bake", "--lights", fifo, "-o", out, "--skip-unchanged", "-v"}, o);
    writer.join();
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_FALSE(r.timed_out);
    EXPECT_NE(r.err.find("is not a regular file (a pipe cannot be read twice), baking"), std::string::npos) << r.err;
    EXPECT_EQ(first.at("irradiance"), nlohmann::json::parse(test::read_text_file(out)).at("irradiance"));
}

}  // namespace
}  // namespace shprobe
