// The disc layouts (angular probe, mirror ball) against closed forms, an independent brute-force
// quadrature, the lat-long projection, and the streaming contract.
#include <shprobe/bake.h>
#include <shprobe/disc.h>
#include <shprobe/latlong.h>
#include <shprobe/projection.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "support.h"
#include "testing.h"  // src/: the portable disc kernels

namespace shprobe {
namespace {

constexpr double pi = std::numbers::pi;
constexpr DiscMapping both_mappings[] = {DiscMapping::angular, DiscMapping::mirrorball};

// ---------------------------------------------------------------------------------------------------
// Helpers

// A disc image with every texel's value f(direction through its centre) (centres outside the disc
// map to −Z; they are weighted by the part of the texel inside, possibly 0).
std::vector<float> disc_image(int n, DiscMapping mapping, const std::function<RGB(const Vec3&)>& f) {
    std::vector<float> px(static_cast<std::size_t>(n) * n * 3);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            const double u = -1 + (2.0 * i + 1) / n, v = 1 - (2.0 * j + 1) / n;
            const RGB c = f(disc_direction(mapping, u, v));
            for (int k = 0; k < 3; ++k) px[(static_cast<std::size_t>(j) * n + i) * 3 + k] = static_cast<float>(c[k]);
        }
    return px;
}

RowBand band_of(const std::vector<float>& px, int n, int first, int rows, int channels = 3) {
    RowBand b;
    b.first_row = first;
    b.rows = rows;
    b.first_column = 0;
    b.end_column = n;
    b.channels = channels;
    b.row_stride = static_cast<std::size_t>(n) * channels;
    b.data = px.data() + static_cast<std::size_t>(first) * b.row_stride;
    return b;
}

Projection project_disc(const std::vector<float>& px, int n, int order, DiscMapping mapping, int workers = 0, int band = 0,
                        NonFiniteOptions nf = {}) {
    DiscProjector p(n, order, mapping, workers, nf);
    if (band <= 0) band = n;
    for (int y = 0; y < n; y += band) p.submit(band_of(px, n, y, std::min(band, n - y)));
    return p.result();
}

using test::max_abs_difference;

// The scale of one texel's contribution: (2/N)² × the largest density × the largest |Y_lm| of the order.
double texel_scale(DiscMapping mapping, int n, int order) {
    const double density = mapping == DiscMapping::angular ? pi * pi : 4.0;
    return 4.0 / (static_cast<double>(n) * n) * density * std::sqrt((2.0 * order + 1) / (4 * pi));
}

// ---------------------------------------------------------------------------------------------------
// An independent reference: iterated tanh-sinh quadrature in long double over the texel clipped to the
// disc, directly in the image plane. The u range is split where the rim crosses the texel's top and
// bottom edges; inside, v runs between the clipped limits, written v = c sin t (c = √(1 − u²)) so that
// √(1 − u² − v²) = c cos t stays exact at the rim. Tanh-sinh absorbs the square-root end-point
// behaviour of both integrals. No Green's theorem, no node-count rule, and its own basis evaluation.

using LD = long double;
constexpr LD lpi = 3.141592653589793238462643383279502884L;

// Y_lm at a unit direction (no Condon–Shortley phase, orthonormal), long double.
void basis_ld(int order, LD x, LD y, LD z, LD* out) {
    std::vector<LD> q(static_cast<std::size_t>((order + 1) * (order + 2) / 2));
    auto zi = [](int l, int m) { return static_cast<std::size_t>(l * (l + 1) / 2 + m); };
    for (int m = 0; m <= order; ++m) {
        // K_mm P_m^m / sin^m θ = √((2m+1)/(4π) / (2m)!) (2m−1)!!
        LD qmm = 1 / std::sqrt(4 * lpi);
        for (int k = 1; k <= m; ++k) qmm *= std::sqrt(static_cast<LD>(2 * k + 1) / (2 * k));
        q[zi(m, m)] = qmm;
        if (m + 1 <= order) q[zi(m + 1, m)] = std::sqrt(static_cast<LD>(2 * m + 3)) * z * qmm;
        for (int l = m + 2; l <= order; ++l) {
            // (l−m) P_l^m = (2l−1) z P_{l−1}^m − (l+m−1) P_{l−2}^m, in normalised form
            const LD a = std::sqrt(static_cast<LD>(4 * l * l - 1) / static_cast<LD>(l * l - m * m));
            const LD b = std::sqrt(static_cast<LD>((l - 1) * (l - 1) - m * m) / static_cast<LD>(4 * (l - 1) * (l - 1) - 1));
            q[zi(l, m)] = a * (z * q[zi(l - 1, m)] - b * q[zi(l - 2, m)]);
        }
    }
    LD re = 1, im = 0;
    for (int m = 0; m <= order; ++m) {
        if (m > 0) {
            const LD nre = re * x - im * y;
            im = re * y + im * x;
            re = nre;
        }
        for (int l = m; l <= order; ++l) {
            const LD ql = q[zi(l, m)];
            out[l * (l + 1) + m] = m == 0 ? ql : std::sqrt(2.0L) * ql * re;
            if (m > 0) out[l * (l + 1) - m] = std::sqrt(2.0L) * ql * im;
        }
    }
}

// Y_lm · dω/(du dv) at (u, v) with w = √(1 − u² − v²) given exactly.
void integrand_ld(DiscMapping mapping, int order, LD u, LD v, LD w, LD* out) {
    const LD r2 = u * u + v * v;
    LD x, y, z, density;
    if (mapping == DiscMapping::angular) {
        const LD r = std::sqrt(r2);
        const LD s = r == 0 ? lpi : (r < 0.5L ? std::sin(lpi * r) : std::sin(lpi * (1 - r))) / r;  // sin(πr)/r
        x = s * u;
        y = s * v;
        z = std::cos(lpi * r);
        density = lpi * s;
    } else {
        x = 2 * u * w;
        y = 2 * v * w;
        z = 2 * w * w - 1;
        density = 4;
    }
    basis_ld(order, x, y, z, out);
    for (int i = 0; i < (order + 1) * (order + 1); ++i) out[i] *= density;
}

// Tanh-sinh nodes on (−1, 1) as (1 − |x|, sign, weight) to keep the distance to the end exact.
struct TanhSinh {
    std::vector<LD> gap, sign, weight;
    explicit TanhSinh(int level) {
        const LD h = std::ldexp(1.0L, -level);
        for (int k = -(5 << level); k <= (5 << level); ++k) {  // |t| ≤ 5: weights below 1e-30 beyond
            const LD t = k * h;
            const LD s = lpi / 2 * std::sinh(t);
            const LD w = h * lpi / 2 * std::cosh(t) / (std::cosh(s) * std::cosh(s));
            if (w < 1e-30L) continue;
            gap.push_back(2 / (std::exp(2 * std::fabs(s)) + 1));  // 1 − |tanh s|
            sign.push_back(s < 0 ? -1 : 1);
            weight.push_back(w);
        }
    }
};

// ∫_a^b f(x) dx where f receives (x, distance to a, distance to b).
template <class F>
void tanh_sinh(const TanhSinh& ts, LD a, LD b, int n, const F& f, LD* acc) {
    const LD half = (b - a) / 2;
    std::vector<LD> val(static_cast<std::size_t>(n));
    for (std::size_t k = 0; k < ts.gap.size(); ++k) {
        const LD d = half * ts.gap[k];  // distance to the nearer end
        const bool near_b = ts.sign[k] > 0;
        const LD x = near_b ? b - d : a + d;
        f(x, near_b ? 2 * half - d : d, near_b ? d : 2 * half - d, val.data());
        for (int i = 0; i < n; ++i) acc[i] += ts.weight[k] * half * val[static_cast<std::size_t>(i)];
    }
}

// ∫_{texel ∩ disc} Y_lm dω for every l ≤ order, texel (i, j) of an n×n image.
std::vector<LD> reference_integrals(DiscMapping mapping, int n, int order, int ti, int tj, int level = 5) {
    const int nc = (order + 1) * (order + 1);
    std::vector<LD> out(static_cast<std::size_t>(nc), 0);
    const LD u0 = -1 + static_cast<LD>(2 * ti) / n, u1 = -1 + static_cast<LD>(2 * ti + 2) / n;
    const LD v0 = 1 - static_cast<LD>(2 * tj + 2) / n, v1 = 1 - static_cast<LD>(2 * tj) / n;
    const TanhSinh ts(level);
    std::vector<LD> cuts = {std::max(u0, -1.0L), std::min(u1, 1.0L)};
    for (const LD ve : {v0, v1})
        if (std::fabs(ve) < 1)
            for (const LD s : {-1.0L, 1.0L}) {
                const LD uc = s * std::sqrt(1 - ve * ve);
                if (uc > cuts[0] && uc < cuts[1]) cuts.push_back(uc);
            }
    std::sort(cuts.begin(), cuts.end());
    std::vector<LD> inner(static_cast<std::size_t>(nc));
    for (std::size_t p = 0; p + 1 < cuts.size(); ++p) {
        const LD a = cuts[p], b = cuts[p + 1];
        if (!(b > a)) continue;
        tanh_sinh(ts, a, b, nc, [&](LD u, LD, LD, LD* val) {
            const LD c = std::sqrt((1 - u) * (1 + u));
            const LD lo = std::max(v0, -c), hi = std::min(v1, c);
            std::fill(val, val + nc, 0.0L);
            if (!(hi > lo) || c == 0) return;
            const bool top_on_rim = c <= v1, bottom_on_rim = -c >= v0;
            const LD t0 = bottom_on_rim ? -lpi / 2 : std::asin(lo / c), t1 = top_on_rim ? lpi / 2 : std::asin(hi / c);
            tanh_sinh(ts, t0, t1, nc, [&](LD t, LD da, LD db, LD* f) {
                // cos t from the distance to ±π/2 when that end of the range is on the rim
                LD ct = std::cos(t);
                if (top_on_rim && db < da) ct = std::sin(db);
                if (bottom_on_rim && da < db) ct = std::sin(da);
                integrand_ld(mapping, order, u, c * std::sin(t), c * ct, f);
                for (int i = 0; i < nc; ++i) f[i] *= c * ct;  // dv = c cos t dt
            }, val);
        }, out.data());
    }
    return out;
}

// ---------------------------------------------------------------------------------------------------
// Conventions

TEST(DiscDirection, FrameAndMappings) {
    constexpr double tolerance = 1e-15;  // a few rounding errors of sin, cos and sqrt
    auto expect_dir = [&](DiscMapping mp, double u, double v, Vec3 want) {
        const Vec3 d = disc_direction(mp, u, v);
        EXPECT_NEAR(d.x, want.x, tolerance) << to_string(mp) << " (" << u << ", " << v << ")";
        EXPECT_NEAR(d.y, want.y, tolerance) << to_string(mp) << " (" << u << ", " << v << ")";
        EXPECT_NEAR(d.z, want.z, tolerance) << to_string(mp) << " (" << u << ", " << v << ")";
    };
    for (DiscMapping mp : both_mappings) {
        expect_dir(mp, 0, 0, {0, 0, 1});   // the centre looks along +Z
        expect_dir(mp, 1, 0, {0, 0, -1});  // the rim is −Z
        expect_dir(mp, 0, -1, {0, 0, -1});
    }
    // Angular: θ = πr, so r = ½ is the horizon; +X to the right, +Y up.
    expect_dir(DiscMapping::angular, 0.5, 0, {1, 0, 0});
    expect_dir(DiscMapping::angular, -0.5, 0, {-1, 0, 0});
    expect_dir(DiscMapping::angular, 0, 0.5, {0, 1, 0});
    expect_dir(DiscMapping::angular, 0, -0.5, {0, -1, 0});
    // Mirror ball: θ = 2 arcsin r, so r = √½ is the horizon.
    const double h = std::sqrt(0.5);
    expect_dir(DiscMapping::mirrorball, h, 0, {1, 0, 0});
    expect_dir(DiscMapping::mirrorball, 0, h, {0, 1, 0});
    expect_dir(DiscMapping::mirrorball, 0, -h, {0, -1, 0});
    // Reflection law: d = 2(n·z)n − z with n = (u, v, √(1 − r²)).
    const double u = 0.3, v = -0.55, w = std::sqrt(1 - u * u - v * v);
    expect_dir(DiscMapping::mirrorball, u, v, {2 * w * u, 2 * w * v, 2 * w * w - 1});
}

TEST(DiscDirection, DensityIsTheJacobian) {
    // dω/(du dv) against a central finite difference of the mapping (area of the image of a small
    // square on the sphere, |∂d/∂u × ∂d/∂v|). Step 1e-5: truncation ~ 2e-9 at r = 0.93 (the mirror
    // ball's steepest point here), rounding ~ 1e-16/1e-5; 1e-8 covers both.
    constexpr double tolerance = 1e-8;
    constexpr double eps = 1e-5;
    for (DiscMapping mp : both_mappings)
        for (const auto& [u, v] : {std::pair{0.1, 0.2}, std::pair{-0.4, 0.5}, std::pair{0.7, -0.6}, std::pair{0.0, 0.93}}) {
            auto d = [&](double a, double b) { return disc_direction(mp, a, b); };
            const Vec3 du0 = d(u - eps, v), du1 = d(u + eps, v), dv0 = d(u, v - eps), dv1 = d(u, v + eps);
            const Vec3 pu{(du1.x - du0.x) / (2 * eps), (du1.y - du0.y) / (2 * eps), (du1.z - du0.z) / (2 * eps)};
            const Vec3 pv{(dv1.x - dv0.x) / (2 * eps), (dv1.y - dv0.y) / (2 * eps), (dv1.z - dv0.z) / (2 * eps)};
            const Vec3 cr{pu.y * pv.z - pu.z * pv.y, pu.z * pv.x - pu.x * pv.z, pu.x * pv.y - pu.y * pv.x};
            const double jac = std::sqrt(cr.x * cr.x + cr.y * cr.y + cr.z * cr.z);
            EXPECT_NEAR(disc_solid_angle_density(mp, u, v) / jac, 1.0, tolerance) << to_string(mp) << " at (" << u << ", " << v << ")";
        }
    EXPECT_EQ(disc_solid_angle_density(DiscMapping::mirrorball, 0.3, 0.9), 4.0);  // equal-area: the density is 4
    EXPECT_EQ(disc_solid_angle_density(DiscMapping::angular, 0.8, 0.8), 0.0);     // outside the disc
}

// ---------------------------------------------------------------------------------------------------
// The white furnace and the total solid angle

TEST(DiscWhiteFurnace, ExactAtEverySize) {
    // 1e-12 relative to L00 is the contract; rounding leaves ≤ 1e-15 (disc.h).
    constexpr double tolerance = 1e-12;
    const double l00 = 2 * std::sqrt(pi);
    struct Case {
        int n, order;
    };
    std::vector<Case> cases;
    for (int n : {1, 2, 3, 5, 7, 16, 64, 257, 1000})
        for (int order : {0, 1, 2, 5, 8, 10}) cases.push_back({n, order});
    for (int n : {1, 2, 9, 100}) cases.push_back({n, max_order});
    for (DiscMapping mp : both_mappings)
        for (const Case c : cases) {
            const std::vector<float> px(static_cast<std::size_t>(c.n) * c.n * 3, 1.0f);
            const Projection p = project_disc(px, c.n, c.order, mp, 2, 64);
            for (int ch = 0; ch < 3; ++ch)
                EXPECT_NEAR(p.coefficients.values[0][static_cast<std::size_t>(ch)], l00, tolerance * l00) << to_string(mp) << " N=" << c.n << " order " << c.order;
            for (std::size_t i = 1; i < p.coefficients.values.size(); ++i)
                EXPECT_NEAR(p.coefficients.values[i][0], 0.0, tolerance * l00) << to_string(mp) << " N=" << c.n << " order " << c.order << " index " << i;
        }
}

TEST(DiscSolidAngle, TexelsSumToFourPi) {
    // Each texel is good to ~1e-16 of its solid angle; summed in long double (a plain double sum of
    // 66 049 near-equal terms drifts by 1e-13). 1e-15 relative: a few ulp of 4π.
    constexpr double tolerance = 1e-15;
    for (DiscMapping mp : both_mappings)
        for (int n : {1, 2, 3, 4, 5, 16, 63, 257}) {
            LD sum = 0;
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i) {
                    const double w = disc_texel_solid_angle(mp, n, i, j);
                    EXPECT_GE(w, 0.0);
                    sum += w;
                }
            EXPECT_NEAR(static_cast<double>(sum), 4 * pi, tolerance * 4 * pi) << to_string(mp) << " N=" << n;
        }
}

