// The command line end to end: files generated here, the real binary, its JSON parsed back.
#include <shprobe/bake.h>
#include <shprobe/error.h>
#include <shprobe/sha256.h>

#include <OpenImageIO/imageio.h>

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <regex>
#include <set>
#include <thread>

#include <sys/stat.h>
#include <unistd.h>

#include "support.h"

namespace shprobe {
namespace {

namespace fs = std::filesystem;
using test::run_shprobe;

constexpr int usage = static_cast<int>(ExitCode::usage);
constexpr int bad_input = static_cast<int>(ExitCode::bad_input);
constexpr int output_failed = static_cast<int>(ExitCode::output_failed);

using test::sky;

// What OpenImageIO reads back from a file, as the projector's input.
test::Image read_back(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    test::Image im;
    im.width = in->spec().width;
    im.height = in->spec().height;
    im.texels.resize(static_cast<std::size_t>(im.width) * im.height * 3);
    in->read_image(0, 0, 0, 3, OIIO::TypeFloat, im.texels.data());
    return im;
}

// A failed command must leave the output path as it was: absent, or with its old content.
void expect_failure(const std::vector<std::string>& args, int code, const std::string& fragment, const std::string& output) {
    const bool existed = fs::exists(output);
    const std::string before = existed ? test::read_text_file(output) : "";
    const test::ProcessResult r = run_shprobe(args);
    EXPECT_EQ(r.exit_code, code) << r.err;
    EXPECT_NE(r.err.find(fragment), std::string::npos) << "stderr: " << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
    EXPECT_EQ(r.err.rfind("shprobe: ", 0), 0u) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_EQ(fs::exists(output), existed);
    if (existed) {
        EXPECT_EQ(test::read_text_file(output), before);
    }
    // No temporary file left beside the output either.
    const fs::path dir = fs::path(output).parent_path();
    for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

TEST(Cli, BakesAnExrAndWritesTheDocumentedJson) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr"), out = dir.file("sky.json");
    test::write_image(map, sky(256, 128), {"half", "zip", 0, {}});
    const test::ProcessResult r = run_shprobe({"bake", map, "-o", out});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(r.out.empty());
    const nlohmann::json j = test::read_json_file(out);
    EXPECT_EQ(j.at("format"), "shprobe.sh/1");
    EXPECT_EQ(j.at("basis").at("order"), 2);
    EXPECT_EQ(j.at("basis").at("count"), 9);
    EXPECT_EQ(j.at("basis").at("condon_shortley_phase"), false);
    const nlohmann::json& file = j.at("source").at("files").at(0);
    EXPECT_EQ(file.at("path"), map);
    EXPECT_EQ(file.at("sha256"), sha256_file(map));
    EXPECT_EQ(file.at("width"), 256);
    EXPECT_EQ(file.at("pixel_type"), "half");
    EXPECT_EQ(j.at("source").at("layout"), "latlong");
    EXPECT_EQ(j.at("source").at("layout_decided_by"), "aspect ratio 2:1");
    EXPECT_EQ(j.at("diagnostics").at("texels"), 256 * 128);

    // The numbers: the same half texels through the library agree to rounding.
    const test::Image im = read_back(map);
    const SHCoefficients want = project_latlong(im.texels.data(), im.width, im.height, 2);
    const SHCoefficients got = test::coefficients_from_json(j.at("radiance"), 2);
    for (std::size_t i = 0; i < 9; ++i)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(got.values[i][c], want.values[i][c], 1e-13 * std::abs(want.values[0][c]));
    // Irradiance is Â_l times radiance, exactly as documented.
    const SHCoefficients irr = test::coefficients_from_json(j.at("irradiance"), 2);
    for (int l = 0; l <= 2; ++l)
        for (int m = -l; m <= l; ++m)
            for (int c = 0; c < 3; ++c) EXPECT_EQ(irr.at(l, m)[c], irradiance_factor(l) * got.at(l, m)[c]);
    // The sky is brighter above: L1−1 > 0; the order-2 irradiance never goes negative here.
    EXPECT_GT(got.at(1, -1)[0], 0);
    EXPECT_FALSE(j.at("diagnostics").at("min_irradiance").at("negative").get<bool>());
    EXPECT_GT(j.at("diagnostics").at("truncation").at("relative_rms").at(0).get<double>(), 0);
}

// 2048×1024 float RGB is 24 MiB: several bands of about 8 MiB, so the decode/projection pipeline runs.
TEST(Cli, WritesToStdoutWithDashAndIsByteIdenticalForAnyThreadCount) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr");
    test::write_image(map, sky(2048, 1024), {"float", "piz", 0, {}});
    const test::ProcessResult one = run_shprobe({"bake", map, "-o", "-", "--threads", "1", "--order", "6"});
    ASSERT_EQ(one.exit_code, 0) << one.err;
    EXPECT_TRUE(one.err.empty()) << one.err;
    EXPECT_EQ(nlohmann::json::parse(one.out).at("basis").at("count"), 49);
    for (const char* t : {"2", "3", "8", "0"}) {
        const test::ProcessResult r = run_shprobe({"bake", map, "-o", "-", "--threads", t, "--order", "6"});
        EXPECT_EQ(r.out, one.out) << "--threads " << t;
    }
}

TEST(Cli, DoublesReadBackExactly) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr"), out = dir.file("o.json");
    test::write_image(map, sky(64, 32));
    ASSERT_EQ(run_shprobe({"bake", map, "-o", out}).exit_code, 0);
    const nlohmann::json j = test::read_json_file(out);
    BakeOptions o;
    o.inputs = {map};
    const BakeResult r = bake(o);
    for (std::size_t i = 0; i < 9; ++i)
        for (int c = 0; c < 3; ++c) EXPECT_EQ(j.at("radiance").at(i).at(c).get<double>(), r.radiance.values[i][c]);
}

