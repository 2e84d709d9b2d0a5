// Numerical stress: extreme dynamic range, the largest and smallest maps, the highest orders, and the
// non-finite policies — each against an oracle written here, independently of the projector's sums.
//
// The main oracle is a compensated extended-precision sum of the exact texel integrals: every texel's
// value times the row and column factors of latlong.h, accumulated in long double with Neumaier's
// compensation. Its error is far below 1e-18 of the sum of magnitudes, so any difference larger than
// that is the library's (double lanes, row sums, the rotation to the output frame). Where a closed form
// exists (a constant sky with a sun, a hemisphere, a cube face) it is used as a second oracle, computed
// by Gauss–Legendre quadrature of eval_basis, which shares nothing with the separable factors.
#include <shprobe/bake.h>
#include <shprobe/error.h>
#include <shprobe/latlong.h>
#include <shprobe/projection.h>

#include <Imath/half.h>
#include <OpenImageIO/imageio.h>

#include <gtest/gtest.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>

#include "support.h"

namespace shprobe {
namespace {

namespace fs = std::filesystem;
using test::Image;
using test::max_abs_difference;
using test::run_shprobe;
constexpr double pi = std::numbers::pi;

// Every coefficient within this fraction of |L00| of the extended-precision reference. The library
// sums each row in four double lanes (W/4 products each, no compensation), the rows with Neumaier's
// sum, then rotates each band to the output frame: a few ulps of the largest term per step, 1e-16 to
// 1e-15 in all; 1e-12 is the bar the design sets for "exact".
constexpr double reference_tolerance = 1e-12;

// Neumaier's compensated sum in long double (64-bit mantissa on x86-64).
struct LongSum {
    long double sum = 0, compensation = 0;
    void add(long double v) {
        const long double t = sum + v;
        compensation += std::fabs(sum) >= std::fabs(v) ? (sum - t) + v : (v - t) + sum;
        sum = t;
    }
    double value() const { return static_cast<double>(sum + compensation); }
};

// Σ over texels of value · ∫_texel Y_lm in the map's pole frame, from latlong.h's exact factors.
SHCoefficients reference_pole_frame(const Image& im, int order) {
    const LatLongGeometry g(im.width, im.height, order);
    const std::size_t n = static_cast<std::size_t>(coefficient_count(order));
    std::vector<LongSum> sums(n * 3);
    for (int j = 0; j < im.height; ++j)
        for (int l = 0; l <= order; ++l)
            for (int m = -l; m <= l; ++m) {
                const long double rf = g.row_factor(j, l, std::abs(m));
                const double* cf = g.column_factors(m);
                LongSum* s = &sums[static_cast<std::size_t>(sh_index(l, m)) * 3];
                for (int i = 0; i < im.width; ++i)
                    for (int c = 0; c < 3; ++c) s[c].add(static_cast<long double>(im.at(i, j, c)) * rf * cf[i]);
            }
    SHCoefficients out(order);
    for (std::size_t k = 0; k < n; ++k)
        for (std::size_t c = 0; c < 3; ++c) out.values[k][c] = sums[k * 3 + c].value();
    return out;
}

SHCoefficients reference_output_frame(const Image& im, int order) { return to_output_frame(reference_pole_frame(im, order), {}); }

// max over coefficients and channels of |got − want| / |want L00| (of the same channel).
double worst_relative_to_l00(const SHCoefficients& got, const SHCoefficients& want) {
    double worst = 0;
    for (std::size_t i = 0; i < want.values.size(); ++i)
        for (std::size_t c = 0; c < 3; ++c)
            worst = std::max(worst, std::abs(got.values[i][c] - want.values[i][c]) / std::abs(want.values[0][c]));
    return worst;
}

void expect_matches_reference(const SHCoefficients& got, const SHCoefficients& want, const std::string& what) {
    ASSERT_EQ(got.order, want.order) << what;
    for (std::size_t c = 0; c < 3; ++c) ASSERT_NE(want.values[0][c], 0.0) << what;
    for (std::size_t i = 0; i < want.values.size(); ++i)
        for (std::size_t c = 0; c < 3; ++c) {
            ASSERT_TRUE(std::isfinite(got.values[i][c])) << what << ": index " << i;
            EXPECT_NEAR(got.values[i][c], want.values[i][c], reference_tolerance * std::abs(want.values[0][c]))
                << what << ": index " << i << " channel " << c;
        }
    std::cout << "[ stress   ] " << what << ": worst |error| / |L00| = " << worst_relative_to_l00(got, want) << "\n";
}

// The pole-frame sum alone, without the rotation: LatLongProjector against the reference.
SHCoefficients project_pole_frame(const Image& im, int order, NonFiniteOptions nonfinite = {}, TexelCensus* census = nullptr) {
    LatLongProjector projector(im.width, im.height, order, 0, nonfinite);
    projector.project(test::whole_band(im));
    const Projection p = projector.result();
    if (census) *census = p.census;
    return p.coefficients;
}

// Bakes `map` through the CLI and returns the parsed result.
nlohmann::json bake_cli(const std::vector<std::string>& args) {
    const test::ProcessResult r = run_shprobe(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    if (r.exit_code != 0) return nlohmann::json::object();
    return nlohmann::json::parse(r.out);
}

// Through the library (output and pole frames) and through the CLI on an EXR of the same texels.
void check_library_and_cli(const Image& im, int order, const std::string& what, const test::WriteOptions& exr = {}) {
    const SHCoefficients want = reference_output_frame(im, order);
    expect_matches_reference(project_latlong(im.texels.data(), im.width, im.height, order), want, what + " (project_latlong)");
    expect_matches_reference(project_pole_frame(im, order), reference_pole_frame(im, order), what + " (pole frame)");
    test::TempDir dir;
    const std::string map = dir.file("map.exr");
    test::write_image(map, im, exr);
    const nlohmann::json j = bake_cli({"bake", map, "-o", "-", "--order", std::to_string(order), "-q"});
    if (j.empty()) return;
    EXPECT_EQ(j.at("source").at("files").at(0).at("pixel_type"), exr.pixel_type);
    EXPECT_EQ(j.at("diagnostics").at("nonfinite_texels"), 0);
    expect_matches_reference(test::coefficients_from_json(j.at("radiance"), order), want, what + " (CLI, " + exr.pixel_type + " EXR)");
}

// ∫ Y_lm over the lat-long cell φ ∈ [φ0, φ1], θ ∈ [θ0, θ1] by n × n Gauss–Legendre of Y_lm(direction) sin θ,
// the direction from DESIGN.md's formula; long double sums.
SHCoefficients quadrature_cell(double phi0, double phi1, double theta0, double theta1, int order, int n = 32) {
    const GaussLegendre gl = gauss_legendre(n);
    std::vector<long double> acc(static_cast<std::size_t>(coefficient_count(order)));
    std::vector<double> y(acc.size());
    for (std::size_t a = 0; a < gl.nodes.size(); ++a)
        for (std::size_t b = 0; b < gl.nodes.size(); ++b) {
            const double theta = theta0 + (theta1 - theta0) * 0.5 * (gl.nodes[a] + 1);
            const double phi = phi0 + (phi1 - phi0) * 0.5 * (gl.nodes[b] + 1);
            const long double w = static_cast<long double>(gl.weights[a] * gl.weights[b]) * 0.25L * (theta1 - theta0) * (phi1 - phi0) * std::sin(theta);
            eval_basis(order, {std::sin(phi) * std::sin(theta), std::cos(theta), std::cos(phi) * std::sin(theta)}, y.data());
            for (std::size_t i = 0; i < y.size(); ++i) acc[i] += w * y[i];
        }
    SHCoefficients out(order);
    for (std::size_t i = 0; i < acc.size(); ++i) out.values[i] = {double(acc[i]), double(acc[i]), double(acc[i])};
    return out;
}

SHCoefficients quadrature_texel(int w, int h, int x, int y, int order) {
    return quadrature_cell(2 * pi * (double(x) / w - 0.5), 2 * pi * (double(x + 1) / w - 0.5), pi * y / h, pi * (y + 1) / h, order);
}

// --- dynamic range ---------------------------------------------------------------------------------

// A sun of 1e9 (a 3×2 patch) on a sky of 1e-3: twelve decades between the two. Checked against the
// reference sum and against the closed form sky·2√π δ_l0 + (sun − sky) Σ_patch ∫_texel Y_lm by quadrature.
TEST(StressDynamicRange, SunOfOneEBillionOnASkyOfOneThousandth) {
    const int w = 512, h = 256, order = 8;
    const float sky = 1e-3f, sun = 1e9f;
    Image im = test::constant_image(w, h, sky);
    const std::vector<std::pair<int, int>> patch = {{300, 60}, {301, 60}, {302, 60}, {300, 61}, {301, 61}, {302, 61}};
    for (auto [x, y] : patch)
        for (int c = 0; c < 3; ++c) im.at(x, y, c) = sun;
    check_library_and_cli(im, order, "sun 1e9 on sky 1e-3");

    SHCoefficients closed(order);
    for (auto [x, y] : patch) {
        const SHCoefficients cell = quadrature_texel(w, h, x, y, order);
        for (std::size_t i = 0; i < closed.values.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) closed.values[i][c] += (double(sun) - double(sky)) * cell.values[i][c];
    }
    for (std::size_t c = 0; c < 3; ++c) closed.values[0][c] += double(sky) * 2 * std::sqrt(pi);
    expect_matches_reference(project_latlong(im.texels.data(), w, h, order), closed, "sun 1e9 on sky 1e-3 vs closed form");
    // The sky is not lost under the sun: a sun-free copy differs from it by the sun's part alone.
    Image sky_only = test::constant_image(w, h, sky);
    const SHCoefficients s = project_latlong(sky_only.texels.data(), w, h, order);
    EXPECT_NEAR(s.values[0][0], double(sky) * 2 * std::sqrt(pi), reference_tolerance * double(sky));
}

// Texels log-uniform from 1e-30 to 3e38 (the float maximum is 3.4e38), independently per channel.
TEST(StressDynamicRange, TexelsFromOneEMinusThirtyToThreeEThirtyEight) {
    const int w = 256, h = 128, order = 6;
    std::mt19937_64 rng(20240615);
    std::uniform_real_distribution<double> exponent(-30, std::log10(3e38));
    Image im = test::constant_image(w, h, 0.0f);
    for (float& v : im.texels) v = static_cast<float>(std::pow(10.0, exponent(rng)));
    for (int c = 0; c < 3; ++c) {  // both ends present exactly
        im.at(0, 0, c) = 1e-30f;
        im.at(w - 1, h - 1, c) = 3e38f;
        im.at(w / 2, h / 2, c) = 3e38f;
    }
    check_library_and_cli(im, order, "1e-30 .. 3e38");
}

// 65504, the largest half, and the smallest normal and subnormal halves, in a half EXR: the values the
// file holds reach the projector unchanged (the reference uses the half-rounded values).
TEST(StressDynamicRange, HalfFloatMaximaInAHalfExr) {
    const int w = 128, h = 64, order = 6;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<float> u(0, 2);
    Image im = test::constant_image(w, h, 0.0f);
    for (float& v : im.texels) v = static_cast<float>(Imath::half(u(rng)));
    const float largest = static_cast<float>(std::numeric_limits<Imath::half>::max());
    ASSERT_EQ(largest, 65504.0f);
    for (int y = 0; y < h; y += 3)
        for (int x = y % 7; x < w; x += 5) im.at(x, y, (x + y) % 3) = largest;
    for (int x = 0; x < w; ++x) {
        im.at(x, h - 1, 0) = static_cast<float>(std::numeric_limits<Imath::half>::min());         // 6.1e-5
        im.at(x, h - 1, 1) = static_cast<float>(std::numeric_limits<Imath::half>::denorm_min());  // 6.0e-8
    }
    check_library_and_cli(im, order, "half maxima", {"half", "zip", 0, {}});
}

// Every texel a float subnormal (1.4e-45 … 1.2e-38): nothing may flush them to zero (FTZ/DAZ), in the
// decoder or the kernel; L00 is about 1e-38 and still relatively exact.
TEST(StressDynamicRange, FloatDenormals) {
    const int w = 256, h = 128, order = 6;
    std::mt19937_64 rng(3);
    std::uniform_int_distribution<std::uint32_t> bits(1, 0x007fffff);
    Image im = test::constant_image(w, h, 0.0f);
    for (float& v : im.texels) {
        v = std::bit_cast<float>(bits(rng));
        ASSERT_EQ(std::fpclassify(v), FP_SUBNORMAL);
    }
    check_library_and_cli(im, order, "float denormals");
    // The smallest subnormal alone, everywhere: the furnace at 1.4e-45.
    const Image tiny = test::constant_image(64, 32, std::numeric_limits<float>::denorm_min());
    const SHCoefficients c = project_latlong(tiny.texels.data(), 64, 32, 4);
    const double l00 = double(std::numeric_limits<float>::denorm_min()) * 2 * std::sqrt(pi);
    EXPECT_NEAR(c.values[0][0], l00, reference_tolerance * l00);
    for (std::size_t i = 1; i < c.values.size(); ++i) EXPECT_NEAR(c.values[i][0], 0.0, reference_tolerance * l00) << i;
}

// --- size ------------------------------------------------------------------------------------------

// The white furnace on a 16384×8192 float RGB map (1.5 GiB of texels), through the CLI. The file is
// written here one scanline at a time (a constant ZIP EXR is a few MiB); the bake streams it in
// bands. L00 = 2√π to 1e-12 relative, every other coefficient 0 to 1e-12 of L00 — the texel integrals
// telescope, so size costs no accuracy — and the peak memory stays far below the map's.
TEST(StressLarge, ConstantMap16384x8192ThroughTheCli) {
    const int w = 16384, h = 8192;
    test::TempDir dir;
    const std::string map = dir.file("big.exr");
    const auto start = std::chrono::steady_clock::now();
    {
        auto out = OIIO::ImageOutput::create(map);
        ASSERT_TRUE(out);
        OIIO::ImageSpec spec(w, h, 3, OIIO::TypeFloat);
        spec.attribute("compression", "zip");
        ASSERT_TRUE(out->open(map, spec)) << out->geterror();
        const std::vector<float> row(static_cast<std::size_t>(w) * 3, 1.0f);
        for (int y = 0; y < h; ++y) ASSERT_TRUE(out->write_scanline(y, 0, OIIO::TypeFloat, row.data())) << out->geterror();
        ASSERT_TRUE(out->close()) << out->geterror();
    }
    const double write_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    test::RunOptions run;
    run.timeout_seconds = 600;
    run.own_peak_rss = true;
    const test::ProcessResult r = run_shprobe({"bake", map, "-o", "-", "-q", "--threads", "2"}, run);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    RecordProperty("file_bytes", std::to_string(fs::file_size(map)));
    RecordProperty("write_seconds", std::to_string(write_seconds));
    RecordProperty("bake_seconds", std::to_string(r.seconds));
    RecordProperty("bake_max_rss_kib", std::to_string(r.max_rss_kib));
    std::cout << "[ stress   ] 16384x8192: file " << fs::file_size(map) << " bytes, written in " << write_seconds << " s, baked in "
              << r.seconds << " s, peak RSS " << r.max_rss_kib / 1024 << " MiB\n";
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j.at("diagnostics").at("texels"), std::uint64_t(w) * h);
    const SHCoefficients c = test::coefficients_from_json(j.at("radiance"), 2);
    const double l00 = 2 * std::sqrt(pi);
    constexpr double tolerance = 1e-12;  // relative to L00: "exact", as for every other furnace
    for (std::size_t ch = 0; ch < 3; ++ch) EXPECT_NEAR(c.values[0][ch], l00, tolerance * l00);
    for (std::size_t i = 1; i < c.values.size(); ++i)
        for (std::size_t ch = 0; ch < 3; ++ch) EXPECT_NEAR(c.values[i][ch], 0.0, tolerance * l00) << "index " << i;
    // Holding the map would take 1.5 GiB. The bound is 128 MiB: two bands of 8 MiB and OpenEXR's line
    // buffers (a 16-row ZIP chunk of 16384 float texels, twice per decoder thread) come to about 52 MiB
    // (bench/memory.sh measures it). The sanitizers' shadow memory and quarantine are not shprobe's.
#if defined(__SANITIZE_ADDRESS__)
    constexpr long bound_kib = 512L * 1024;
#else
    constexpr long bound_kib = 128L * 1024;
#endif
    EXPECT_LT(r.max_rss_kib, bound_kib) << "peak RSS " << r.max_rss_kib << " KiB";
}

// The smallest lat-long map, 2×1: two texels, each a hemisphere (x < 0 on the left, x > 0 on the
// right). Closed form to order 2 — L00 = √π (a + b), L11 = √(3/4π) π (b − a), the rest 0 — and every
// band up to 8 against quadrature of each hemisphere; through the library and the CLI.
TEST(StressSmallest, TwoByOneLatLong) {
    Image im = test::constant_image(2, 1, 0.0f);
    const RGB a{1, 2, 3}, b{5, 7, 11};
    for (int c = 0; c < 3; ++c) {
        im.at(0, 0, c) = float(a[c]);
        im.at(1, 0, c) = float(b[c]);
    }
    const int order = 8;
    const SHCoefficients left = quadrature_cell(-pi, 0, 0, pi, order, 64), right = quadrature_cell(0, pi, 0, pi, order, 64);
    SHCoefficients want(order);
    for (std::size_t i = 0; i < want.values.size(); ++i)
        for (std::size_t c = 0; c < 3; ++c) want.values[i][c] = a[c] * left.values[i][c] + b[c] * right.values[i][c];
    // 1e-13: the quadrature (64 × 64 nodes on a smooth integrand) is good to a few 1e-16.
    constexpr double exact = 1e-13;
    for (std::size_t c = 0; c < 3; ++c) {
        EXPECT_NEAR(want.values[0][c], std::sqrt(pi) * (a[c] + b[c]), exact);
        EXPECT_NEAR(want.at(1, 1)[c], std::sqrt(3 / (4 * pi)) * pi * (b[c] - a[c]), exact);
    }
    for (int l = 0; l <= 2; ++l)
        for (int m = -l; m <= l; ++m) {
            if (l == 0 || (l == 1 && m == 1)) continue;
            EXPECT_NEAR(want.at(l, m)[0], 0.0, exact) << l << "," << m;
        }

    EXPECT_LT(max_abs_difference(project_latlong(im.texels.data(), 2, 1, order), want), exact);
    test::TempDir dir;
    test::write_image(dir.file("tiny.exr"), im);
    const nlohmann::json j = bake_cli({"bake", dir.file("tiny.exr"), "--order", "8"});
    if (j.empty()) return;
    EXPECT_EQ(j.at("source").at("layout"), "latlong");
    EXPECT_LT(max_abs_difference(test::coefficients_from_json(j.at("radiance"), order), want), exact);
}

// ∫ Y_lm over cube face f (directions whose major axis is face f's) by 64 × 64 Gauss–Legendre over
// the face square: dω = du dv / (1 + u² + v²)^{3/2}.
SHCoefficients quadrature_face(int face, int order) {
    const GaussLegendre gl = gauss_legendre(64);
    std::vector<long double> acc(static_cast<std::size_t>(coefficient_count(order)));
    std::vector<double> y(acc.size());
    const int axis = face / 2;
    const double sign = face % 2 == 0 ? 1 : -1;
    for (std::size_t a = 0; a < gl.nodes.size(); ++a)
        for (std::size_t b = 0; b < gl.nodes.size(); ++b) {
            const double u = gl.nodes[a], v = gl.nodes[b];
            const double r = std::sqrt(1 + u * u + v * v);
            double d[3];
            d[axis] = sign / r;
            d[(axis + 1) % 3] = u / r;
            d[(axis + 2) % 3] = v / r;
            eval_basis(order, {d[0], d[1], d[2]}, y.data());
            const long double w = static_cast<long double>(gl.weights[a] * gl.weights[b]) / (r * r * r);
            for (std::size_t i = 0; i < y.size(); ++i) acc[i] += w * y[i];
        }
    SHCoefficients out(order);
    for (std::size_t i = 0; i < acc.size(); ++i) out.values[i] = {double(acc[i]), double(acc[i]), double(acc[i])};
    return out;
}

// Cube maps of 1×1 faces — a 6×1 strip and a 3×4 vertical cross — each face one texel with its own
// value: the coefficients are Σ_f v_f ∫_face Y_lm (the orientation of a one-texel face is moot).
TEST(StressSmallest, OneTexelFacesOfAStripAndACross) {
    const int order = 6;
    const RGB values[6] = {{1, 0.5, 0.25}, {2, 1, 3}, {4, 8, 16}, {0.125, 3, 5}, {7, 6, 5}, {9, 10, 0.5}};
    SHCoefficients want(order);
    for (int f = 0; f < 6; ++f) {
        const SHCoefficients q = quadrature_face(f, order);
        for (std::size_t i = 0; i < want.values.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) want.values[i][c] += values[f][c] * q.values[i][c];
    }
    double total[3] = {0, 0, 0};
    for (const RGB& v : values)
        for (int c = 0; c < 3; ++c) total[c] += v[c];
    for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(want.values[0][c], total[c] * 2 * std::sqrt(pi) / 6, 1e-13);

    Image strip = test::constant_image(6, 1, 0.0f);
    Image cross = test::constant_image(3, 4, 0.0f);
    const std::pair<int, int> cell[6] = {{2, 1}, {0, 1}, {1, 0}, {1, 2}, {1, 1}, {1, 3}};  // +X −X +Y −Y +Z −Z
    for (int f = 0; f < 6; ++f)
        for (int c = 0; c < 3; ++c) {
            strip.at(f, 0, c) = float(values[f][c]);
            cross.at(cell[f].first, cell[f].second, c) = float(values[f][c]);
        }
    test::TempDir dir;
    for (const auto& [name, im, layout] : {std::tuple{"strip", strip, "hstrip"}, std::tuple{"cross", cross, "vcross"}}) {
        const std::string path = dir.file(std::string(name) + ".exr");
        test::write_image(path, im);
        const nlohmann::json j = bake_cli({"bake", path, "--order", std::to_string(order)});
        if (j.empty()) continue;
        EXPECT_EQ(j.at("source").at("layout"), layout);
        EXPECT_EQ(j.at("source").at("face_size"), 1);
        // 1e-13: the quadrature is good to a few 1e-16 and the exact face integrals to rounding.
        EXPECT_LT(max_abs_difference(test::coefficients_from_json(j.at("radiance"), order), want), 1e-13) << name;
    }
}

// --- order -----------------------------------------------------------------------------------------

// ∫ Y_i Y_j = δ_ij for every pair up to max_order (32, the highest the truncation estimate projects):
// the product has degree ≤ 64, which N + 1 Gauss–Legendre nodes in z times 2N + 2 longitudes integrate
// exactly. 1e-12: each entry sums 2178 products of basis values up to √((2l+1)/(4π)) ≈ 2.3; rounding
// leaves a few 1e-15. Overflow or a lost normalisation (K_lm falls to 1e-40 at m = 32) would show here.
TEST(StressOrder, BasisIsOrthonormalUpToTheMaximumOrder) {
    const int order = max_order, n = coefficient_count(order);
    const GaussLegendre gl = gauss_legendre(order + 1);
    const int longitudes = 2 * order + 2;
    std::vector<double> gram(static_cast<std::size_t>(n) * n, 0.0), y(static_cast<std::size_t>(n));
    for (std::size_t a = 0; a < gl.nodes.size(); ++a) {
        const double z = gl.nodes[a], s = std::sqrt(1 - z * z);
        for (int k = 0; k < longitudes; ++k) {
            const double phi = 2 * pi * k / longitudes;
            eval_basis(order, {s * std::cos(phi), s * std::sin(phi), z}, y.data());
            const double w = gl.weights[a] * 2 * pi / longitudes;
            for (int i = 0; i < n; ++i) {
                const double wy = w * y[static_cast<std::size_t>(i)];
                double* row = &gram[static_cast<std::size_t>(i) * n];
                for (int j = 0; j <= i; ++j) row[j] += wy * y[static_cast<std::size_t>(j)];
            }
        }
    }
    double worst = 0;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j <= i; ++j) {
            const double g = gram[static_cast<std::size_t>(i) * n + j];
            ASSERT_TRUE(std::isfinite(g)) << i << "," << j;
            worst = std::max(worst, std::abs(g - (i == j ? 1.0 : 0.0)));
        }
    std::cout << "[ stress   ] orthonormality to order " << order << ": worst |G - I| = " << worst << "\n";
    EXPECT_LT(worst, 1e-12);
}

// At the maximum bake order the exact texel integrals still match brute-force quadrature, at the
// equator and at the poles (where Y_30,30 ~ sin³⁰θ is 1e-40 of its peak): 1e-11 of the texel's solid
// angle plus 1e-9 of each value — the quadrature's own error at band 30 over a cell is ~1e-14 Ω.
TEST(StressOrder, TexelIntegralsAtTheMaximumBakeOrder) {
    const int w = 256, h = 128, order = max_bake_order;
    for (auto [x, y] : {std::pair{17, 0}, {128, 63}, {200, 127}, {3, 40}}) {
        Image im = test::constant_image(w, h, 0.0f);
        for (int c = 0; c < 3; ++c) im.at(x, y, c) = 1.0f;
        const SHCoefficients got = project_latlong(im.texels.data(), w, h, order);
        const SHCoefficients want = quadrature_texel(w, h, x, y, order);
        const double omega = latlong_texel_solid_angle(w, h, y);
        for (std::size_t i = 0; i < want.values.size(); ++i) {
            ASSERT_TRUE(std::isfinite(got.values[i][0]));
            EXPECT_NEAR(got.values[i][0], want.values[i][0], 1e-11 * omega + 1e-9 * std::abs(want.values[i][0])) << "index " << i << " texel " << x << ", " << y;
        }
    }
}

Image random_map(int w, int h, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(0, 1);
    Image im = test::constant_image(w, h, 0.0f);
    for (float& v : im.texels) v = u(rng);
    return im;
}

// A yaw of k whole columns (360° k / W) is the same as shifting the map k columns to the right
// (toward +X from +Z), at the maximum bake order, for a map of independent random texels (all bands
// present). The two paths share no rounding: one rotates by SHRotation, the other moves the texels
// under different column factors. 1e-12 of L00, as for every other "exact" result; rounding leaves ~1e-15.
TEST(StressOrder, YawByWholeColumnsIsShiftingTheMap) {
    const int w = 64, h = 32, order = max_bake_order;
    const Image im = random_map(w, h, 5);
    for (int k : {1, 7, 32, 63}) {
        Image shifted = im;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                for (int c = 0; c < 3; ++c) shifted.at((x + k) % w, y, c) = im.at(x, y, c);
        FrameOptions yaw;
        yaw.yaw_degrees = 360.0 * k / w;
        const SHCoefficients rotated = project_latlong(im.texels.data(), w, h, order, 1, yaw);
        const SHCoefficients moved = project_latlong(shifted.texels.data(), w, h, order);
        const double worst = worst_relative_to_l00(rotated, moved);
        std::cout << "[ stress   ] yaw by " << k << " columns at order " << order << ": worst |error| / |L00| = " << worst << "\n";
        EXPECT_LT(worst, reference_tolerance) << "k = " << k;
    }
}

// Any rotation keeps the energy of each band (Σ_m L_lm², rotation being orthogonal within a band): a
// yaw of 37°, Z-up and a mirror at the maximum bake order. 1e-12 of the band's energy (plus 1e-24 of
// L00², for bands that are nearly empty).
TEST(StressOrder, RotationKeepsTheEnergyOfEveryBand) {
    const int w = 64, h = 32, order = max_bake_order;
    const Image im = random_map(w, h, 9);
    FrameOptions f;
    f.yaw_degrees = 37;
    f.up = UpAxis::z;
    f.mirror_x = true;
    const SHCoefficients a = project_latlong(im.texels.data(), w, h, order), b = project_latlong(im.texels.data(), w, h, order, 1, f);
    for (int l = 0; l <= order; ++l) {
        double ea = 0, eb = 0;
        for (int m = -l; m <= l; ++m) {
            ea += a.at(l, m)[0] * a.at(l, m)[0];
            eb += b.at(l, m)[0] * b.at(l, m)[0];
        }
        EXPECT_NEAR(eb, ea, 1e-12 * ea + 1e-24 * a.values[0][0] * a.values[0][0]) << "band " << l;
    }
}

// The maximum order is the documented one and the one enforced: --order 30 bakes (961 coefficients),
// --order 31 is a usage error naming the flag and the range; the man page says "At most 30".
TEST(StressOrder, TheMaximumOrderIsDocumentedAndEnforced) {
    ASSERT_EQ(max_bake_order, 30);
    test::TempDir dir;
    const std::string map = dir.file("m.exr");
    test::write_image(map, random_map(64, 32, 1));
    const nlohmann::json j = bake_cli({"bake", map, "--order", std::to_string(max_bake_order)});
    if (!j.empty()) {
        EXPECT_EQ(j.at("basis").at("count"), coefficient_count(max_bake_order));
        for (const auto& v : j.at("radiance"))
            for (const auto& x : v) EXPECT_TRUE(x.is_number()) << "a non-finite coefficient was written as " << x;
    }
    const test::ProcessResult r = run_shprobe({"bake", map, "--order", std::to_string(max_bake_order + 1), "-o", dir.file("o.json")});
    EXPECT_EQ(r.exit_code, static_cast<int>(ExitCode::usage));
    EXPECT_EQ(r.err, "shprobe: usage: --order: 31 is outside 0..30\n");
    EXPECT_FALSE(fs::exists(dir.file("o.json")));
    BakeOptions o;
    o.inputs = {map};
    o.order = max_bake_order + 1;
    EXPECT_THROW(validate(o), Error);
    const std::string man = test::read_text_file(std::string(SHPROBE_SOURCE_DIR) + "/man/shprobe.1");
    EXPECT_NE(man.find("At most " + std::to_string(max_bake_order) + "."), std::string::npos);
}

// --- policies --------------------------------------------------------------------------------------

struct Poisoned {
    Image map;
    std::uint64_t nonfinite = 0, negative = 0;
};

// A sky with NaN, +Inf and −Inf texels in several rows and channels (the first, in reading order, at
// (10, 4, G)) and a few finite negative texels.
Poisoned poisoned_sky() {
    Poisoned p{test::sky(64, 32)};
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    struct Texel {
        int x, y, c;
        float v;
    };
    for (const Texel& t : {Texel{40, 4, 2, -inf}, Texel{10, 4, 1, nan}, Texel{3, 20, 0, inf}, Texel{63, 31, 2, inf}, Texel{0, 31, 0, -inf},
                           Texel{33, 16, 1, nan}, Texel{33, 16, 2, inf}}) {
        p.map.at(t.x, t.y, t.c) = t.v;
        ++p.nonfinite;
    }
    for (auto [x, y] : {std::pair{5, 5}, {6, 30}}) {
        p.map.at(x, y, 0) = -0.5f;
        ++p.negative;
    }
    return p;
}

Image replaced(const Image& im, float nan_value, float inf_value) {
    Image out = im;
    for (float& v : out.texels)
        if (std::isnan(v))
            v = nan_value;
        else if (std::isinf(v))
            v = v > 0 ? inf_value : -inf_value;
    return out;
}

// Under zero and clamp=V the coefficients are those of the map with the texels replaced (NaN → 0,
// ±Inf → 0 or ±V), bit for bit: the replaced row goes through the same sums. Counts and the first
// texel are reported; under error the bake fails naming both.
TEST(StressPolicy, NonFiniteTexelsUnderEachPolicy) {
    const Poisoned p = poisoned_sky();
    const int order = 4;
    test::TempDir dir;
    const std::string map = dir.file("poisoned.exr"), out = dir.file("out.json");
    test::write_image(map, p.map);

    const test::ProcessResult fail = run_shprobe({"bake", map, "-o", out});
    EXPECT_EQ(fail.exit_code, static_cast<int>(ExitCode::bad_input));
    EXPECT_EQ(fail.err, "shprobe: read: " + quote(map) + ": 7 non-finite texel value(s) (NaN or infinity), the first at texel (10, 4, G)"
                        "; use --nonfinite zero or --nonfinite clamp=V to bake anyway\n");
    EXPECT_FALSE(fs::exists(out));
    TexelCensus census;
    project_pole_frame(p.map, order, {NonFinitePolicy::error, 0}, &census);
    EXPECT_EQ(census.nonfinite, p.nonfinite);

    struct Case {
        std::string flag;
        NonFiniteOptions options;
        Image clean;
    };
    for (const Case& k : {Case{"zero", {NonFinitePolicy::zero, 0}, replaced(p.map, 0, 0)},
                          Case{"clamp=1000", {NonFinitePolicy::clamp, 1000}, replaced(p.map, 0, 1000)},
                          Case{"clamp=3.4028234663852886e38", {NonFinitePolicy::clamp, std::numeric_limits<float>::max()},
                               replaced(p.map, 0, std::numeric_limits<float>::max())}}) {
        SCOPED_TRACE(k.flag);
        const SHCoefficients got = project_pole_frame(p.map, order, k.options, &census);
        EXPECT_EQ(got, project_pole_frame(k.clean, order));
        EXPECT_EQ(census.nonfinite, p.nonfinite);
        EXPECT_EQ(census.negative, p.negative);  // a −Inf becoming −V is counted as non-finite, not negative
        ASSERT_TRUE(census.first_nonfinite);
        EXPECT_EQ(census.first_nonfinite->x, 10);
        EXPECT_EQ(census.first_nonfinite->y, 4);
        EXPECT_EQ(census.first_nonfinite->channel, 1);
        // And the independent reference of the replaced map.
        expect_matches_reference(to_output_frame(got, {}), reference_output_frame(k.clean, order), "--nonfinite " + k.flag);

        // Through the CLI: the same numbers as a bake of the replaced map.
        const nlohmann::json j = bake_cli({"bake", map, "-o", "-", "--order", std::to_string(order), "--nonfinite", k.flag, "-q"});
        const std::string clean = dir.file("clean.exr");
        test::write_image(clean, k.clean);
        const nlohmann::json c = bake_cli({"bake", clean, "-o", "-", "--order", std::to_string(order), "-q"});
        if (j.empty() || c.empty()) continue;
        EXPECT_EQ(j.at("radiance"), c.at("radiance"));
        EXPECT_EQ(j.at("irradiance"), c.at("irradiance"));
        const nlohmann::json& d = j.at("diagnostics");
        EXPECT_EQ(d.at("nonfinite_texels"), p.nonfinite);
        EXPECT_EQ(d.at("negative_texels"), p.negative);
        EXPECT_EQ(d.at("first_nonfinite_texel"), (nlohmann::json{{"x", 10}, {"y", 4}, {"channel", 1}}));
        EXPECT_EQ(j.at("options").at("nonfinite"), k.flag == "zero" ? "zero" : to_string(k.options));
    }
}

// An all-zero map: every coefficient exactly 0, nothing negative, the minimum irradiance 0 and not
// negative, the truncation estimate 0 (not 0/0).
TEST(StressPolicy, AllZeroMap) {
    const Image im = test::constant_image(64, 32, 0.0f);
    const SHCoefficients c = project_latlong(im.texels.data(), 64, 32, 8);
    EXPECT_EQ(c, SHCoefficients(8));
    test::TempDir dir;
    test::write_image(dir.file("zero.exr"), im);
    const nlohmann::json j = bake_cli({"bake", dir.file("zero.exr")});
    if (j.empty()) return;
    for (const char* key : {"radiance", "irradiance"})
        for (const auto& v : j.at(key))
            for (const auto& x : v) EXPECT_EQ(x.get<double>(), 0.0) << key;
    const nlohmann::json& d = j.at("diagnostics");
    EXPECT_EQ(d.at("negative_texels"), 0);
    EXPECT_EQ(d.at("min_irradiance").at("negative"), false);
    for (const auto& m : d.at("min_irradiance").at("per_channel")) EXPECT_EQ(m.at("value").get<double>(), 0.0);
    for (const auto& v : d.at("truncation").at("relative_rms")) EXPECT_EQ(v.get<double>(), 0.0);
}

// An all-negative map: a constant −2 gives L00 = −4√π and 0 elsewhere (to 1e-12 of L00), every texel
// channel counted negative, and the minimum irradiance −2π (1e-12 relative: the coefficients are
// exact and every direction is a minimum), reported negative. A random negative map matches the
// reference sum.
TEST(StressPolicy, AllNegativeMap) {
    const int w = 64, h = 32;
    const Image im = test::constant_image(w, h, -2.0f);
    test::TempDir dir;
    test::write_image(dir.file("neg.exr"), im);
    const nlohmann::json j = bake_cli({"bake", dir.file("neg.exr"), "-q"});
    if (j.empty()) return;
    const SHCoefficients c = test::coefficients_from_json(j.at("radiance"), 2);
    const double l00 = -4 * std::sqrt(pi);
    for (std::size_t ch = 0; ch < 3; ++ch) EXPECT_NEAR(c.values[0][ch], l00, 1e-12 * std::abs(l00));
    for (std::size_t i = 1; i < c.values.size(); ++i) EXPECT_NEAR(c.values[i][0], 0.0, 1e-12 * std::abs(l00)) << i;
    const nlohmann::json& d = j.at("diagnostics");
    EXPECT_EQ(d.at("negative_texels"), std::uint64_t(w) * h * 3);
    EXPECT_EQ(d.at("min_irradiance").at("negative"), true);
    for (const auto& m : d.at("min_irradiance").at("per_channel")) EXPECT_NEAR(m.at("value").get<double>(), -2 * pi, 1e-12 * 2 * pi);

    Image random = random_map(w, h, 13);
    for (float& v : random.texels) v = -(v + 1e-3f);
    check_library_and_cli(random, 6, "all-negative random map");
    TexelCensus census;
    project_pole_frame(random, 2, {}, &census);
    EXPECT_EQ(census.negative, std::uint64_t(w) * h * 3);
}

}  // namespace
}  // namespace shprobe
