// Analytical lights: closed forms against lights drawn into lat-long maps, limits, selection, errors.
#include <shprobe/bake.h>
#include <shprobe/error.h>
#include <shprobe/latlong.h>
#include <shprobe/lights.h>

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>

#include "support.h"

namespace shprobe {
namespace {

constexpr double pi = std::numbers::pi;

Light parse_one(const std::string& light_json, Vec3* probe = nullptr) {
    const LightScene s = parse_lights(R"({"format": "shprobe.lights/1", "probe_position": [0, 0, 0], "lights": [)" + light_json + "]}", "t.json");
    if (probe) *probe = s.probe_position;
    return all_lights(s).at(0);
}

using test::max_abs_difference;

// An area light drawn into a W×H lat-long map: each texel holds the light's radiance times the part of
// it (8×8 sub-samples) where the light is seen. Projected by the lat-long path.
SHCoefficients drawn_area(const std::function<RGB(const Vec3&)>& radiance, int w) {
    const int h = w / 2, sub = 8;
    test::Image im = test::constant_image(w, h, 0.0f);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            RGB sum{0, 0, 0};
            for (int a = 0; a < sub; ++a)
                for (int b = 0; b < sub; ++b) {
                    // Sub-samples equally spaced in φ and in z = cos θ: equal solid angle each.
                    const double u = (x + (a + 0.5) / sub) / w;
                    const double z0 = std::cos(pi * y / h), z1 = std::cos(pi * (y + 1) / h);
                    const double z = z0 + (z1 - z0) * (b + 0.5) / sub;
                    const RGB v = radiance(latlong_direction(u, std::acos(z) / pi));
                    for (int c = 0; c < 3; ++c) sum[c] += v[c] / (sub * sub);
                }
            for (int c = 0; c < 3; ++c) im.at(x, y, c) = static_cast<float>(sum[c]);
        }
    return project_latlong(im.texels.data(), w, h, 4);
}

// A delta light drawn as one texel of radiance E/Ω (the texel that holds its direction).
SHCoefficients drawn_delta(const Vec3& toward, const RGB& e, int w) {
    const int h = w / 2;
    test::Image im = test::constant_image(w, h, 0.0f);
    const double phi = std::atan2(toward.x, toward.z), theta = std::acos(std::clamp(toward.y, -1.0, 1.0));
    const int x = std::clamp(int((phi / (2 * pi) + 0.5) * w), 0, w - 1), y = std::clamp(int(theta / pi * h), 0, h - 1);
    const double omega = latlong_texel_solid_angle(w, h, y);
    for (int c = 0; c < 3; ++c) im.at(x, y, c) = static_cast<float>(e[c] / omega);
    return project_latlong(im.texels.data(), w, h, 4);
}

// Each closed form against the same light drawn into maps of growing resolution: the difference falls.
TEST(Lights, AreaLightsMatchTheirDrawnMaps) {
    struct Case {
        const char* json;
        std::function<RGB(const Vec3&)> radiance;
    };
    const double s = std::sin(0.5);
    const std::vector<Case> cases = {
        {R"({"type": "cone", "direction": [0.6, -0.8, 0], "angle": 0.5, "color": [1, 0.5, 0.25], "intensity": 2})",
         [&](const Vec3& d) {
             const double c = -0.6 * d.x + 0.8 * d.y;
             const double l = c >= std::cos(0.5) ? 2 / (pi * s * s) : 0.0;
             return RGB{l, 0.5 * l, 0.25 * l};
         }},
        {R"({"type": "sphere", "position": [0, 0, 3], "radius": 1, "color": [1, 1, 1], "intensity": 9})",
         [](const Vec3& d) { const double l = d.z >= std::cos(std::asin(1.0 / 3)) ? 9 / pi : 0.0; return RGB{l, l, l}; }},
        {R"({"type": "hemisphere", "up": [0, 0, 1], "sky_color": [1, 0.5, 0.2], "ground_color": [0.1, 0.2, 0.3], "intensity": 2})",
         [](const Vec3& d) { return d.z > 0 ? RGB{2, 1, 0.4} : RGB{0.2, 0.4, 0.6}; }},
        {R"({"type": "ambient", "color": [0.5, 1, 2], "intensity": 3})", [](const Vec3&) { return RGB{1.5, 3, 6}; }},
    };
    for (const Case& c : cases) {
        const SHCoefficients exact = project_light(parse_one(c.json), {0, 0, 0}, 4);
        const double coarse = max_abs_difference(drawn_area(c.radiance, 64), exact);
        const double fine = max_abs_difference(drawn_area(c.radiance, 256), exact);
        // The maps hold 32-bit floats: below ~1e-7 of L00 the comparison sees only their rounding.
        EXPECT_LT(fine, 0.5 * coarse + 1e-6 * std::abs(exact.values[0][0])) << c.json;
        EXPECT_LT(fine, 1e-2 * std::abs(exact.values[0][0]) + 1e-12) << c.json;
    }
}

TEST(Lights, DeltaLightsMatchTheirDrawnMaps) {
    for (const char* json : {R"({"type": "directional", "direction": [0.3, -0.5, 0.81], "color": [1, 0.9, 0.8], "intensity": 3})",
                             R"({"type": "point", "position": [1, 2, -2], "color": [1, 1, 1], "intensity": 27})",
                             R"({"type": "spot", "position": [1, 3, 0.5], "direction": [-0.3, -1, -0.1], "intensity": 9, "outer_cone_angle": 0.5})"}) {
        const Light l = parse_one(json);
        const Vec3 toward = l.type == LightType::directional ? Vec3{-l.direction.x, -l.direction.y, -l.direction.z} : normalized(l.position);
        const RGB e = received_rgb(l, {0, 0, 0});
        const SHCoefficients exact = project_light(l, {0, 0, 0}, 4);
        const double coarse = max_abs_difference(drawn_delta(toward, e, 128), exact);
        const double fine = max_abs_difference(drawn_delta(toward, e, 1024), exact);
        EXPECT_LT(fine, 0.3 * coarse) << json;
        EXPECT_LT(fine, 2e-2 * std::abs(exact.values[0][0])) << json;
    }
}

// Closed forms of the received light: a point light of 27 cd at distance 3 gives 3 lux; the spot
// at its axis gives its full intensity.
TEST(Lights, ReceivedLightFollowsTheDocumentedFalloffs) {
    EXPECT_NEAR(received_rgb(parse_one(R"({"type": "point", "position": [0, 3, 0], "intensity": 27})"), {0, 0, 0})[0], 3.0, 1e-15);
    EXPECT_NEAR(received_rgb(parse_one(R"({"type": "point", "position": [0, 2, 0], "intensity": 8, "constant": 1, "linear": 1, "quadratic": 1})"), {0, 0, 0})[0],
                8.0 / 7.0, 1e-15);
    // glTF range window: (1 − (d/range)⁴)² / d².
    EXPECT_NEAR(received_rgb(parse_one(R"({"type": "point", "position": [0, 2, 0], "intensity": 4, "range": 4})"), {0, 0, 0})[0],
                std::pow(1 - std::pow(0.5, 4), 2), 1e-15);
    EXPECT_NEAR(received_rgb(parse_one(R"({"type": "spot", "position": [0, 1, 0], "direction": [0, -1, 0], "intensity": 5})"), {0, 0, 0})[0], 5.0, 1e-12);
    EXPECT_EQ(received_rgb(parse_one(R"({"type": "spot", "position": [0, 1, 0], "direction": [0, 1, 0], "intensity": 5})"), {0, 0, 0})[0], 0.0);
}

// Shrinking a cone or a sphere tends to the delta of the same irradiance, continuously.
TEST(Lights, SmallConesAndSpheresTendToDeltaLights) {
    const SHCoefficients dir = project_light(parse_one(R"({"type": "directional", "direction": [0, -1, 0], "intensity": 2})"), {0, 0, 0}, 6);
    for (double angle : {1e-2, 1e-4, 1e-6}) {
        const SHCoefficients cone = project_light(
            parse_one(R"({"type": "cone", "direction": [0, -1, 0], "intensity": 2, "angle": )" + std::to_string(angle) + "}"), {0, 0, 0}, 6);
        // The cap's deviation from the delta is second order in its angle (about 12·α²·L00 at order 6).
        EXPECT_LT(max_abs_difference(cone, dir), 20 * angle * angle * std::abs(dir.values[0][0]) + 1e-15) << angle;
    }
    const SHCoefficients point = project_light(parse_one(R"({"type": "point", "position": [0, 5, 0], "intensity": 50})"), {0, 0, 0}, 6);
    for (double r : {1e-1, 1e-3, 1e-6}) {
        const SHCoefficients sphere = project_light(
            parse_one(R"({"type": "sphere", "position": [0, 5, 0], "intensity": 50, "radius": )" + std::to_string(r) + "}"), {0, 0, 0}, 6);
        EXPECT_LT(max_abs_difference(sphere, point), 20 * (r / 5) * (r / 5) * std::abs(point.values[0][0]) + 1e-15) << r;
    }
}

TEST(Lights, SphereAroundTheProbeIsAConstantEnvironment) {
    const SHCoefficients c = project_light(parse_one(R"({"type": "sphere", "position": [0.5, 0, 0], "radius": 2, "intensity": 4})"), {0, 0, 0}, 6);
    EXPECT_NEAR(c.values[0][0], 4 / (pi * 4) * 2 * std::sqrt(pi), 1e-14);
    for (std::size_t i = 1; i < c.values.size(); ++i) EXPECT_NEAR(c.values[i][0], 0.0, 1e-15) << i;
}

TEST(Lights, HemisphereWithEqualColoursIsAmbient) {
    const SHCoefficients h = project_light(parse_one(R"({"type": "hemisphere", "up": [1, 2, 3], "sky_color": [0.2, 0.4, 0.6], "ground_color": [0.2, 0.4, 0.6], "intensity": 3})"), {0, 0, 0}, 8);
    const SHCoefficients a = project_light(parse_one(R"({"type": "ambient", "color": [0.2, 0.4, 0.6], "intensity": 3})"), {0, 0, 0}, 8);
    EXPECT_LT(max_abs_difference(h, a), 1e-14);  // two routes to the same constant: rounding only
}

TEST(Lights, CapIntegralsMatchTheClosedForm) {
    // ∫_{cos α}^1 P_l = (P_{l−1}(cos α) − P_{l+1}(cos α))/(2l+1), fine for a wide cap.
    const double alpha = 1.1, c = std::cos(alpha);
    const std::vector<double> got = cap_legendre_integrals(alpha, 6);
    EXPECT_NEAR(got[0], 1 - c, 1e-15);
    EXPECT_NEAR(got[1], (1 - c * c) / 2, 1e-15);
    EXPECT_NEAR(got[2], (1 - (3 * c * c * c - 3 * c) / 2 - (1 - c)) / 5 * 0 + (c - c * c * c) / 2, 1e-15);
}

// Lights add: map + lights equals map plus lights baked alone.
TEST(Lights, Superposition) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr");
    test::write_image(map, test::latlong_image(128, 64, [](const Vec3& d) { return RGB{1 + d.y, 0.5, 0.2 + d.x * d.x}; }));
    BakeOptions o;
    o.inputs = {map};
    const BakeResult alone = bake(o);
    o.lights = std::string(SHPROBE_SOURCE_DIR) + "/testdata/lights_scene.json";
    const BakeResult both = bake(o);
    o.inputs.clear();
    const BakeResult lights = bake(o);
    for (std::size_t i = 0; i < 9; ++i)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(both.radiance.values[i][c], alone.radiance.values[i][c] + lights.radiance.values[i][c], 1e-13) << i;
    EXPECT_EQ(lights.source.layout, Layout::none);
}