TEST(DiscSolidAngle, ClosedFormsAndSymmetry) {
    // Mirror ball, a texel inside the disc: 4 × (2/N)²; N = 1: the whole sphere. 1e-15: ~4 ulp.
    constexpr double tolerance = 1e-15;
    EXPECT_NEAR(disc_texel_solid_angle(DiscMapping::mirrorball, 100, 40, 61), 16.0 / 1e4, tolerance * 16.0 / 1e4);
    EXPECT_NEAR(disc_texel_solid_angle(DiscMapping::angular, 1, 0, 0), 4 * pi, tolerance * 4 * pi);
    EXPECT_NEAR(disc_texel_solid_angle(DiscMapping::mirrorball, 1, 0, 0), 4 * pi, tolerance * 4 * pi);
    // N = 2: each quadrant texel holds a quarter disc: π (the hemisphere's half, either mapping).
    for (DiscMapping mp : both_mappings) EXPECT_NEAR(disc_texel_solid_angle(mp, 2, 1, 0), pi, tolerance * pi);
    // The eight symmetries of the square leave solid angles unchanged: the left-right mirror bit for bit
    // (the right half is the left half mirrored); the others up to rounding, 1e-15 of a full texel's
    // scale (they are integrated separately, with edges in other orders).
    constexpr double symmetry_tolerance = 1e-15;
    for (DiscMapping mp : both_mappings) {
        const int n = 37;
        const double scale = texel_scale(mp, n, 0) * 2 * std::sqrt(pi);
        for (const auto& [i, j] : {std::pair{3, 9}, std::pair{0, 16}, std::pair{11, 2}, std::pair{30, 33}}) {
            const double w = disc_texel_solid_angle(mp, n, i, j);
            EXPECT_EQ(disc_texel_solid_angle(mp, n, n - 1 - i, j), w);
            EXPECT_NEAR(disc_texel_solid_angle(mp, n, i, n - 1 - j), w, symmetry_tolerance * scale);
            EXPECT_NEAR(disc_texel_solid_angle(mp, n, j, i), w, symmetry_tolerance * scale);
        }
    }
}

