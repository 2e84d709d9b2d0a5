// The lat-long projection against closed forms and independent brute-force quadrature.
#include <shprobe/bake.h>
#include <shprobe/latlong.h>
#include <shprobe/projection.h>

#include <ImfEnvmap.h>
#include <ImathBox.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <tuple>
#include <numbers>
#include <random>

#include "support.h"
#include "testing.h"  // src/: the library's test switches

namespace shprobe {
namespace {

using test::Image;
constexpr double pi = std::numbers::pi;

SHCoefficients project(const Image& im, int order, const FrameOptions& frame = {}, int threads = 1,
                       LatLongConvention convention = LatLongConvention::cells) {
    return project_latlong(im.texels.data(), im.width, im.height, order, threads, frame, convention);
}

using test::max_abs_difference;

// A constant radiance of 1 gives L00 = ∫ Y00 = 4π/√(4π) = 2√π, and 0 for every other coefficient,
// at any size: the texel integrals telescope exactly. 1e-12 relative is the bar the design sets for
// "exact"; rounding leaves a few 1e-16.
TEST(WhiteFurnace, ExactAtEverySize) {
    constexpr double tolerance = 1e-12;
    const double l00 = 2 * std::sqrt(pi);
    for (int h : {1, 2, 3, 5, 7, 16, 101, 256, 1000}) {
        const Image im = test::constant_image(2 * h, h, 1.0f);
        const SHCoefficients c = project(im, 8);
        for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(c.values[0][ch], l00, tolerance * l00) << 2 * h << "x" << h;
        for (std::size_t i = 1; i < c.values.size(); ++i)
            for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(c.values[i][ch], 0.0, tolerance * l00) << "index " << i << " at " << 2 * h << "x" << h;
    }
}

TEST(WhiteFurnace, ExactUnderOpenExrConvention) {
    constexpr double tolerance = 1e-12;
    const double l00 = 2 * std::sqrt(pi);
    for (int h : {2, 3, 9, 64}) {
        const Image im = test::constant_image(2 * h, h, 1.0f);
        const SHCoefficients c = project(im, 6, {}, 1, LatLongConvention::openexr);
        EXPECT_NEAR(c.values[0][1], l00, tolerance * l00);
        for (std::size_t i = 1; i < c.values.size(); ++i) EXPECT_NEAR(c.values[i][1], 0.0, tolerance * l00) << i;
    }
}

// 1 above the horizon, 0 below: L00 = √π, L1−1 = √(3/4π)·π, and every other coefficient of order ≤ 2
// is 0 (by symmetry of the upper hemisphere about the y axis, ∫_upper (3z² − 1) = ∫_upper (x² − y²) = 0).
// Odd bands above 1 do not vanish (they are the step's own detail).
TEST(HemisphereStep, ExactCoefficients) {
    constexpr double tolerance = 1e-13;
    for (int h : {2, 10, 64, 512}) {
        Image im = test::constant_image(2 * h, h, 0.0f);
        for (int y = 0; y < h / 2; ++y)
            for (int x = 0; x < 2 * h; ++x)
                for (int c = 0; c < 3; ++c) im.at(x, y, c) = 1.0f;
        const SHCoefficients c = project(im, 2);
        for (int ch = 0; ch < 3; ++ch) {
            EXPECT_NEAR(c.at(0, 0)[ch], std::sqrt(pi), tolerance);
            EXPECT_NEAR(c.at(1, -1)[ch], std::sqrt(3 / (4 * pi)) * pi, tolerance);
            EXPECT_NEAR(c.at(1, -1)[ch], 0.488603 * pi, 2e-6);  // the seed's six digits, times π
        }
        for (int l = 0; l <= 2; ++l)
            for (int m = -l; m <= l; ++m) {
                if ((l == 0 && m == 0) || (l == 1 && m == -1)) continue;
                EXPECT_NEAR(c.at(l, m)[0], 0.0, tolerance) << "L" << l << "," << m;
            }
    }
}

// The integral of Y_lm over one texel by brute force: 2-D Gauss–Legendre (24 × 24 nodes) in θ and φ
// of Y_lm(direction) sin θ, with the direction from the texel's own formula. Independent of the
// projector's separable factors, its Fourier series and its frame rotation.
SHCoefficients brute_force_cell(double phi0, double phi1, double theta0, double theta1, int order,
                                const std::function<Vec3(double, double)>& direction) {
    const GaussLegendre gl = gauss_legendre(24);
    SHCoefficients out(order);
    std::vector<double> y(static_cast<std::size_t>(coefficient_count(order)));
    for (std::size_t a = 0; a < gl.nodes.size(); ++a)
        for (std::size_t b = 0; b < gl.nodes.size(); ++b) {
            const double theta = theta0 + (theta1 - theta0) * 0.5 * (gl.nodes[a] + 1);
            const double phi = phi0 + (phi1 - phi0) * 0.5 * (gl.nodes[b] + 1);
            const double w = gl.weights[a] * gl.weights[b] * 0.25 * (theta1 - theta0) * (phi1 - phi0) * std::sin(theta);
            eval_basis(order, direction(phi, theta), y.data());
            for (std::size_t i = 0; i < y.size(); ++i)
                for (int c = 0; c < 3; ++c) out.values[i][c] += w * y[i];
        }
    return out;
}

Vec3 cell_direction(double phi, double theta) {
    return {std::sin(phi) * std::sin(theta), std::cos(theta), std::cos(phi) * std::sin(theta)};
}

// A single hot texel gives exactly its texel integral. The brute-force quadrature is good to ~1e-15
// on a cell; 1e-12 of the texel's solid angle covers the cancellation in the row factors.
TEST(HotTexel, MatchesBruteForceTexelIntegral) {
    const int w = 64, h = 32, order = 6;
    for (auto [x, y] : {std::pair{0, 0}, {17, 5}, {47, 16}, {63, 31}, {31, 15}}) {
        Image im = test::constant_image(w, h, 0.0f);
        for (int c = 0; c < 3; ++c) im.at(x, y, c) = 1.0f;
        const SHCoefficients got = project(im, order);
        const double phi0 = 2 * pi * (double(x) / w - 0.5), phi1 = 2 * pi * (double(x + 1) / w - 0.5);
        const double t0 = pi * y / h, t1 = pi * (y + 1) / h;
        const SHCoefficients want = brute_force_cell(phi0, phi1, t0, t1, order, cell_direction);
        const double tolerance = 1e-12 * latlong_texel_solid_angle(w, h, y);
        EXPECT_LT(max_abs_difference(got, want), tolerance) << "texel " << x << ", " << y;
    }
}

// At the poles of a tall map the texel integrals are tiny (Y_22 ~ sin²θ) and still exact relative to
// themselves: 1e-9 of each coefficient's own size (plus 1e-14 of the texel's solid angle for the ones
// that vanish).
TEST(HotTexel, PoleTexelsOfATallMapAreRelativelyExact) {
    const int w = 4096, h = 2048, order = 4;
    for (auto [x, y] : {std::pair{5, 0}, {3000, 2047}, {100, 1}}) {
        Image im = test::constant_image(w, h, 0.0f);
        for (int c = 0; c < 3; ++c) im.at(x, y, c) = 1.0f;
        const SHCoefficients got = project(im, order);
        const double phi0 = 2 * pi * (double(x) / w - 0.5), phi1 = 2 * pi * (double(x + 1) / w - 0.5);
        const SHCoefficients want = brute_force_cell(phi0, phi1, pi * y / h, pi * (y + 1) / h, order, cell_direction);
        const double omega = latlong_texel_solid_angle(w, h, y);
        for (std::size_t i = 0; i < want.values.size(); ++i)
            EXPECT_NEAR(got.values[i][0], want.values[i][0], 1e-9 * std::abs(want.values[i][0]) + 1e-14 * omega)
                << "index " << i << " texel " << x << ", " << y;
    }
}

// Under OpenEXR's convention the hot texel's cell is the one around Imf::LatLongMap's pixel centre,
// clipped to the sphere; its centre direction is OpenEXR's own.
TEST(HotTexel, OpenExrConventionMatchesImfLatLongMap) {
    const int w = 32, h = 16, order = 4;
    const Imath::Box2i window({0, 0}, {w - 1, h - 1});
    for (auto [x, y] : {std::pair{0, 0}, {5, 3}, {16, 8}, {31, 15}, {20, 0}}) {
        Image im = test::constant_image(w, h, 0.0f);
        for (int c = 0; c < 3; ++c) im.at(x, y, c) = 1.0f;
        const SHCoefficients got = project(im, order, {}, 1, LatLongConvention::openexr);
        // Longitude = −2π(x/(W−1) − ½), latitude = −π(y/(H−1) − ½); colatitude θ = π/2 − latitude.
        auto lon = [&](double px) { return -2 * pi * (px / (w - 1) - 0.5); };
        auto colat = [&](double py) { return pi / 2 + pi * (py / (h - 1) - 0.5); };
        const double phi_a = std::clamp(lon(x + 0.5), -pi, pi), phi_b = std::clamp(lon(x - 0.5), -pi, pi);
        const double t0 = std::clamp(colat(y - 0.5), 0.0, pi), t1 = std::clamp(colat(y + 0.5), 0.0, pi);
        const SHCoefficients want = brute_force_cell(phi_a, phi_b, t0, t1, order, cell_direction);
        EXPECT_LT(max_abs_difference(got, want), 1e-13) << "texel " << x << ", " << y;
        // The centre of the cell is OpenEXR's direction for the pixel.
        const Imath::V3f d = Imf::LatLongMap::direction(window, Imath::V2f(float(x), float(y)));
        const Vec3 mine = cell_direction(lon(x), colat(y));
        EXPECT_NEAR(mine.x, d.x, 1e-6);
        EXPECT_NEAR(mine.y, d.y, 1e-6);
        EXPECT_NEAR(mine.z, d.z, 1e-6);
    }
}

// A band-limited function sampled at texel centres: the coefficients converge to the closed form
// (the function's own coefficients) at second order in the texel size.
TEST(SmoothFunction, ConvergesToClosedFormCoefficients) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1, 1);
    SHCoefficients truth(3);
    for (RGB& v : truth.values) v = {u(rng), u(rng), u(rng)};
    double previous = 0;
    for (int h : {16, 32, 64, 128, 256}) {
        const Image im = test::latlong_image(2 * h, h, [&](const Vec3& d) { return evaluate(truth, d); });
        const double err = max_abs_difference(project(im, 3), truth);
        if (previous > 0) {
            EXPECT_LT(err, previous / 3) << "at height " << h;  // ~4× per doubling
        }
        previous = err;
    }
    EXPECT_LT(previous, 1e-4);
}