LightScene seed_scene() {
    return parse_lights(R"({"format": "shprobe.lights/1", "lights": [
        {"type": "directional", "direction": [0, -1, 0], "color": [100, 100, 100]},
        {"type": "directional", "direction": [1, 0, 0], "color": [125, 125, 125]},
        {"type": "directional", "direction": [0, 0, 1], "color": [255, 0, 0]}]})", "seed.json");
}

// The seed's example: among (100,100,100), (125,125,125) and (255,0,0) the red light ranks first
// (scores 90, 112.5 and 255).
TEST(Selection, SeedExampleRanksRedFirst) {
    const std::vector<RankedLight> r = rank_lights(seed_scene(), 0.7, 0.3, 1);
    EXPECT_EQ(r[2].rank, 1);
    EXPECT_EQ(r[1].rank, 2);
    EXPECT_EQ(r[0].rank, 3);
    EXPECT_DOUBLE_EQ(r[0].score, 90);
    EXPECT_DOUBLE_EQ(r[1].score, 112.5);
    EXPECT_DOUBLE_EQ(r[2].score, 255);
    EXPECT_TRUE(r[2].kept);
    EXPECT_FALSE(r[0].kept || r[1].kept);
}

TEST(Selection, TiesKeepZeroMoreThanThereArePinned) {
    const LightScene ties = parse_lights(R"({"format": "shprobe.lights/1", "lights": [
        {"type": "ambient", "intensity": 1}, {"type": "ambient", "intensity": 1}, {"type": "ambient", "intensity": 1, "fold": true},
        {"type": "ambient", "intensity": 0.1, "keep": true}]})", "ties.json");
    std::vector<RankedLight> r = rank_lights(ties, 0.7, 0.3, 2);
    EXPECT_EQ(r[0].rank, 1);  // ties: file order
    EXPECT_EQ(r[1].rank, 2);
    EXPECT_EQ(r[2].rank, 3);
    EXPECT_TRUE(r[3].kept);   // pinned keep, whatever its rank
    EXPECT_TRUE(r[0].kept);   // fills the second of 2 places
    EXPECT_FALSE(r[1].kept);
    EXPECT_FALSE(r[2].kept);
    r = rank_lights(ties, 0.7, 0.3, 0);
    EXPECT_TRUE(r[3].kept);
    EXPECT_FALSE(r[0].kept);
    r = rank_lights(ties, 0.7, 0.3, 100);
    EXPECT_TRUE(r[0].kept && r[1].kept && r[3].kept);
    EXPECT_FALSE(r[2].kept);  // pinned fold, however many places
}