TEST(Cli, FrameOptionsAreAppliedAndRecorded) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr");
    test::write_image(map, sky(64, 32));
    const test::ProcessResult r = run_shprobe({"bake", map, "--yaw", "90", "--mirror-x", "--up", "z"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j.at("frame").at("yaw_degrees"), 90.0);
    EXPECT_EQ(j.at("frame").at("mirror_x"), true);
    EXPECT_EQ(j.at("frame").at("up"), "z");
    // M = U · X · R_y(90°): +Z → +X → −X → −X.
    const nlohmann::json m = j.at("frame").at("matrix");
    EXPECT_EQ(m.at(0).at(2).get<double>(), -1.0);
    // The sky's up (+Y) is now +Z: L10 carries what L1−1 carried.
    const nlohmann::json plain = nlohmann::json::parse(run_shprobe({"bake", map}).out);
    EXPECT_NEAR(j.at("radiance").at(2).at(0).get<double>(), plain.at("radiance").at(1).at(0).get<double>(), 1e-12);
}

TEST(Cli, NonFiniteTexelsFailByDefaultNamingCountAndFirstTexel) {
    test::TempDir dir;
    const std::string map = dir.file("nan.exr"), out = dir.file("nan.json");
    test::Image im = sky(64, 32);
    im.at(10, 4, 1) = std::numeric_limits<float>::quiet_NaN();
    im.at(3, 20, 0) = std::numeric_limits<float>::infinity();
    test::write_image(map, im);
    expect_failure({"bake", map, "-o", out}, bad_input, "2 non-finite texel value(s) (NaN or infinity), the first at texel (10, 4, G)", out);
    const test::ProcessResult r = run_shprobe({"bake", map, "-o", out, "--nonfinite", "zero"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("warning"), std::string::npos);
    const nlohmann::json j = test::read_json_file(out);
    EXPECT_EQ(j.at("diagnostics").at("nonfinite_texels"), 2);
    EXPECT_EQ(j.at("options").at("nonfinite"), "zero");
    ASSERT_EQ(run_shprobe({"bake", map, "-o", out, "--nonfinite", "clamp=100", "-q"}).exit_code, 0);
    EXPECT_EQ(test::read_json_file(out).at("options").at("nonfinite"), "clamp=100");
}

// An OpenEXR lat-long file (envmap attribute) follows Imf::LatLongMap: +X to the left of +Z, pixel
// centres on the seam and the poles. A bright patch left of centre lands in +L11.
TEST(Cli, OpenExrLatLongFileFollowsOpenExrsMapping) {
    test::TempDir dir;
    const std::string map = dir.file("env.exr");
    const int w = 128, h = 64;
    test::Image im = test::constant_image(w, h, 0.0f);
    for (int y = h / 2 - 3; y <= h / 2 + 3; ++y)
        for (int x = w / 4 - 3; x <= w / 4 + 3; ++x)  // a quarter turn left of centre: OpenEXR's +X
            for (int c = 0; c < 3; ++c) im.at(x, y, c) = 1;
    {
        auto out = OIIO::ImageOutput::create(map);
        OIIO::ImageSpec spec(w, h, 3, OIIO::TypeFloat);
        spec.attribute("textureformat", "LatLong Environment");
        ASSERT_TRUE(out->open(map, spec));
        ASSERT_TRUE(out->write_image(OIIO::TypeFloat, im.texels.data()));
        ASSERT_TRUE(out->close());
    }
    const test::ProcessResult r = run_shprobe({"bake", map, "-v"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("Imf::LatLongMap"), std::string::npos) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j.at("source").at("mapping").at("convention"), "openexr");
    EXPECT_EQ(j.at("source").at("layout_decided_by"), "OpenEXR envmap attribute (latlong)");
    const double l11 = j.at("radiance").at(3).at(0).get<double>(), l1m1 = j.at("radiance").at(1).at(0).get<double>(),
                 l10 = j.at("radiance").at(2).at(0).get<double>();
    EXPECT_GT(l11, 0);
    // The patch sits a fraction of a texel off OpenEXR's +X (its pixel grid includes the seam).
    EXPECT_LT(std::abs(l1m1), 0.05 * l11);
    EXPECT_LT(std::abs(l10), 0.05 * l11);
}

// A maketx copy of a shprobe-convention map is tagged "LatLong Environment": shprobe reads it in
// OpenEXR's convention, says so in one warning at normal verbosity and records what decided it;
// --latlong-convention shprobe gives the untagged original's coefficients, and openexr turns the
// original into the tagged copy's. The map is not symmetric, so the two conventions differ.
TEST(Cli, MaketxCopyWarnsOfItsConventionAndTheFlagOverridesIt) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr"), tx = dir.file("sky.tx");
    test::write_image(map, sky(128, 64), {"float", "zip", 0, {}});
    ASSERT_EQ(std::system(("maketx --envlatl '" + map + "' -o '" + tx + "' >/dev/null 2>&1").c_str()), 0) << "maketx";
    const auto bake = [](const std::vector<std::string>& args) {
        const test::ProcessResult r = run_shprobe(args);
        EXPECT_EQ(r.exit_code, 0) << r.err;
        return std::make_pair(r.err, nlohmann::json::parse(r.out));
    };
    const auto [original_err, original] = bake({"bake", map});
    EXPECT_TRUE(original_err.empty()) << original_err;
    EXPECT_EQ(original.at("source").at("mapping"), nlohmann::json({{"convention", "cells"}}));

    const auto [tagged_err, tagged] = bake({"bake", tx});
    EXPECT_EQ(std::count(tagged_err.begin(), tagged_err.end(), '\n'), 1) << tagged_err;
    EXPECT_NE(tagged_err.find("shprobe: warning: \"" + tx + "\": its textureformat \"LatLong Environment\" (maketx) declares OpenEXR's"),
              std::string::npos)
        << tagged_err;
    EXPECT_NE(tagged_err.find("--latlong-convention shprobe"), std::string::npos) << tagged_err;
    EXPECT_EQ(tagged.at("source").at("mapping").at("convention"), "openexr");
    EXPECT_EQ(tagged.at("source").at("mapping").at("decided_by"), "textureformat \"LatLong Environment\" (maketx)");
    EXPECT_NE(tagged.at("radiance"), original.at("radiance"));

    const auto [overridden_err, overridden] = bake({"bake", tx, "--latlong-convention", "shprobe"});
    EXPECT_TRUE(overridden_err.empty()) << overridden_err;
    EXPECT_EQ(overridden.at("source").at("mapping"), nlohmann::json({{"convention", "cells"}, {"decided_by", "--latlong-convention"}}));
    EXPECT_EQ(overridden.at("options").at("latlong_convention"), "shprobe");
    // The same texels in the same convention: the same sums, to the last bit.
    EXPECT_EQ(overridden.at("radiance"), original.at("radiance"));

    const auto [forced_err, forced] = bake({"bake", map, "--latlong-convention", "openexr"});
    EXPECT_TRUE(forced_err.empty()) << forced_err;
    EXPECT_EQ(forced.at("radiance"), tagged.at("radiance"));

    // Not a lat-long map: the flag has nothing to choose.
    const std::string cross = dir.file("cross.exr");
    test::write_image(cross, test::constant_image(64, 48, 1.0f));
    const test::ProcessResult refused = run_shprobe({"bake", cross, "--latlong-convention", "shprobe"});
    EXPECT_EQ(refused.exit_code, usage) << refused.err;
    EXPECT_NE(refused.err.find("--latlong-convention: only for lat-long maps; \"" + cross + "\" is a hcross map"), std::string::npos) << refused.err;
}