// ---------------------------------------------------------------------------------------------------
// A single hot texel against the independent reference

struct HotTexel {
    int n, i, j;
    const char* what;
};

// Texels of every kind: centre, interior, rim-crossing, hugging the rim, a corner exactly on the rim
// (N = 50: corner (0.28, 0.96), 14² + 48² = 50²), right-half texels (mirrored from the left), and the
// split texels of small maps.
const HotTexel hot_texels[] = {
    {64, 32, 32, "centre"},
    {64, 20, 41, "interior"},
    {64, 45, 14, "interior, right half"},
    {64, 0, 31, "rim, leftmost"},
    {64, 48, 4, "rim, right half"},
    {64, 10, 56, "rim"},
    {250, 215, 38, "rim, right half"},
    {250, 2, 110, "near the rim"},
    {50, 31, 1, "far corner exactly on the rim"},
    {50, 32, 1, "corner on the rim, straddling"},
    {51, 0, 25, "rim, centre row"},
    {3, 2, 2, "corner, split into cells"},
    {5, 2, 2, "centre, split into cells"},
    {7, 0, 3, "rim, split into cells"},
    {1, 0, 0, "the whole disc"},
    {1000, 999, 520, "rim, right half"},
    {1000, 3, 440, "near the rim"},
    {1000, 783, 910, "hugging the rim (the worst cell of the calibration)"},
};