TEST(Selection, KeptLightsAreOutOfTheSh) {
    BakeOptions o;
    o.lights = std::string(SHPROBE_SOURCE_DIR) + "/testdata/lights_seed.json";
    o.keep = 1;
    const BakeResult r = bake(o);
    // Only the two grey lights are folded: L00 = (100 + 125)·Y00.
    EXPECT_NEAR(r.radiance.values[0][0], 225 / (2 * std::sqrt(pi)), 1e-12);
    EXPECT_NEAR(r.radiance.values[0][1], 225 / (2 * std::sqrt(pi)), 1e-12);
}

void expect_lights_error(const std::string& text, const std::string& fragment) {
    try {
        parse_lights(text, "scene.json");
        ADD_FAILURE() << "no error for " << text;
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        const std::string what = e.what();
        EXPECT_NE(what.find("lights: \"scene.json\": "), std::string::npos) << what;
        EXPECT_NE(what.find(fragment), std::string::npos) << what;
    }
}

TEST(LightsFile, BadInputNamesTheFieldAndWhatWasExpected) {
    const std::string head = R"({"format": "shprobe.lights/1", "lights": [)";
    expect_lights_error(R"({"format": "shprobe.lights/1", "lights": [ {"type": )", "parse error at line 1, column");
    expect_lights_error(R"({"format": "shprobe.lights/2", "lights": []})", "/format: expected \"shprobe.lights/1\", got \"shprobe.lights/2\"");
    expect_lights_error(R"({"lights": []})", "/format: missing");
    expect_lights_error(head + R"({"type": "laser"}]})", "/lights/0/type: unknown light type \"laser\"");
    expect_lights_error(head + R"({"type": "ambient", "colour": [1, 1, 1]}]})", "/lights/0/colour: unknown field for an ambient light");
    expect_lights_error(head + R"({"type": "directional"}]})", "/lights/0/direction: missing");
    expect_lights_error(head + R"({"type": "ambient"}, {"type": "ambient", "intensity": "bright"}]})", "/lights/1/intensity: expected a number, got \"bright\"");
    expect_lights_error(head + R"({"type": "ambient", "intensity": NaN}]})", "parse error");
    expect_lights_error(head + R"({"type": "ambient", "intensity": 1e999}]})", "number overflow parsing '1e999'");
    expect_lights_error(head + R"({"type": "directional", "direction": [0, 0, 0]}]})", "/lights/0/direction: expected a non-zero direction");
    expect_lights_error(head + R"({"type": "ambient", "intensity": -1}]})", "/lights/0/intensity: expected a number >= 0, got -1");
    expect_lights_error(head + R"({"type": "sphere", "position": [0, 1, 0], "radius": -1}]})", "/lights/0/radius: expected a number > 0");
    expect_lights_error(head + R"({"type": "spot", "position": [0, 1, 0], "inner_cone_angle": 0.5, "outer_cone_angle": 0.4}]})",
                        "/lights/0/inner_cone_angle: must be smaller than outer_cone_angle");
    expect_lights_error(head + R"({"type": "point", "position": [0, 0, 0]}]})", "/lights/0/position: a point light at the probe's own position");
    expect_lights_error(head + R"({"type": "ambient", "intensity": 1, "intensity": 2}]})", "/lights/0/intensity: duplicate key");
    expect_lights_error(head + R"({"type": "ambient", "color": [1, 1]}]})", "/lights/0/color: expected an array of 3 numbers");
    expect_lights_error(head + R"({"type": "ambient", "keep": true, "fold": true}]})", "pinned both keep and fold");
    expect_lights_error(R"({"format": "shprobe.lights/1", "lights": {}})", "/lights: expected an array of lights");
    expect_lights_error(R"({"format": "shprobe.lights/1", "lights": [], "extra": 1})", "/extra: unknown field");
}