Image patch_toward(const Vec3& target, int w = 64) {
    return test::latlong_image(w, w / 2, [&](const Vec3& d) {
        const double c = d.x * target.x + d.y * target.y + d.z * target.z;
        const double v = c > 0.95 ? 1.0 : 0.0;
        return RGB{v, v, v};
    });
}

// Energy toward ±X, ±Y, ±Z lands in L11, L1−1, L10 with the sign of the axis.
TEST(Orientation, AxesLandInBandOneWithTheirSigns) {
    struct Case {
        Vec3 axis;
        int m;
        double sign;
    };
    for (const Case& k : {Case{{1, 0, 0}, 1, 1}, Case{{-1, 0, 0}, 1, -1}, Case{{0, 1, 0}, -1, 1}, Case{{0, -1, 0}, -1, -1},
                          Case{{0, 0, 1}, 0, 1}, Case{{0, 0, -1}, 0, -1}}) {
        const SHCoefficients c = project(patch_toward(k.axis), 2);
        const double l1 = c.at(1, k.m)[0];
        EXPECT_GT(l1 * k.sign, 0.0);
        for (int m = -1; m <= 1; ++m)
            if (m != k.m) {
                EXPECT_LT(std::abs(c.at(1, m)[0]), 1e-3 * std::abs(l1));
            }
    }
}