TEST(DiscHotTexel, MatchesIndependentQuadrature) {
    // Relative to one texel's contribution scale (2/N)² ρ_max |Y|_max. The reference (tanh-sinh, long
    // double, levels 5 and 6 agree to 1e-18) is exact here; the projector's texel integrals are good to
    // ~1e-15 of that scale, and to 8e-15 on the worst mirror-ball cell hugging the rim (N = 1000, odd m,
    // high l: Green's edge terms of opposite sign). 2e-14 is 2.5× that worst case.
    constexpr double tolerance = 2e-14;
    const int order = 8;
    for (DiscMapping mp : both_mappings)
        for (const HotTexel& h : hot_texels) {
            std::vector<float> px(static_cast<std::size_t>(h.n) * h.n * 3, 0.0f);
            const RGB value{1.0, 2.0, -0.5};
            for (int c = 0; c < 3; ++c) px[(static_cast<std::size_t>(h.j) * h.n + h.i) * 3 + c] = static_cast<float>(value[c]);
            const Projection p = project_disc(px, h.n, order, mp, 0, 5);
            EXPECT_EQ(p.census.negative, 1u) << to_string(mp) << " N=" << h.n << " texel (" << h.i << ", " << h.j << ")";
            const std::vector<LD> ref = reference_integrals(mp, h.n, order, h.i, h.j);
            const double scale = texel_scale(mp, h.n, order);
            double worst = 0;
            for (std::size_t k = 0; k < ref.size(); ++k)
                for (int c = 0; c < 3; ++c)
                    worst = std::max(worst, std::abs(p.coefficients.values[k][static_cast<std::size_t>(c)] - value[c] * static_cast<double>(ref[k])) / scale);
            EXPECT_LT(worst, tolerance) << to_string(mp) << " N=" << h.n << " texel (" << h.i << ", " << h.j << ") " << h.what;
            // disc_texel_integrals gives the projector's numbers bit for bit.
            std::vector<double> t(ref.size());
            disc_texel_integrals(mp, h.n, order, h.i, h.j, t.data());
            for (std::size_t k = 0; k < ref.size(); ++k) EXPECT_EQ(p.coefficients.values[k][0], t[k]) << k;
        }
}