// The strict parser shared with the result reader (src/json_strict.h): a number overflow names its
// pointer, keys are written as RFC 6901 tokens, and nesting is bounded.
TEST(LightsFile, StrictParserNamesThePointerOfEveryFailure) {
    const std::string head = R"({"format": "shprobe.lights/1", "lights": [)";
    const auto message = [](const std::string& text) -> std::string {
        try {
            parse_lights(text, "scene.json");
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::bad_input);
            return e.what();
        }
        ADD_FAILURE() << "no error for " << text;
        return "";
    };
    EXPECT_EQ(message(head + R"({"type": "ambient", "intensity": 1e999}]})"),
              R"(lights: "scene.json": /lights/0/intensity: number overflow parsing '1e999')");
    EXPECT_EQ(message(head + R"({"type": "ambient", "a/b~c": 1}]})"), R"(lights: "scene.json": /lights/0/a~1b~0c: unknown field for an ambient light)");
    EXPECT_EQ(message(head + "{\"type\": \"ambient\", \"x\\ny\": 1}]}"), R"(lights: "scene.json": /lights/0/x\x0ay: unknown field for an ambient light)");
    EXPECT_EQ(message(R"({"format": "shprobe.lights/1", "lights": [], "lights": []})"), R"(lights: "scene.json": /lights: duplicate key)");
    std::string deep = R"({"format": "shprobe.lights/1", "lights": [)";
    for (int i = 0; i < 70; ++i) deep += "[";
    // The root and "lights" are levels 1 and 2: the 63rd array inside "lights" is level 65.
    std::string pointer = "/lights";
    for (int i = 0; i < 63; ++i) pointer += "/0";
    EXPECT_EQ(message(deep), "lights: \"scene.json\": " + pointer + ": nested more than 64 levels deep");
}