// Layouts through the CLI: the automatic decision is told with -v and recorded; six face files need
// --layout faces; warnings for data in a cross's blank regions go to stderr.
TEST(Cli, LayoutsAreDetectedReportedAndRecorded) {
    test::TempDir dir;
    test::Image cross = test::constant_image(64, 48, 1.0f);
    const std::string map = dir.file("cross.exr");
    test::write_image(map, cross);
    const test::ProcessResult r = run_shprobe({"bake", map, "-v"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("layout: hcross (aspect ratio 4:3)"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("top-left blank"), std::string::npos) << r.err;  // the constant fills the blanks too
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j.at("source").at("layout"), "hcross");
    EXPECT_EQ(j.at("source").at("face_size"), 16);
    EXPECT_EQ(j.at("source").at("blank_regions").size(), 6u);
    EXPECT_NEAR(j.at("radiance").at(0).at(0).get<double>(), 2 * std::sqrt(std::numbers::pi), 1e-12);

    std::vector<std::string> faces;
    for (const char* n : {"px", "nx", "py", "ny", "pz", "nz"}) {
        faces.push_back(dir.file(std::string(n) + ".exr"));
        test::write_image(faces.back(), test::constant_image(8, 8, 2.0f));
    }
    std::vector<std::string> args = {"bake"};
    args.insert(args.end(), faces.begin(), faces.end());
    const test::ProcessResult no_layout = run_shprobe(args);
    EXPECT_EQ(no_layout.exit_code, usage);
    EXPECT_NE(no_layout.err.find("--layout faces"), std::string::npos) << no_layout.err;
    args.push_back("--layout");
    args.push_back("faces");
    const test::ProcessResult six = run_shprobe(args);
    ASSERT_EQ(six.exit_code, 0) << six.err;
    const nlohmann::json k = nlohmann::json::parse(six.out);
    EXPECT_EQ(k.at("source").at("files").size(), 6u);
    EXPECT_EQ(k.at("source").at("files").at(5).at("face"), "-Z");
    EXPECT_NEAR(k.at("radiance").at(0).at(0).get<double>(), 4 * std::sqrt(std::numbers::pi), 1e-12);
    const test::ProcessResult placeholder = run_shprobe({"bake", dir.file("{face}.exr"), "-v"});
    ASSERT_EQ(placeholder.exit_code, 0) << placeholder.err;
    EXPECT_EQ(nlohmann::json::parse(placeholder.out).at("source").at("face_spelling"), "px nx py ny pz nz");

    const std::string square = dir.file("square.exr");
    test::write_image(square, test::constant_image(32, 32, 1.0f));
    const test::ProcessResult sq = run_shprobe({"bake", square});
    EXPECT_EQ(sq.exit_code, bad_input);
    EXPECT_NE(sq.err.find("--layout angular or --layout mirrorball"), std::string::npos) << sq.err;
    for (const char* disc : {"angular", "mirrorball"}) {
        const test::ProcessResult d = run_shprobe({"bake", square, "--layout", disc});
        ASSERT_EQ(d.exit_code, 0) << d.err;
        const nlohmann::json dj = nlohmann::json::parse(d.out);
        EXPECT_EQ(dj.at("source").at("layout"), disc);
        EXPECT_NEAR(dj.at("radiance").at(0).at(0).get<double>(), 2 * std::sqrt(std::numbers::pi), 1e-12);
    }
    const test::ProcessResult unknown = run_shprobe({"bake", square, "--layout", "sphere"});
    EXPECT_EQ(unknown.exit_code, usage);
    EXPECT_NE(unknown.err.find("unknown layout \"sphere\" (known: auto, latlong"), std::string::npos) << unknown.err;
    const test::ProcessResult rot = run_shprobe({"bake", map, "--face-rotate", "+Q=90"});
    EXPECT_EQ(rot.exit_code, usage);
    EXPECT_NE(rot.err.find("--face-rotate: unknown face \"+Q\""), std::string::npos) << rot.err;
}

TEST(Cli, NegativeTexelsAreReported) {
    test::TempDir dir;
    const std::string map = dir.file("neg.exr");
    test::Image im = sky(64, 32);
    im.at(1, 1, 0) = -2;
    test::write_image(map, im);
    const test::ProcessResult r = run_shprobe({"bake", map});
    ASSERT_EQ(r.exit_code, 0);
    EXPECT_EQ(nlohmann::json::parse(r.out).at("diagnostics").at("negative_texels"), 1);
}

TEST(Cli, BadInputIsOneLineWithExitCodeThreeAndNoOutput) {
    test::TempDir dir;
    const std::string out = dir.file("out.json");
    expect_failure({"bake", dir.file("missing.exr"), "-o", out}, bad_input, "missing.exr\": no such file", out);
    expect_failure({"bake", dir.path().string(), "-o", out}, bad_input, "is a directory", out);

    const std::string garbage = dir.file("garbage.exr");
    std::ofstream(garbage) << "this is not an OpenEXR file at all, just text pretending";
    expect_failure({"bake", garbage, "-o", out}, bad_input, "garbage.exr", out);

    // Large enough for several bands: the failure arrives while an earlier band is being projected.
    const std::string good = dir.file("good.exr");
    test::write_image(good, sky(2048, 1024), {"float", "zip", 0, {}});
    const std::string truncated = dir.file("truncated.exr");
    {
        const std::string bytes = test::read_text_file(good);
        std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() * 6 / 10);
    }
    for (const char* threads : {"1", "2", "4"})
        expect_failure({"bake", truncated, "-o", out, "--threads", threads}, bad_input, "truncated.exr", out);

    const std::string bomb = dir.file("bomb.hdr");
    std::ofstream(bomb, std::ios::binary) << "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 11000000 +X 22000000\n";
    expect_failure({"bake", bomb, "-o", out}, bad_input, "header claims 22000000x11000000 texels; the file holds", out);

    const std::string alpha = dir.file("alpha.exr");
    test::write_image(alpha, test::constant_image(64, 32, 1.0f, 1), {"float", "zip", 0, {"A"}});
    expect_failure({"bake", alpha, "-o", out}, bad_input, "has 1 channels (A)", out);

    const std::string odd = dir.file("odd.exr");
    test::write_image(odd, sky(64, 40));
    expect_failure({"bake", odd, "-o", out}, bad_input, "no layout has the size 64x40", out);
    expect_failure({"bake", odd, "-o", out, "--layout", "latlong"}, bad_input, "64x40 is not a 2:1 lat-long map", out);

    const std::string two = dir.file("two.exr");
    test::Image im2 = test::constant_image(64, 32, 1.0f, 2);
    test::write_image(two, im2, {"float", "zip", 0, {"Y", "A"}});
    expect_failure({"bake", two, "-o", out}, bad_input, "has 2 channels (Y, A)", out);

    const std::string fifo = dir.file("fifo.exr");
    ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
    expect_failure({"bake", fifo, "-o", out}, bad_input, "not a regular file", out);
}