TEST(DiscHotTexel, SolidAngleMatchesIndependentQuadrature) {
    // disc_texel_solid_angle relative to the texel's own solid angle, rim slivers included: 1e-15
    // where the texel holds at least 1e-3 of a full texel's scale, else relative to that 1e-3 floor.
    constexpr double tolerance = 1e-15;
    constexpr double floor_fraction = 1e-3;
    for (DiscMapping mp : both_mappings)
        for (const HotTexel& h : hot_texels) {
            const double want = 2 * std::sqrt(pi) * static_cast<double>(reference_integrals(mp, h.n, 0, h.i, h.j)[0]);
            const double got = disc_texel_solid_angle(mp, h.n, h.i, h.j);
            const double floor = floor_fraction * texel_scale(mp, h.n, 0) * 2 * std::sqrt(pi);
            EXPECT_NEAR(got, want, tolerance * std::max(want, floor)) << to_string(mp) << " N=" << h.n << " (" << h.i << ", " << h.j << ") " << h.what;
        }
}

// ---------------------------------------------------------------------------------------------------
// Orientation

TEST(DiscOrientation, BrightPatchesLandInTheRightCoefficients) {
    // A patch of texels around a direction: the band-1 coefficients (L1−1, L10, L11) ∝ (y, z, x) of the
    // patch's mean direction. 0.98: the patch spans a few degrees (cos ~ 0.999) plus rim clipping.
    constexpr double alignment = 0.98;
    const int n = 128;
    for (DiscMapping mp : both_mappings)
        for (const Vec3 axis : {Vec3{1, 0, 0}, Vec3{-1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, -1, 0}, Vec3{0, 0, 1}, Vec3{0, 0, -1}}) {
            const std::vector<float> px = disc_image(n, mp, [&](const Vec3& d) {
                const double c = d.x * axis.x + d.y * axis.y + d.z * axis.z;
                return c > 0.995 ? RGB{1, 1, 1} : RGB{0, 0, 0};
            });
            const SHCoefficients c = project_disc(px, n, 1, mp).coefficients;
            const double ly = c.at(1, -1)[0], lz = c.at(1, 0)[0], lx = c.at(1, 1)[0];
            const double norm = std::sqrt(lx * lx + ly * ly + lz * lz);
            ASSERT_GT(norm, 0.0);
            EXPECT_GT((lx * axis.x + ly * axis.y + lz * axis.z) / norm, alignment)
                << to_string(mp) << " axis (" << axis.x << ", " << axis.y << ", " << axis.z << "): L11 " << lx << " L1-1 " << ly << " L10 " << lz;
        }
}