TEST(LightsFile, CliFailsCleanlyOnABadLightsFile) {
    test::TempDir dir;
    const std::string bad = dir.file("bad.json"), out = dir.file("out.json");
    std::ofstream(bad) << R"({"format": "shprobe.lights/1", "lights": [{"type": "ambient", "intensity": -3}]})";
    const test::ProcessResult r = test::run_shprobe({"bake", "--lights", bad, "-o", out});
    EXPECT_EQ(r.exit_code, static_cast<int>(ExitCode::bad_input));
    EXPECT_NE(r.err.find("/lights/0/intensity"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out));
    const test::ProcessResult ok = test::run_shprobe({"bake", "--lights", std::string(SHPROBE_SOURCE_DIR) + "/testdata/lights_scene.json", "--keep", "2", "-q"});
    ASSERT_EQ(ok.exit_code, 0) << ok.err;
    const nlohmann::json j = nlohmann::json::parse(ok.out);
    EXPECT_EQ(j.at("lights").at("kept").size(), 2u);
    EXPECT_EQ(j.at("lights").at("folded").size(), 5u);
    EXPECT_EQ(j.at("lights").at("kept").at(0).at("rank"), 1);
    EXPECT_EQ(j.at("source").at("layout"), "none");
}

// Finite fields whose SH coefficients overflow a double are bad input: a bake that went on would write
// null coefficients, a result that compare and --check refuse to read (and fuzz_lights requires its
// lights-only bake to read back).
TEST(LightsFile, CoefficientsThatOverflowAreBadInput) {
    test::TempDir dir;
    const std::string one = dir.file("one.json"), sum = dir.file("sum.json"), out = dir.file("out.json");
    std::ofstream(one) << R"({"format": "shprobe.lights/1", "lights": [{"type": "ambient"},
        {"type": "ambient", "intensity": 1e300, "color": [1e300, 1, 1]}]})";
    // Each light's radiance is finite (L00 = 2 sqrt(pi) 1e307 = 3.5e307), the irradiance of their sum is not.
    std::ofstream(sum) << R"({"format": "shprobe.lights/1", "lights": [{"type": "ambient", "color": [1e307, 0, 0]},
        {"type": "ambient", "color": [1e307, 0, 0]}]})";
    const std::string why = "the SH coefficients (radiance, or irradiance = A_l * radiance) overflow a double; an intensity or colour "
                            "is too large, or a light too close to the probe";
    BakeOptions o;
    o.threads = 1;
    for (const auto& [file, where] : {std::pair{one, std::string("/lights/1")}, std::pair{sum, std::string("the lights together")}}) {
        o.lights = file;
        try {
            bake(o);
            ADD_FAILURE() << "no error for " << file;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::bad_input);
            // One light too strong is refused as soon as it is read (what it delivers at the probe
            // overflows); lights that overflow only together, when their coefficients are summed.
            if (file == one)
                EXPECT_EQ(std::string(e.what()).rfind("lights: " + quote(file) + ": " + where + ": ", 0), 0u) << e.what();
            else
                EXPECT_EQ(std::string(e.what()), "lights: " + quote(file) + ": " + where + ": " + why);
        }
    }
    const test::ProcessResult r = test::run_shprobe({"bake", "--lights", one, "-o", out});
    EXPECT_EQ(r.exit_code, static_cast<int>(ExitCode::bad_input)) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace shprobe