Image random_image(int w, int h, unsigned seed, float lo = 0, float hi = 2) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(lo, hi);
    Image im = test::constant_image(w, h, 0.0f);
    for (float& v : im.texels) v = u(rng);
    return im;
}

// A yaw of 360°·k/W is the same environment as the map shifted k columns to the right.
TEST(Frame, YawByWholeColumnsEqualsShiftedMap) {
    const int w = 48, h = 24, k = 5;
    const Image im = random_image(w, h, 5);
    Image shifted = im;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) shifted.at((x + k) % w, y, c) = im.at(x, y, c);
    FrameOptions yaw;
    yaw.yaw_degrees = 360.0 * k / w;
    const SHCoefficients a = project(im, 8, yaw), b = project(shifted, 8);
    EXPECT_LT(max_abs_difference(a, b), 1e-13 * std::abs(b.values[0][0]));
}

TEST(Frame, MirrorXEqualsFlippedMap) {
    const int w = 40, h = 20;
    Image im = random_image(w, h, 6);
    Image flipped = im;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) flipped.at(w - 1 - x, y, c) = im.at(x, y, c);
    FrameOptions mirror;
    mirror.mirror_x = true;
    EXPECT_LT(max_abs_difference(project(im, 6, mirror), project(flipped, 6)), 1e-13 * std::abs(project(im, 0).values[0][0]));
}