// ---------------------------------------------------------------------------------------------------
// Agreement with the lat-long projection

RGB smooth_environment(const Vec3& d) {
    const double v = 1 + 0.4 * d.x - 0.3 * d.y + 0.5 * d.z + 0.2 * d.x * d.z + 0.3 * d.y * d.y;
    return {v, 0.5 * v + 0.1 * d.x, 2.0 - d.z * d.z};
}

TEST(DiscAgreesWithLatLong, ToleranceShrinksWithSize) {
    // Sampling each texel at its centre is a second-order error: |disc − exact| ≈ 8.5/N² (angular) and
    // 14.5/N² (mirror ball) here; the 1024×512 lat-long is within 8.5e-6 of exact. Tolerance
    // C/N² + 2e-5 with C = 2× that constant; and quadrupling N must cut the disc's distance to the
    // lat-long at least 8-fold until the lat-long's own error dominates.
    constexpr double latlong_error = 2e-5;
    constexpr double c_angular = 17, c_mirrorball = 29;
    const int order = 4;
    std::vector<float> ll(1024 * 512 * 3);
    for (int j = 0; j < 512; ++j)
        for (int i = 0; i < 1024; ++i) {
            const RGB c = smooth_environment(latlong_direction((i + 0.5) / 1024, (j + 0.5) / 512));
            for (int k = 0; k < 3; ++k) ll[(static_cast<std::size_t>(j) * 1024 + i) * 3 + k] = static_cast<float>(c[k]);
        }
    const SHCoefficients latlong = project_latlong(ll.data(), 1024, 512, order, 2);
    for (DiscMapping mp : both_mappings) {
        const double C = mp == DiscMapping::angular ? c_angular : c_mirrorball;
        double previous = 0;
        for (int n : {16, 64, 256, 1024}) {
            const SHCoefficients disc = project_disc(disc_image(n, mp, smooth_environment), n, order, mp, 2).coefficients;
            const double d = max_abs_difference(disc, latlong);
            EXPECT_LT(d, C / (static_cast<double>(n) * n) + latlong_error) << to_string(mp) << " N=" << n;
            if (n <= 256 && previous > 0) {
                EXPECT_LT(d, previous / 8) << to_string(mp) << " N=" << n;
            }
            previous = d;
        }
    }
}