TEST(Cli, UnreadableFileIsBadInput) {
    test::TempDir dir;
    const std::string map = dir.file("secret.exr");
    test::write_image(map, sky(64, 32));
    ASSERT_EQ(chmod(map.c_str(), 0), 0);
    // As root, permissions do not bind: run the bake as an unprivileged user instead.
    const int uid = geteuid() == 0 ? 65534 : -1;
    if (uid >= 0) {
        ASSERT_EQ(chmod(dir.path().c_str(), 0777), 0);
    }
    const test::ProcessResult r = run_shprobe({"bake", map, "-o", "-"}, uid);
    EXPECT_EQ(r.exit_code, bad_input) << r.err;
    EXPECT_NE(r.err.find("secret.exr\": Permission denied"), std::string::npos) << r.err;
}

TEST(Cli, AFailedBakeLeavesThePreviousOutputIntact) {
    test::TempDir dir;
    const std::string good = dir.file("good.exr"), out = dir.file("out.json");
    test::write_image(good, sky(64, 32));
    ASSERT_EQ(run_shprobe({"bake", good, "-o", out}).exit_code, 0);
    test::Image im = sky(64, 32);
    im.at(0, 0, 0) = std::numeric_limits<float>::quiet_NaN();
    const std::string bad = dir.file("bad.exr");
    test::write_image(bad, im);
    expect_failure({"bake", bad, "-o", out}, bad_input, "non-finite", out);
}