TEST(Frame, UpZTakesTheMapsUpToPlusZ) {
    const SHCoefficients y_up = project(patch_toward({0, 1, 0}), 4);
    FrameOptions f;
    f.up = UpAxis::z;
    const SHCoefficients z_up = project(patch_toward({0, 1, 0}), 4, f);
    EXPECT_NEAR(z_up.at(1, 0)[0], y_up.at(1, -1)[0], 1e-13);
    EXPECT_NEAR(z_up.at(1, -1)[0], 0.0, 1e-13);
    // And in general: the z-up function at M·d is the y-up function at d.
    const Mat3 m = frame_matrix(f);
    for (const Vec3& d : {Vec3{0.3, 0.4, 0.866}, Vec3{-0.6, 0.8, 0}, Vec3{0, 0, -1}})
        EXPECT_NEAR(evaluate(z_up, m * normalized(d))[0], evaluate(y_up, normalized(d))[0], 1e-12);
}

// Thread count and band height change who computes a row and when, never what is summed.
TEST(Determinism, BitIdenticalForAnyThreadCountAndBandHeight) {
    const int w = 256, h = 128;
    const Image im = random_image(w, h, 9, 0, 10);
    auto run = [&](int workers, int band_rows) {
        LatLongProjector p(w, h, 8, workers);
        for (int y = 0; y < h; y += band_rows) {
            RowBand b;
            b.first_row = y;
            b.rows = std::min(band_rows, h - y);
            b.first_column = 0;
            b.end_column = w;
            b.channels = 3;
            b.row_stride = static_cast<std::size_t>(w) * 3;
            b.data = im.texels.data() + static_cast<std::size_t>(y) * b.row_stride;
            p.submit(b);
        }
        return p.result().coefficients;
    };
    const SHCoefficients reference = run(0, h);
    for (auto [workers, band] : {std::pair{1, 1}, {2, 7}, {3, 16}, {5, 128}, {8, 3}}) {
        const SHCoefficients c = run(workers, band);
        ASSERT_EQ(c.values.size(), reference.values.size());
        EXPECT_EQ(std::memcmp(c.values.data(), reference.values.data(), c.values.size() * sizeof(RGB)), 0)
            << workers << " workers, bands of " << band;
    }
}