// ---------------------------------------------------------------------------------------------------
// The streaming contract

std::vector<float> random_image(int n, unsigned seed) {
    std::vector<float> px(static_cast<std::size_t>(n) * n * 3);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> dist(0.0f, 4.0f);
    for (float& v : px) v = dist(rng);
    return px;
}

// Order 2 has a kernel of its own (a constant order), order 6 the general one.
TEST(DiscProjector, BitIdenticalForAnyWorkersAndBands) {
    for (DiscMapping mp : both_mappings)
        for (int order : {2, 6}) {
            const int n = 203;
            const std::vector<float> px = random_image(n, 7);
            const Projection reference = project_disc(px, n, order, mp, 0, n);
            for (int workers : {0, 1, 2, 5})
                for (int band : {1, 3, 64, n}) {
                    const Projection p = project_disc(px, n, order, mp, workers, band);
                    EXPECT_EQ(p.coefficients, reference.coefficients)
                        << to_string(mp) << " order " << order << " workers " << workers << " band " << band;
                    EXPECT_EQ(p.census.texels, reference.census.texels);
                }
        }
}

// The AVX2 kernels and the portable ones do the same operations in the same order: every order with a
// kernel of its own (0 … 4) and two without, both mappings, RGB and grey, sizes under 8 (k×k cells a
// texel), odd and even, and one with rows wider than the accumulation's 64-column blocks.
TEST(DiscProjector, Avx2AndPortableKernelsAgreeBitForBit) {
    for (DiscMapping mp : both_mappings)
        for (int n : {3, 8, 37, 150})
            for (int order : {0, 1, 2, 3, 4, 5, 8})
                for (int channels : {1, 3}) {
                    std::vector<float> px = random_image(n, 11 + static_cast<unsigned>(n));
                    if (channels == 1) px.resize(static_cast<std::size_t>(n) * n);
                    const auto run = [&] {
                        DiscProjector p(n, order, mp, 0);
                        p.project(band_of(px, n, 0, n, channels));
                        return p.result().coefficients;
                    };
                    detail::set_portable_disc_kernel(true);
                    const SHCoefficients portable = run();
                    const bool avx2 = detail::set_portable_disc_kernel(false);
                    const SHCoefficients fast = run();
                    if (!avx2) GTEST_SKIP() << "no AVX2 on this machine";
                    EXPECT_EQ(std::memcmp(portable.values.data(), fast.values.data(), fast.values.size() * sizeof(RGB)), 0)
                        << to_string(mp) << " N=" << n << " order " << order << ", " << channels << " channels";
                }
}