TEST(Cli, OutputErrorsHaveTheirOwnCode) {
    test::TempDir dir;
    const std::string good = dir.file("good.exr");
    test::write_image(good, sky(64, 32));
    fs::create_directory(dir.file("adir"));
    const test::ProcessResult r = run_shprobe({"bake", good, "-o", dir.file("adir")});
    EXPECT_EQ(r.exit_code, output_failed);
    EXPECT_NE(r.err.find("is a directory"), std::string::npos) << r.err;
    const test::ProcessResult r2 = run_shprobe({"bake", good, "-o", dir.file("no/such/dir/out.json")});
    EXPECT_EQ(r2.exit_code, output_failed);
    EXPECT_NE(r2.err.find("out.json"), std::string::npos) << r2.err;
}

// A FIFO (like /dev/null or /dev/stdout) is written through, not replaced by a regular file.
TEST(Cli, WritesThroughAFifoWithoutReplacingIt) {
    test::TempDir dir;
    const std::string map = dir.file("m.exr"), fifo = dir.file("out.fifo");
    test::write_image(map, sky(64, 32));
    ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
    std::string received;
    std::thread reader([&] { received = test::read_text_file(fifo); });
    const test::ProcessResult r = run_shprobe({"bake", map, "-o", fifo});
    reader.join();
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::is_fifo(fifo));
    EXPECT_EQ(nlohmann::json::parse(received).at("format"), "shprobe.sh/1");
}