// The AVX2 kernel and the portable one do the same operations in the same order.
TEST(Determinism, Avx2AndPortableKernelsAgreeBitForBit) {
    for (int w : {2, 6, 50, 514}) {
        const Image im = random_image(w, w / 2, 10 + w, -1, 10);
        detail::set_portable_kernel(true);
        const SHCoefficients portable = project(im, 9);
        const bool avx2 = detail::set_portable_kernel(false);
        const SHCoefficients fast = project(im, 9);
        if (!avx2) GTEST_SKIP() << "no AVX2 on this machine";
        EXPECT_EQ(std::memcmp(portable.values.data(), fast.values.data(), fast.values.size() * sizeof(RGB)), 0) << "width " << w;
    }
}

// The same for single rows of every order 0 … 9 (the AVX2 kernel sums 3, 2 or 1 m values per pass,
// and every mix of them occurs) on RGB and grey rows, with row widths that leave 0 … 3 texels past the
// last whole vector, one and two whole blocks of 256, and bands that start at a column other than 0.
TEST(Determinism, Avx2AndPortableRowKernelsAgreeBitForBitAtEveryOrder) {
    std::mt19937_64 rng(77);
    std::uniform_real_distribution<float> u(-1, 10);
    for (int channels : {1, 3})
        for (int w : {1, 7, 256, 258, 512, 515})
            for (int first_column : {0, 3})
            for (int order = 0; order <= 9; ++order) {
                if (first_column >= w) continue;
                const int h = 4;
                std::vector<float> px(static_cast<std::size_t>(w) * h * channels);
                for (float& v : px) v = u(rng);
                const LatLongGeometry geo(w, h, order);
                RowBand band;
                band.first_row = 0;
                band.rows = h;
                band.first_column = first_column;  // the band holds columns first_column … w−1
                band.end_column = w;
                band.channels = channels;
                band.row_stride = static_cast<std::size_t>(w) * channels;
                band.data = px.data() + static_cast<std::size_t>(band.first_column) * channels;
                const std::size_t n = static_cast<std::size_t>(coefficient_count(order)) * 3;
                std::vector<double> portable(n), fast(n);
                for (int row = 0; row < h; ++row) {
                    detail::set_portable_kernel(true);
                    RowKernel(geo).project_row(band, row, {}, portable.data());
                    const bool avx2 = detail::set_portable_kernel(false);
                    RowKernel(geo).project_row(band, row, {}, fast.data());
                    if (!avx2) GTEST_SKIP() << "no AVX2 on this machine";
                    EXPECT_EQ(std::memcmp(portable.data(), fast.data(), n * sizeof(double)), 0)
                        << channels << " channels, width " << w << " from column " << first_column << ", order " << order << ", row " << row;
                }
            }
}

// Exact zeros are +0 at every multiple of π/2 (a sign folded in must not make them −0), and the
// nonzero values carry the quadrant's sign.
TEST(CosSinPiRatio, ExactZerosArePositiveAndSignsFollowTheQuadrant) {
    for (long long q : {1LL, 2LL, 3LL, 4096LL})
        for (long long k = -8; k <= 8; ++k) {
            const auto [c, s] = cos_sin_pi_ratio(k * q, q);  // kπ: sin is 0
            EXPECT_FALSE(std::signbit(s)) << k << "π, q " << q;
            EXPECT_EQ(c, k % 2 == 0 ? 1.0 : -1.0);
            if (q % 2 == 0) {
                const auto [c2, s2] = cos_sin_pi_ratio(k * q + q / 2, q);  // kπ + π/2: cos is 0
                EXPECT_FALSE(std::signbit(c2)) << k << "π + π/2, q " << q;
                EXPECT_EQ(s2, ((k % 2) + 2) % 2 == 0 ? 1.0 : -1.0);
            }
        }
    const auto [c, s] = cos_sin_pi_ratio(5, 4);  // 5π/4: third quadrant
    EXPECT_LT(c, 0.0);
    EXPECT_LT(s, 0.0);
    EXPECT_NEAR(c, -std::sqrt(0.5), 1e-16);
}

