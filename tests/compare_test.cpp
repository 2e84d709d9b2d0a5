// Comparing two results: tolerances at their edges, metadata, the irradiance metric against a
// brute-force reconstruction written here, and deterministic output.
#include <shprobe/compare.h>
#include <shprobe/directions.h>
#include <shprobe/error.h>
#include <shprobe/result.h>
#include <shprobe/result_reader.h>

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <sstream>
#include <tuple>

#include "result_fixture.h"

namespace shprobe {
namespace {

using json = nlohmann::ordered_json;
constexpr double pi = std::numbers::pi;

// Perturbations this far inside or outside a tolerance: 1 % is far above the rounding of
// expected + δ − expected (~1e-16 relative to coefficients of order 1) and far below the tolerance.
constexpr double just_inside = 0.99;
constexpr double just_outside = 1.01;
// Brute-force and library reconstructions of E(n) sum the same terms in different orders and with
// differently written basis functions: they agree to a few ulps of |E| ≲ 10.
constexpr double reconstruction_agreement = 1e-12;

ResultDocument document(const BakeResult& r, const std::string& path) { return parse_result(to_text(r), path); }

ResultDocument expected_doc(int order = 2) { return document(test::sample_bake(order), "expected.json"); }

using Key = std::tuple<int, int, int, int>;  // index, l, m, channel
std::vector<Key> keys(const Comparison& c) {
    std::vector<Key> k;
    for (const CoefficientDifference& d : c.coefficients) k.emplace_back(d.index, d.l, d.m, d.channel);
    return k;
}

CompareOptions relative(double rel, double abs = 0) {
    CompareOptions o;
    o.rel = rel;
    o.abs = abs;
    return o;
}

TEST(CompareCoefficients, EqualDocumentsMatch) {
    const ResultDocument e = expected_doc(), a = document(test::sample_bake(2), "actual.json");
    const Comparison c = compare(e, a, CompareOptions{});
    EXPECT_TRUE(c.match) << c;
    EXPECT_TRUE(c.metadata.empty());
    EXPECT_TRUE(c.coefficients.empty());
    EXPECT_TRUE(c.notes.empty());
    EXPECT_EQ(c.compared_values, 27u);
    EXPECT_EQ(c.failed_values, 0u);
    EXPECT_EQ(c.max_abs_difference, 0.0);
    EXPECT_EQ(c.max_rel_difference, 0.0);
    EXPECT_EQ(c.compared_order, 2);
    // abs = rel = 0 still matches identical numbers.
    EXPECT_TRUE(compare(e, a, relative(0)).match);
}

TEST(CompareCoefficients, WithinAbsAndRelMatchesJustOutsideListsExactlyTheFailures) {
    constexpr double rel = 1e-3;  // tolerance (4, 5, 6) · 1e-3 for r, g, b (L00 = 4, 5, 6)
    const ResultDocument e = expected_doc();
    const auto tol = [&](int channel) { return rel * (4.0 + channel); };
    BakeResult b = test::sample_bake(2);
    b.radiance.values[1][1] += just_inside * tol(1);
    b.radiance.values[8][0] -= just_inside * tol(0);
    b.radiance.values[0][2] += just_inside * tol(2);
    const Comparison inside = compare(e, document(b, "a.json"), relative(rel));
    EXPECT_TRUE(inside.match) << inside;
    EXPECT_NEAR(inside.max_abs_difference, just_inside * tol(2), 1e-15);
    EXPECT_NEAR(inside.max_rel_difference, just_inside * rel, 1e-15);

    b.radiance.values[4][2] += just_outside * tol(2);  // l = 2, m = −2, b
    b.radiance.values[7][0] -= just_outside * tol(0);  // l = 2, m = 1, r
    const ResultDocument a = document(b, "a.json");
    const Comparison outside = compare(e, a, relative(rel));
    EXPECT_FALSE(outside.match);
    EXPECT_EQ(keys(outside), (std::vector<Key>{{4, 2, -2, 2}, {7, 2, 1, 0}})) << outside;
    EXPECT_EQ(outside.failed_values, 2u);
    EXPECT_EQ(outside.compared_values, 27u);
    const CoefficientDifference& d = outside.coefficients[1];
    EXPECT_EQ(d.expected, e.radiance.values[7][0]);
    EXPECT_EQ(d.actual, a.radiance.values[7][0]);
    EXPECT_EQ(d.difference, a.radiance.values[7][0] - e.radiance.values[7][0]);
    EXPECT_EQ(d.tolerance, rel * 4.0);

    // The same perturbations against an absolute tolerance alone (rel = 0): the largest is 6.06e-3.
    const double largest = just_outside * tol(2);
    EXPECT_FALSE(compare(e, a, relative(0, largest * (1 - 1e-3))).match);
    EXPECT_TRUE(compare(e, a, relative(0, largest * (1 + 1e-3))).match);
    // abs and rel add up.
    EXPECT_TRUE(compare(e, a, relative(rel, 0.02 * tol(2))).match);
}

TEST(CompareCoefficients, TheScaleIsTheExpectedL00SoTheComparisonIsAsymmetric) {
    const ResultDocument e = expected_doc();
    ResultDocument a = e;
    a.radiance.values[0][0] = 8;       // expected 4: fails at any rel < 1
    a.radiance.values[1][0] += 0.006;  // against 1e-3 · 4 it fails, against 1e-3 · 8 it passes
    EXPECT_EQ(keys(compare(e, a, relative(1e-3))), (std::vector<Key>{{0, 0, 0, 0}, {1, 1, -1, 0}}));
    EXPECT_EQ(keys(compare(a, e, relative(1e-3))), (std::vector<Key>{{0, 0, 0, 0}}));
}

TEST(CompareCoefficients, NaNNeverMatches) {
    const ResultDocument e = expected_doc();
    ResultDocument a = e;
    a.radiance.values[3][1] = std::numeric_limits<double>::quiet_NaN();
    a.irradiance.values[3][1] = std::numeric_limits<double>::quiet_NaN();
    const Comparison c = compare(e, a, relative(1e6, 1e6));
    EXPECT_FALSE(c.match);
    EXPECT_EQ(keys(c), (std::vector<Key>{{3, 1, 1, 1}}));
    EXPECT_TRUE(std::isnan(c.max_abs_difference));
    CompareOptions irr = relative(1e6, 1e6);
    irr.metric = CompareMetric::irradiance;
    const Comparison ci = compare(e, a, irr);
    EXPECT_FALSE(ci.match);
    EXPECT_EQ(ci.failed_values, static_cast<std::size_t>(comparison_direction_count));
}

TEST(CompareMetadata, DifferencesFailAndAreIgnorable) {
    const ResultDocument e = expected_doc();
    BakeResult b = test::sample_bake(2, FrameOptions{90, false, UpAxis::y});
    b.colour.working = "ACEScg";
    ResultDocument a = document(b, "a.json");
    a.basis["normalization"] = "4pi";
    // The coefficients are equal; only the metadata differs.
    const Comparison c = compare(e, a, CompareOptions{});
    EXPECT_FALSE(c.match);
    std::vector<std::string> fields;
    for (const MetadataDifference& m : c.metadata) {
        fields.push_back(m.field);
        EXPECT_FALSE(m.ignored);
    }
    EXPECT_EQ(fields, (std::vector<std::string>{"basis.normalization", "frame.yaw_degrees", "frame.matrix", "colorspace.name"}));
    EXPECT_EQ(c.metadata[0].expected, "\"orthonormal\"");
    EXPECT_EQ(c.metadata[0].actual, "\"4pi\"");
    EXPECT_EQ(c.metadata[1].expected, "0.0");
    EXPECT_EQ(c.metadata[1].actual, "90.0");
    EXPECT_EQ(c.metadata[3].expected, "\"Linear Rec.709 (sRGB)\"");
    EXPECT_EQ(c.metadata[3].actual, "\"ACEScg\"");

    CompareOptions o;
    o.ignore = {"basis", "frame"};
    const Comparison partly = compare(e, a, o);
    EXPECT_FALSE(partly.match);
    o.ignore = {"basis", "frame", "colorspace"};
    const Comparison ignored = compare(e, a, o);
    EXPECT_TRUE(ignored.match) << ignored;
    ASSERT_EQ(ignored.metadata.size(), 4u);  // still reported
    for (const MetadataDifference& m : ignored.metadata) EXPECT_TRUE(m.ignored);

    // A field missing from one document is a difference.
    ResultDocument no_up = e;
    no_up.frame.erase("up");
    const Comparison missing = compare(e, no_up, CompareOptions{});
    ASSERT_EQ(missing.metadata.size(), 1u);
    EXPECT_EQ(missing.metadata[0].field, "frame.up");
    EXPECT_EQ(missing.metadata[0].expected, "\"y\"");
    EXPECT_EQ(missing.metadata[0].actual, "(absent)");
    // Equal JSON numbers of different spelling are equal.
    ResultDocument integral = e;
    integral.frame["yaw_degrees"] = 0;
    EXPECT_TRUE(compare(e, integral, CompareOptions{}).match);
}

TEST(CompareMetadata, OrdersDifferCompareTheCommonOrders) {
    const ResultDocument e = expected_doc(2);
    // sample_bake's coefficients do not depend on the order: l ≤ 2 of the order-4 bake equal the order-2 one.
    const ResultDocument a = document(test::sample_bake(4), "a.json");
    const Comparison c = compare(e, a, CompareOptions{});
    EXPECT_FALSE(c.match);
    ASSERT_EQ(c.metadata.size(), 1u) << c;  // the irradiance factors agree for l ≤ 2
    EXPECT_EQ(c.metadata[0].field, "order");
    EXPECT_EQ(c.metadata[0].expected, "2");
    EXPECT_EQ(c.metadata[0].actual, "4");
    EXPECT_EQ(c.compared_order, 2);
    EXPECT_EQ(c.compared_values, 27u);
    EXPECT_TRUE(c.coefficients.empty());
    ASSERT_EQ(c.notes.size(), 1u);
    EXPECT_EQ(c.notes[0], "orders differ (expected 2, actual 4): coefficients compared for l <= 2 only");

    CompareOptions o;
    o.ignore = {"order"};
    const Comparison ignored = compare(e, a, o);
    EXPECT_TRUE(ignored.match) << ignored;
    // The other way round too, and with the irradiance metric.
    o.metric = CompareMetric::irradiance;
    EXPECT_TRUE(compare(a, e, o).match);
}

TEST(CompareMetadata, VersionsAndSourceHashesAreNotesOnly) {
    const ResultDocument e = expected_doc();
    BakeResult b = test::sample_bake(2);
    b.source.files[0].sha256 = std::string(64, 'b');
    b.source.files[0].path = "other/sky.exr";
    ResultDocument a = document(b, "a.json");
    a.generator_version = "9.9.9";
    a.lights_sha256 = "cafe";
    const Comparison c = compare(e, a, CompareOptions{});
    EXPECT_TRUE(c.match) << c;
    EXPECT_TRUE(c.metadata.empty());
    EXPECT_EQ(c.notes, (std::vector<std::string>{
                           "generator version differs: expected \"" + e.generator_version + "\", actual \"9.9.9\"",
                           "source file 0: path differs: expected \"sky.exr\", actual \"other/sky.exr\"",
                           "source file 0 (\"other/sky.exr\"): content differs: sha256 expected " + std::string(64, 'a') +
                               ", actual " + std::string(64, 'b'),
                           "lights file differs: sha256 expected (none), actual cafe",
                       }));
    ResultDocument six = e;
    six.source_files.resize(6, {"face", "00"});
    EXPECT_EQ(compare(e, six, CompareOptions{}).notes.at(0), "source files differ: expected 1 file(s), actual 6");
}

TEST(CompareOptionsCheck, RefusesUnknownIgnoreAndBadTolerances) {
    const ResultDocument e = expected_doc();
    const auto usage_message = [&](const CompareOptions& o) -> std::string {
        try {
            compare(e, e, o);
        } catch (const Error& err) {
            EXPECT_EQ(err.code(), ExitCode::usage);
            return err.what();
        }
        ADD_FAILURE() << "no error";
        return "";
    };
    CompareOptions o;
    o.ignore = {"colour"};
    EXPECT_EQ(usage_message(o), R"(--ignore: unknown field "colour" (fields: order, frame, colorspace, basis, window))");
    EXPECT_EQ(usage_message(relative(-1e-9)), "--rel: expected a finite number >= 0, got -1e-09");
    EXPECT_EQ(usage_message(relative(0, std::numeric_limits<double>::infinity())),
              "--abs: expected a finite number >= 0, got inf");
    EXPECT_EQ(usage_message(relative(std::numeric_limits<double>::quiet_NaN())),
              "--rel: expected a finite number >= 0, got nan");
}

TEST(CompareIrradiance, TinyHighBandChangePassesIrradianceFailsCoefficients) {
    constexpr double rel = 1e-3;
    constexpr double change = 0.01;  // 2.5 × the coefficient tolerance rel · L00(r) = 0.004
    const ResultDocument e = expected_doc(4);
    BakeResult b = test::sample_bake(4);
    b.radiance.at(4, 0)[0] += change;
    b.irradiance = irradiance_from_radiance(b.radiance);
    const ResultDocument a = document(b, "a.json");

    const Comparison coeff = compare(e, a, relative(rel));
    EXPECT_FALSE(coeff.match);
    EXPECT_EQ(keys(coeff), (std::vector<Key>{{20, 4, 0, 0}}));

    CompareOptions o = relative(rel);
    o.metric = CompareMetric::irradiance;
    const Comparison irr = compare(e, a, o);
    EXPECT_TRUE(irr.match) << irr;
    // |ΔE(n)| = |Â_4 · change · Y_40(n)| ≤ |Â_4| · change · √(9/(4π)) (Y_40 peaks at the poles).
    const double bound = std::abs(irradiance_factor(4)) * change * std::sqrt(9 / (4 * pi));
    EXPECT_GT(irr.max_abs_difference, 0.9 * bound);
    EXPECT_LE(irr.max_abs_difference, bound * (1 + 1e-12));
    EXPECT_EQ(irr.compared_values, 3u * comparison_direction_count);
}

// Coefficients near the top of the double range are finite, so a result may hold them; a plain
// reconstruction E(n) = Σ E_i Y_i(n) of them overflows to ±inf, inf − inf = NaN, and such a document
// would fail against itself. Both sides are reconstructed scaled by a power of two (compare.cpp): a
// document matches itself, and a real difference is measured, not NaN.
TEST(CompareIrradiance, CoefficientsNearTheDoubleLimitDoNotOverflowTheReconstruction) {
    constexpr double big = 1.7e308, change = 1e307;
    BakeResult b = test::sample_bake(2);
    for (RGB& v : b.irradiance.values) v = {big, -big, 1e308};
    const ResultDocument e = document(b, "e.json");
    CompareOptions o;
    o.metric = CompareMetric::irradiance;
    const Comparison self = compare(e, e, o);
    EXPECT_TRUE(self.match) << self;
    EXPECT_EQ(self.max_abs_difference, 0.0);

    b.irradiance.values[0][0] = big - change;
    const Comparison c = compare(e, document(b, "a.json"), o);
    EXPECT_FALSE(c.match);
    // Only E00 of the red channel changed: ΔE(n) = −change · Y00 at every direction, nothing else.
    EXPECT_EQ(c.failed_values, static_cast<std::size_t>(comparison_direction_count));
    const double y00 = 0.5 / std::sqrt(pi);
    ASSERT_FALSE(c.directions.empty());
    for (const DirectionDifference& d : c.directions) {
        EXPECT_EQ(d.channel, 0);
        EXPECT_NEAR(d.difference, -change * y00, 1e-9 * change);
        EXPECT_FALSE(std::isnan(d.relative));
    }
    EXPECT_NEAR(c.max_abs_difference, change * y00, 1e-9 * change);
}

// Real SH to l = 2 written out (sh.h's polynomials with exact constants), independent of eval_basis.
std::array<double, 9> basis2(const Vec3& n) {
    const double c0 = 0.5 * std::sqrt(1 / pi), c1 = std::sqrt(3 / (4 * pi)), c2 = 0.5 * std::sqrt(15 / pi),
                 c20 = 0.25 * std::sqrt(5 / pi), c22 = 0.25 * std::sqrt(15 / pi);
    const double x = n.x, y = n.y, z = n.z;
    return {c0, c1 * y, c1 * z, c1 * x, c2 * x * y, c2 * y * z, c20 * (3 * z * z - 1), c2 * x * z, c22 * (x * x - y * y)};
}

TEST(CompareIrradiance, AgreesWithABruteForceCheck) {
    // Expected E_c(n) = s_c (1 + n_z): zero at −Z, where the lattice's last two points have E below the
    // floor (1e-3 of the mean s_c). Channel r changes by δ s (t · n) with t the last point's tangential
    // direction: a difference there that fails a plain relative test and passes the floored one.
    // Channels g and b change more, failing wherever E is small.
    ResultDocument e = expected_doc(2);
    const double y00 = 0.5 * std::sqrt(1 / pi), y1 = std::sqrt(3 / (4 * pi));
    const RGB s{1.0, 2.0, 0.5};
    for (std::size_t c = 0; c < 3; ++c) {
        for (auto& v : e.irradiance.values) v[c] = 0;
        e.irradiance.values[0][c] = s[c] / y00;
        e.irradiance.values[2][c] = s[c] / y1;
    }
    ResultDocument a = e;
    const Vec3 last = comparison_directions().back();
    const double r_last = std::hypot(last.x, last.y), delta = 1e-4;
    a.irradiance.values[3][0] += delta * s[0] * last.x / r_last;
    a.irradiance.values[1][0] += delta * s[0] * last.y / r_last;
    a.irradiance.values[6][1] += 2e-3 * s[1];
    a.irradiance.values[8][2] += 3e-3 * s[2];
    a.irradiance.values[1][2] += 1e-3 * s[2];
    constexpr double rel = 2e-3;
    CompareOptions o = relative(rel);
    o.metric = CompareMetric::irradiance;
    const Comparison c = compare(e, a, o);

    // The brute force: the same lattice, written out here, and the rule of compare.h.
    std::size_t failed = 0, failed_without_floor = 0;
    double max_abs = 0, max_rel = 0, min_margin = INFINITY;
    std::tuple<double, int, int> worst{-1, 0, 0};
    for (int i = 0; i < comparison_direction_count; ++i) {
        const double z = 1 - (2.0 * i + 1) / comparison_direction_count, r = std::sqrt(1 - z * z),
                     phi = i * pi * (3 - std::sqrt(5.0));
        const Vec3 n{r * std::cos(phi), r * std::sin(phi), z};
        const auto y = basis2(n);
        for (std::size_t ch = 0; ch < 3; ++ch) {
            double ee = 0, ea = 0;
            for (std::size_t k = 0; k < 9; ++k) {
                ee += e.irradiance.values[k][ch] * y[k];
                ea += a.irradiance.values[k][ch] * y[k];
            }
            const double mean = e.irradiance.values[0][ch] * y00;  // = s_c
            const double scale = std::max(std::abs(ee), 1e-3 * mean);
            const double diff = std::abs(ea - ee), tol = rel * scale;
            max_abs = std::max(max_abs, diff);
            max_rel = std::max(max_rel, diff / scale);
            min_margin = std::min(min_margin, std::abs(diff - tol) / tol);
            if (diff > tol) {
                ++failed;
                if (diff / scale > std::get<0>(worst)) worst = {diff / scale, i, static_cast<int>(ch)};
            }
            if (diff > rel * std::abs(ee)) ++failed_without_floor;
        }
    }
    // No value so close to its tolerance that rounding could decide it; and the floor matters here.
    ASSERT_GT(min_margin, 1e-9);
    ASSERT_GT(failed, 0u);
    ASSERT_LT(failed, 3u * comparison_direction_count);
    ASSERT_NE(failed, failed_without_floor);

    EXPECT_FALSE(c.match);
    EXPECT_EQ(c.failed_values, failed);
    EXPECT_NEAR(c.max_abs_difference, max_abs, reconstruction_agreement);
    EXPECT_NEAR(c.max_rel_difference, max_rel, max_rel * reconstruction_agreement);
    ASSERT_FALSE(c.directions.empty());
    EXPECT_EQ(c.directions[0].index, std::get<1>(worst));
    EXPECT_EQ(c.directions[0].channel, std::get<2>(worst));
    EXPECT_NEAR(c.directions[0].relative, std::get<0>(worst), std::get<0>(worst) * reconstruction_agreement);
    EXPECT_LE(c.directions.size(), max_direction_rows);
}

TEST(CompareIrradiance, ListsTheWorstDirectionsCappedWithCounts) {
    ResultDocument e = expected_doc(2), a = e;
    for (std::size_t ch = 0; ch < 3; ++ch) a.irradiance.values[3][ch] += 0.2;
    CompareOptions o = relative(1e-3);
    o.metric = CompareMetric::irradiance;
    const Comparison c = compare(e, a, o);
    EXPECT_FALSE(c.match);
    ASSERT_EQ(c.directions.size(), max_direction_rows);
    EXPECT_GT(c.failed_values, max_direction_rows);
    EXPECT_EQ(c.directions[0].relative, c.max_rel_difference);
    const std::vector<Vec3> dirs = comparison_directions();
    for (std::size_t i = 0; i < c.directions.size(); ++i) {
        const DirectionDifference& d = c.directions[i];
        EXPECT_GT(std::abs(d.difference), d.tolerance);
        EXPECT_EQ(d.difference, d.actual - d.expected);
        EXPECT_EQ(d.direction.x, dirs[static_cast<std::size_t>(d.index)].x);
        if (i > 0) {
            EXPECT_GE(c.directions[i - 1].relative, d.relative);
        }
    }
}

TEST(CompareDirections, AFibonacciSpiralOfUnitVectors) {
    const std::vector<Vec3> d = comparison_directions();
    ASSERT_EQ(d.size(), static_cast<std::size_t>(comparison_direction_count));
    Vec3 sum{};
    for (const Vec3& n : d) {
        EXPECT_NEAR(n.x * n.x + n.y * n.y + n.z * n.z, 1.0, 1e-15);
        sum = {sum.x + n.x, sum.y + n.y, sum.z + n.z};
    }
    // Nearly uniform: the mean direction of 4096 well-spread points is ~0 (a hemisphere bias would be ~0.5).
    EXPECT_LT(std::sqrt(sum.x * sum.x + sum.y * sum.y + sum.z * sum.z) / comparison_direction_count, 1e-3);
    EXPECT_EQ(d[0].z, 1 - 1.0 / comparison_direction_count);
    const std::vector<Vec3> again = comparison_directions();
    for (std::size_t i = 0; i < d.size(); ++i)
        EXPECT_EQ(std::bit_cast<std::uint64_t>(d[i].y), std::bit_cast<std::uint64_t>(again[i].y));
}

// compare, the ringing diagnostic and the reconstruction error sample one lattice (directions.h).
TEST(CompareDirections, AreTheSharedFibonacciLattice) {
    const std::vector<Vec3> c = comparison_directions(), f = fibonacci_directions(measurement_direction_count);
    ASSERT_EQ(c.size(), f.size());
    for (std::size_t i = 0; i < c.size(); ++i) {
        EXPECT_EQ(std::bit_cast<std::uint64_t>(c[i].x), std::bit_cast<std::uint64_t>(f[i].x)) << i;
        EXPECT_EQ(std::bit_cast<std::uint64_t>(c[i].y), std::bit_cast<std::uint64_t>(f[i].y)) << i;
        EXPECT_EQ(std::bit_cast<std::uint64_t>(c[i].z), std::bit_cast<std::uint64_t>(f[i].z)) << i;
    }
}

Comparison mixed_comparison() {
    const ResultDocument e = expected_doc();
    BakeResult b = test::sample_bake(2, FrameOptions{45, false, UpAxis::y});
    b.radiance.values[5][1] += 0.1;
    b.radiance.values[2][0] = 1.0 / 3;
    b.source.files[0].sha256 = std::string(64, 'c');
    CompareOptions o = relative(1e-6);
    o.ignore = {"frame"};
    return compare(e, document(b, "a.json"), o);
}

TEST(CompareOutput, JsonIsDeterministicAndComplete) {
    const Comparison c = mixed_comparison();
    const json j = to_json(c);
    EXPECT_EQ(j.dump(), to_json(mixed_comparison()).dump());
    std::vector<std::string> top;
    for (auto it = j.begin(); it != j.end(); ++it) top.push_back(it.key());
    EXPECT_EQ(top, (std::vector<std::string>{"format", "match", "metric", "tolerance", "ignore", "expected", "actual",
                                             "compared_order", "compared_values", "failed_values", "max_abs_difference",
                                             "max_rel_difference", "metadata", "coefficients", "directions", "notes"}));
    const json back = json::parse(j.dump());
    EXPECT_EQ(back["format"], "shprobe.compare/1");
    EXPECT_EQ(back["match"], false);
    EXPECT_EQ(back["metric"], "coefficients");
    EXPECT_EQ(back["tolerance"]["rel"], 1e-6);
    EXPECT_EQ(back["ignore"], json::array({"frame"}));
    EXPECT_EQ(back["expected"]["path"], "expected.json");
    EXPECT_EQ(back["failed_values"], c.failed_values);
    ASSERT_EQ(back["coefficients"].size(), c.coefficients.size());
    for (std::size_t i = 0; i < c.coefficients.size(); ++i) {
        const json& row = back["coefficients"][i];
        EXPECT_EQ(row["index"], c.coefficients[i].index);
        EXPECT_EQ(row["l"], c.coefficients[i].l);
        EXPECT_EQ(row["m"], c.coefficients[i].m);
        EXPECT_EQ(row["channel"], std::string(1, "rgb"[c.coefficients[i].channel]));
        EXPECT_EQ(row["expected"].get<double>(), c.coefficients[i].expected);
        EXPECT_EQ(row["actual"].get<double>(), c.coefficients[i].actual);
    }
    ASSERT_EQ(back["metadata"].size(), 2u);
    EXPECT_EQ(back["metadata"][0]["field"], "frame.yaw_degrees");
    EXPECT_EQ(back["metadata"][0]["ignored"], true);
    EXPECT_EQ(back["notes"].size(), 1u);

    CompareOptions o;
    o.metric = CompareMetric::irradiance;
    ResultDocument e = expected_doc(), a = e;
    a.irradiance.values[3][0] += 1;
    const json ji = to_json(compare(e, a, o));
    EXPECT_EQ(ji.dump(), to_json(compare(e, a, o)).dump());
    ASSERT_EQ(ji["directions"].size(), max_direction_rows);
    EXPECT_EQ(ji["directions"][0]["direction"].size(), 3u);
    EXPECT_EQ(ji["metric"], "irradiance");
}

std::vector<std::string> lines_of(const std::string& text) {
    std::vector<std::string> out;
    std::istringstream s(text);
    for (std::string line; std::getline(s, line);) out.push_back(line);
    return out;
}

TEST(CompareOutput, TableListsMetadataThenExactCoefficientsThenOneSummaryLine) {
    const Comparison c = mixed_comparison();
    const std::string table = to_table(c);
    ASSERT_FALSE(table.empty());
    EXPECT_EQ(table.back(), '\n');
    const std::vector<std::string> lines = lines_of(table);
    EXPECT_EQ(lines.front(), "metadata differences:");
    EXPECT_EQ(lines.back().rfind("MISMATCH: 2 of 27 values outside tolerance; 2 metadata differences ignored (radiance "
                                 "coefficients, l <= 2, abs 0, rel 1e-06); max |difference| 3.863e-01",
                                 0),
              0u)
        << lines.back();
    for (std::size_t i = 0; i + 1 < lines.size(); ++i) EXPECT_NE(lines[i].rfind("MATCH", 0), 0u) << lines[i];
    // Parse the coefficient rows back: every field, and expected/actual exact to the bit.
    std::size_t header = 0;
    while (header < lines.size() && lines[header].find("index") == std::string::npos) ++header;
    ASSERT_LT(header, lines.size());
    ASSERT_LT(header + c.coefficients.size(), lines.size());
    for (std::size_t i = 0; i < c.coefficients.size(); ++i) {
        std::istringstream row(lines[header + 1 + i]);
        int index = 0, l = 0, m = 0;
        std::string channel, expected, actual, difference;
        row >> index >> l >> m >> channel >> expected >> actual >> difference;
        const CoefficientDifference& d = c.coefficients[i];
        EXPECT_EQ(index, d.index);
        EXPECT_EQ(l, d.l);
        EXPECT_EQ(m, d.m);
        EXPECT_EQ(channel, std::string(1, "rgb"[d.channel]));
        EXPECT_EQ(std::bit_cast<std::uint64_t>(std::strtod(expected.c_str(), nullptr)), std::bit_cast<std::uint64_t>(d.expected))
            << expected;
        EXPECT_EQ(std::bit_cast<std::uint64_t>(std::strtod(actual.c_str(), nullptr)), std::bit_cast<std::uint64_t>(d.actual))
            << actual;
        EXPECT_NEAR(std::strtod(difference.c_str(), nullptr), d.difference, std::abs(d.difference) * 1e-3);
    }
    EXPECT_NE(table.find("note: source file 0 (\"sky.exr\"): content differs"), std::string::npos) << table;

    const ResultDocument e = expected_doc();
    const std::vector<std::string> same = lines_of(to_table(compare(e, e, CompareOptions{})));
    ASSERT_EQ(same.size(), 1u);
    EXPECT_EQ(same[0].rfind("MATCH: 27 values within tolerance (radiance coefficients, l <= 2, abs 0, rel 1e-09); max "
                            "|difference| 0.000e+00, max relative 0.000e+00",
                            0),
              0u)
        << same[0];
}

}  // namespace
}  // namespace shprobe