TEST(DiscProjector, CensusCountsOnlyTexelsInsideTheDisc) {
    const int n = 16;
    for (DiscMapping mp : both_mappings) {
        std::vector<float> px(static_cast<std::size_t>(n) * n * 3, 1.0f);
        auto at = [&](int i, int j, int c) -> float& { return px[(static_cast<std::size_t>(j) * n + i) * 3 + c]; };
        const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
        at(0, 0, 0) = nan;     // outside the disc: ignored entirely
        at(15, 15, 1) = -inf;  // outside
        at(1, 0, 2) = -3.0f;   // outside (the top row's second texel misses the disc)
        at(8, 8, 1) = nan;     // inside
        at(3, 8, 0) = inf;     // inside
        at(12, 4, 2) = -2.0f;  // inside
        at(0, 7, 0) = -inf;    // a rim texel
        // Texels meeting the disc: those whose nearest point lies strictly inside, in units of 1/N.
        std::uint64_t inside = 0;
        auto nearest = [](int lo) { return lo > 0 ? lo : (lo + 2 < 0 ? lo + 2 : 0); };
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const int nu = nearest(2 * i - n), nv = nearest(n - 2 * j - 2);
                inside += nu * nu + nv * nv < n * n ? 1 : 0;
            }

        const Projection zeroed = project_disc(px, n, 2, mp, 0, 5, {NonFinitePolicy::zero, 0});
        EXPECT_EQ(zeroed.census.texels, inside);
        EXPECT_EQ(zeroed.census.nonfinite, 3u);
        EXPECT_EQ(zeroed.census.negative, 1u);
        ASSERT_TRUE(zeroed.census.first_nonfinite.has_value());
        EXPECT_EQ(zeroed.census.first_nonfinite->x, 0);  // row 7 comes before row 8
        EXPECT_EQ(zeroed.census.first_nonfinite->y, 7);
        EXPECT_EQ(zeroed.census.first_nonfinite->channel, 0);
        for (const RGB& v : zeroed.coefficients.values)
            for (double c : v) EXPECT_TRUE(std::isfinite(c));

        // `zero` equals projecting the image with those channels set to 0; `clamp` with ±V and NaN → 0.
        std::vector<float> cleaned = px;
        auto cat = [&](int i, int j, int c) -> float& { return cleaned[(static_cast<std::size_t>(j) * n + i) * 3 + c]; };
        cat(8, 8, 1) = 0;
        cat(3, 8, 0) = 0;
        cat(0, 7, 0) = 0;
        EXPECT_EQ(project_disc(cleaned, n, 2, mp).coefficients, zeroed.coefficients);
        const Projection clamped = project_disc(px, n, 2, mp, 0, n, {NonFinitePolicy::clamp, 10.0});
        cat(3, 8, 0) = 10;
        cat(0, 7, 0) = -10;
        EXPECT_EQ(project_disc(cleaned, n, 2, mp).coefficients, clamped.coefficients);

        // Under `error` the census still reports them (the caller fails).
        const Projection strict = project_disc(px, n, 2, mp);
        EXPECT_EQ(strict.census.nonfinite, 3u);
    }
}

TEST(DiscProjector, DataWindowAndGreyBands) {
    const int n = 40;
    for (DiscMapping mp : both_mappings) {
        const std::vector<float> px = random_image(n, 3);
        // A data window [10, 33): columns outside are zero and not counted.
        std::vector<float> windowed(px.size(), 0.0f), inner(static_cast<std::size_t>(n) * 23 * 3);
        for (int j = 0; j < n; ++j)
            for (int i = 10; i < 33; ++i)
                for (int c = 0; c < 3; ++c) {
                    windowed[(static_cast<std::size_t>(j) * n + i) * 3 + c] = px[(static_cast<std::size_t>(j) * n + i) * 3 + c];
                    inner[(static_cast<std::size_t>(j) * 23 + (i - 10)) * 3 + c] = px[(static_cast<std::size_t>(j) * n + i) * 3 + c];
                }
        DiscProjector p(n, 4, mp, 2);
        for (int y = 0; y < n; y += 9) {
            RowBand b;
            b.first_row = y;
            b.rows = std::min(9, n - y);
            b.first_column = 10;
            b.end_column = 33;
            b.channels = 3;
            b.row_stride = 23 * 3;
            b.data = inner.data() + static_cast<std::size_t>(y) * b.row_stride;
            p.submit(b);
        }
        const Projection w = p.result();
        const Projection full = project_disc(windowed, n, 4, mp);
        EXPECT_EQ(w.coefficients, full.coefficients);
        EXPECT_LT(w.census.texels, full.census.texels);

        // One grey channel equals three equal channels.
        std::vector<float> grey(static_cast<std::size_t>(n) * n), rgb(static_cast<std::size_t>(n) * n * 3);
        for (std::size_t k = 0; k < grey.size(); ++k) grey[k] = rgb[3 * k] = rgb[3 * k + 1] = rgb[3 * k + 2] = px[k];
        DiscProjector g(n, 4, mp, 0);
        g.project(band_of(grey, n, 0, n, 1));
        EXPECT_EQ(g.result().coefficients, project_disc(rgb, n, 4, mp).coefficients);
    }
}

}  // namespace
}  // namespace shprobe