// The column factors come from one table of cos and sin per map width; they have the bits of
// cos_sin_pi_ratio called for every edge and m, for both conventions.
TEST(Determinism, ColumnFactorsEqualCosSinPiRatioAtEveryEdge) {
    for (int w : {2, 3, 8, 1000, 4096})
        for (LatLongConvention c : {LatLongConvention::cells, LatLongConvention::openexr}) {
            const int order = 8;
            const LatLongGeometry geo(w, 2, order, c);
            const long long q = c == LatLongConvention::cells ? w : w - 1LL;
            auto numerator = [&](int e) -> long long {  // edge e as φ_e = π·p/q (DESIGN.md, Imf::LatLongMap)
                if (c == LatLongConvention::openexr && e == 0) return -(w - 1LL);
                if (c == LatLongConvention::openexr && e == w) return w - 1LL;
                return 2LL * e - w;
            };
            for (int m = 1; m <= order; ++m)
                for (int cell = 0; cell < w; ++cell) {
                    const auto [c0, s0] = cos_sin_pi_ratio(m * numerator(cell), q);
                    const auto [c1, s1] = cos_sin_pi_ratio(m * numerator(cell + 1), q);
                    const int i = c == LatLongConvention::cells ? cell : w - 1 - cell;
                    const double plus = std::numbers::sqrt2 * (s1 - s0) / m, minus = std::numbers::sqrt2 * (c0 - c1) / m;
                    const double got_plus = geo.column_factors(m)[i], got_minus = geo.column_factors(-m)[i];
                    ASSERT_EQ(std::memcmp(&plus, &got_plus, sizeof plus), 0) << w << " m " << m << " column " << i;
                    ASSERT_EQ(std::memcmp(&minus, &got_minus, sizeof minus), 0) << w << " m " << -m << " column " << i;
                }
        }
}

TEST(SolidAngle, RowsSumToTheSphere) {
    for (int h : {1, 3, 64, 999}) {
        double total = 0;
        for (int j = 0; j < h; ++j) total += 2 * h * latlong_texel_solid_angle(2 * h, h, j);
        EXPECT_NEAR(total, 4 * pi, 1e-12);
    }
    // Closed form for a row: (2π/W)(cos θ0 − cos θ1).
    EXPECT_NEAR(latlong_texel_solid_angle(8, 4, 1), 2 * pi / 8 * (std::cos(pi / 4) - std::cos(pi / 2)), 1e-15);
}


// Row factors computed on demand, row by row in any order (as the projector's threads do), have the
// bits of the table built up front, for both conventions and with and without the Gauss rows.
TEST(Determinism, RowFactorsOnDemandEqualTheTableBuiltUpFront) {
    for (auto [w, h, order] : {std::tuple{64, 32, 8}, {16, 8, 3}, {8, 4, 2}, {2, 1, 0}})
        for (LatLongConvention c : {LatLongConvention::cells, LatLongConvention::openexr}) {
            if (c == LatLongConvention::openexr && h < 2) continue;
            const LatLongGeometry now(w, h, order, c);
            LatLongGeometry later(w, h, order, c, RowFactors::on_demand);
            for (int j = h - 1; j >= 0; j -= 2) later.fill_rows(j, j + 1);
            for (int j = 0; j < h; j += 2) later.fill_rows(j, j + 1);
            for (int j = 0; j < h; ++j)
                for (int l = 0; l <= order; ++l)
                    for (int m = 0; m <= l; ++m) {
                        const double a = now.row_factor(j, l, m), b = later.row_factor(j, l, m);
                        EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << w << "x" << h << " order " << order << " row " << j << " l " << l << " m " << m;
                    }
        }
}

}  // namespace
}  // namespace shprobe