TEST(Cli, UsageErrorsExitTwoAndNameTheFlag) {
    test::TempDir dir;
    const std::string out = dir.file("out.json");
    const std::string map = dir.file("m.exr");
    test::write_image(map, sky(64, 32));
    expect_failure({"bake", map, "-o", out, "--order", "99"}, usage, "--order", out);
    expect_failure({"bake", map, "-o", out, "--order", "-1"}, usage, "--order", out);
    expect_failure({"bake", map, "-o", out, "--nonfinite", "maybe"}, usage, "--nonfinite", out);
    expect_failure({"bake", map, "-o", out, "--nonfinite", "clamp=-1"}, usage, "--nonfinite", out);
    expect_failure({"bake", map, "-o", out, "--up", "x"}, usage, "--up", out);
    expect_failure({"bake", map, "-o", out, "--threads", "-2"}, usage, "--threads", out);
    expect_failure({"bake", map, "-o", out, "--bogus"}, usage, "--bogus", out);
    expect_failure({"bake", map, "-o", out, "--yaw", "north"}, usage, "--yaw", out);
    expect_failure({"bake", "-o", out}, usage, "MAP is required", out);
    expect_failure({"frobnicate"}, usage, "frobnicate", out);
    expect_failure({"bake", map, "-o", out, "-q", "-v"}, usage, "--quiet", out);
    expect_failure({"bake", map, "-o", out, "--threads", "100000"}, usage, "--threads", out);
    expect_failure({"bake", map, "-o", out, "--nonfinite", "clamp=1e39"}, usage, "--nonfinite", out);
    expect_failure({"bake", map, "-o", map}, usage, "is the input map", map);
}

TEST(Cli, HelpAndVersion) {
    const test::ProcessResult v = run_shprobe({"--version"});
    EXPECT_EQ(v.exit_code, 0);
    EXPECT_EQ(v.out.rfind("shprobe ", 0), 0u);
    const test::ProcessResult h = run_shprobe({"bake", "--help"});
    EXPECT_EQ(h.exit_code, 0);
    EXPECT_NE(h.out.find("--order"), std::string::npos);
}

// Whether `text` names `flag` as a whole flag: `flag` not followed by another flag character, so that
// "--preview-exposure" does not document "--preview" (a roff font change such as \fR may follow).
bool names_whole_flag(const std::string& text, const std::string& flag) {
    const auto is_flag_character = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_'; };
    for (std::size_t at = text.find(flag); at != std::string::npos; at = text.find(flag, at + 1)) {
        const std::size_t end = at + flag.size();
        if (end == text.size() || !is_flag_character(text[end])) return true;
    }
    return false;
}

TEST(Cli, NamesWholeFlagMatchesWholeFlagsOnly) {
    EXPECT_TRUE(names_whole_flag(".BI --preview \" FILE.png\"", "--preview"));
    EXPECT_TRUE(names_whole_flag("\\fB--preview\\fR", "--preview"));
    EXPECT_TRUE(names_whole_flag("at the end --preview", "--preview"));
    EXPECT_TRUE(names_whole_flag("--preview-exposure, then --preview", "--preview"));
    EXPECT_FALSE(names_whole_flag(".BI --preview-exposure \" EV\"", "--preview"));
    EXPECT_FALSE(names_whole_flag("--previews --preview2 --preview_x", "--preview"));
    EXPECT_FALSE(names_whole_flag("", "--preview"));
}

// Every long flag that --help shows is documented in the man page, as a whole flag.
// The command line's own mistakes, each in one line of shprobe's own: the nearest flag or command,
// what a number flag expects (an empty value is not 0), a short usage for a bare shprobe; -j is
// --jobs; the documented largest clamp is accepted; help fits 80 columns off a terminal.
TEST(Cli, CommandLineMistakesAreNamedWithTheFix) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr");
    test::write_image(map, sky(32, 16));
    const auto refused = [&](const std::vector<std::string>& args, const std::string& text) {
        const test::ProcessResult r = run_shprobe(args);
        EXPECT_EQ(r.exit_code, usage) << args.back() << ": " << r.err;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
        EXPECT_NE(r.err.find(text), std::string::npos) << r.err;
        EXPECT_TRUE(r.out.empty());
    };
    refused({"bake", map, "--ordr", "3"}, "shprobe: usage: bake: unknown option --ordr; did you mean --order? (see shprobe bake --help)");
    refused({"bake", map, "--exposur=1"}, "unknown option --exposur; did you mean --exposure?");
    refused({"bake", map, "--frobnicate"}, "unknown option --frobnicate (see shprobe bake --help)");
    refused({"rendr", "r.json"}, "unknown command \"rendr\"; did you mean render?");
    refused({"bake", map, "--order", "abc"}, "--order: expected a whole number (N), got \"abc\"");
    refused({"bake", map, "--yaw", "east"}, "--yaw: expected a number (DEGREES), got \"east\"");
    for (const char* f : {"--order", "--threads", "--keep", "--yaw", "--exposure", "--jobs", "--max-error"})
        refused({"bake", map, f, ""}, std::string(f) + ": expected ");
    refused({"compare", map, map, "--abs", ""}, "--abs: expected a number (A), got an empty value");
    refused({"bake", map, "-j", "2"}, "--jobs: only a batch");

    const test::ProcessResult bare = run_shprobe({});
    EXPECT_EQ(bare.exit_code, usage);
    EXPECT_EQ(bare.err.rfind("usage: shprobe bake MAP", 0), 0u) << bare.err;
    EXPECT_NE(bare.err.find("shprobe render RESULT"), std::string::npos) << bare.err;

    const std::string largest = "clamp=3.4028235e38";  // as documented, a little above FLT_MAX
    const test::ProcessResult clamped = run_shprobe({"bake", map, "--nonfinite", largest});
    ASSERT_EQ(clamped.exit_code, 0) << clamped.err;
    EXPECT_EQ(nlohmann::json::parse(clamped.out).at("options").at("nonfinite"), "clamp=3.4028234663852886e+38");
    refused({"bake", map, "--nonfinite", "clamp=3.4028236e38"}, "--nonfinite: clamp=V needs a number 0 <= V <= 3.4028235e38");

    for (const std::vector<std::string>& args : {std::vector<std::string>{"--help"}, {"bake", "--help"}, {"compare", "--help"}, {"render", "--help"}}) {
        const test::ProcessResult help = run_shprobe(args);
        std::istringstream lines(help.out);
        for (std::string line; std::getline(lines, line);) EXPECT_LE(line.size(), 80u) << args.front() << ": " << line;
    }
}

TEST(Cli, EveryLongFlagInHelpIsInTheManPage) {
    const std::string man = test::read_text_file(std::string(SHPROBE_SOURCE_DIR) + "/man/shprobe.1");
    ASSERT_FALSE(man.empty());
    // Roff escapes hyphens as \-; compare with them removed.
    const std::string plain = std::regex_replace(man, std::regex(R"(\\-)"), "-");
    std::set<std::string> flags;
    for (const std::vector<std::string>& args :
         {std::vector<std::string>{"--help"}, {"bake", "--help"}, {"compare", "--help"}, {"render", "--help"}}) {
        const test::ProcessResult help = run_shprobe(args);
        ASSERT_EQ(help.exit_code, 0) << args.front() << ": " << help.err;
        const std::regex flag(R"(--[a-z][a-z0-9-]*)");
        for (auto it = std::sregex_iterator(help.out.begin(), help.out.end(), flag); it != std::sregex_iterator(); ++it)
            flags.insert(it->str());
    }
    EXPECT_GT(flags.size(), 8u);
    for (const std::string& f : flags)
        EXPECT_TRUE(names_whole_flag(plain, f)) << f << " is not in man/shprobe.1 (as a whole flag)";
}

// Peak memory does not grow with the image: a map 16× larger (in texels) costs a few MiB more at most.
TEST(Streaming, PeakMemoryIsBoundedAsTheMapGrows) {
    test::TempDir dir;
    const std::string small = dir.file("small.exr"), large = dir.file("large.exr");
    test::write_image(small, test::constant_image(1024, 512, 1.0f), {"float", "zip", 0, {}});
    test::write_image(large, test::constant_image(4096, 2048, 1.0f), {"float", "zip", 0, {}});
    test::RunOptions alone;
    alone.own_peak_rss = true;  // shprobe's own peak, not this process's resident set at fork
    const test::ProcessResult a = run_shprobe({"bake", small, "--threads", "2"}, alone);
    const test::ProcessResult b = run_shprobe({"bake", large, "--threads", "2"}, alone);
    ASSERT_EQ(a.exit_code, 0) << a.err;
    ASSERT_EQ(b.exit_code, 0) << b.err;
    const long raw_growth_kib = (4096L * 2048 - 1024L * 512) * 12 / 1024;  // 90 MiB of float RGB
    const long rss_growth_kib = b.max_rss_kib - a.max_rss_kib;
    RecordProperty("rss_small_kib", std::to_string(a.max_rss_kib));
    RecordProperty("rss_large_kib", std::to_string(b.max_rss_kib));
    // Two bands of about 8 MiB and OpenEXR's line buffers (a few MiB at these widths), measured from a
    // small launcher so that the figures are shprobe's alone. Holding the image would add all 90 MiB;
    // half of it separates the two with room for allocator noise.
    EXPECT_LT(rss_growth_kib, raw_growth_kib / 2) << a.max_rss_kib << " KiB -> " << b.max_rss_kib << " KiB";
    // And the large furnace is still exact.
    const nlohmann::json j = nlohmann::json::parse(b.out);
    EXPECT_NEAR(j.at("radiance").at(0).at(0).get<double>(), 2 * std::sqrt(std::numbers::pi), 1e-12 * 3.55);
}

}  // namespace
}  // namespace shprobe

namespace shprobe {
namespace {

// -v says which channels were decoded and how many bytes of float texels, counted band by band: the
// extra channels of a file with AOVs are not among them.
TEST(Cli, VerboseSaysWhichChannelsAndHowManyBytesWereDecoded) {
    test::TempDir dir;
    test::Image im;
    im.width = 512;
    im.height = 256;
    im.channels = 6;
    im.texels.assign(static_cast<std::size_t>(512) * 256 * 6, 0.5f);
    const std::string path = dir.file("aovs.exr");
    test::write_image(path, im, {"float", "zip", 0, {"A", "B", "G", "R", "Z", "N.x"}});
    const test::ProcessResult r = test::run_shprobe({"bake", path, "-o", dir.file("out.json"), "-v"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    // 512 × 256 texels × 3 channels × 4 bytes = 1.5 MiB.
    EXPECT_NE(r.err.find("read: " + quote(path) + ": channels R, G, B of the file's 6: 1.5 MiB of float texels decoded"), std::string::npos)
        << r.err;
}

}  // namespace
}  // namespace shprobe
