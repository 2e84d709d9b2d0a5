// The SH basis against closed forms and independent quadrature; the Fibonacci direction lattice.
#include <shprobe/directions.h>
#include <shprobe/sh.h>

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace shprobe {
namespace {

constexpr double pi = std::numbers::pi;

std::vector<Vec3> random_directions(int n, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g;
    std::vector<Vec3> d;
    for (int i = 0; i < n; ++i) d.push_back(normalized({g(rng), g(rng), g(rng)}));
    return d;
}

// The seed's polynomials, with its six printed digits: they agree to the rounding of those digits.
TEST(Basis, MatchesTheSeedPolynomials) {
    constexpr double printed_digits = 1e-6;
    for (const Vec3& d : random_directions(100, 1)) {
        const std::vector<double> y = eval_basis(2, d);
        const double x = d.x, yy = d.y, z = d.z;
        EXPECT_NEAR(y[0], 0.282095, printed_digits);
        EXPECT_NEAR(y[1], 0.488603 * yy, printed_digits);
        EXPECT_NEAR(y[2], 0.488603 * z, printed_digits);
        EXPECT_NEAR(y[3], 0.488603 * x, printed_digits);
        EXPECT_NEAR(y[4], 1.092548 * x * yy, printed_digits);
        EXPECT_NEAR(y[5], 1.092548 * yy * z, printed_digits);
        EXPECT_NEAR(y[6], 0.315392 * (3 * z * z - 1), printed_digits);
        EXPECT_NEAR(y[7], 1.092548 * x * z, printed_digits);
        EXPECT_NEAR(y[8], 0.546274 * (x * x - yy * yy), printed_digits);
    }
}

// The exact constants behind those digits: √(1/4π), √(3/4π), √(15/4π), √(5/16π), √(15/16π).
TEST(Basis, ExactLowOrderConstants) {
    constexpr double rounding = 1e-15;
    const Vec3 d = normalized({0.3, -0.5, 0.8});
    const std::vector<double> y = eval_basis(2, d);
    EXPECT_NEAR(y[0], std::sqrt(1 / (4 * pi)), rounding);
    EXPECT_NEAR(y[3], std::sqrt(3 / (4 * pi)) * d.x, rounding);
    EXPECT_NEAR(y[4], std::sqrt(15 / (4 * pi)) * d.x * d.y, rounding);
    EXPECT_NEAR(y[6], std::sqrt(5 / (16 * pi)) * (3 * d.z * d.z - 1), rounding);
    EXPECT_NEAR(y[8], std::sqrt(15 / (16 * pi)) * (d.x * d.x - d.y * d.y), rounding);
}

// ∫ Y_i Y_j = δ_ij by a quadrature that is exact for the products (Gauss–Legendre in z, uniform in φ),
// up to the largest order. Rounding in the recurrences grows slowly with l; 1e-12 leaves a margin of
// about 100 over that rounding at order 32.
TEST(Basis, OrthonormalByQuadratureUpToMaxOrder) {
    constexpr double tolerance = 1e-12;
    const int order = max_order;
    const int n = coefficient_count(order);
    const GaussLegendre gl = gauss_legendre(order + 1);
    const int nphi = 2 * order + 2;
    std::vector<double> gram(static_cast<std::size_t>(n) * n, 0.0);
    std::vector<double> y(static_cast<std::size_t>(n));
    for (std::size_t iz = 0; iz < gl.nodes.size(); ++iz)
        for (int ip = 0; ip < nphi; ++ip) {
            const double z = gl.nodes[iz], s = std::sqrt(1 - z * z), phi = 2 * pi * (ip + 0.25) / nphi;
            eval_basis(order, {s * std::cos(phi), s * std::sin(phi), z}, y.data());
            const double w = gl.weights[iz] * 2 * pi / nphi;
            for (int i = 0; i < n; ++i) {
                const double wi = w * y[i];
                double* row = gram.data() + static_cast<std::size_t>(i) * n;
                for (int j = 0; j <= i; ++j) row[j] += wi * y[j];
            }
        }
    double worst = 0;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j <= i; ++j) worst = std::max(worst, std::abs(gram[static_cast<std::size_t>(i) * n + j] - (i == j ? 1.0 : 0.0)));
    EXPECT_LT(worst, tolerance);
}

// Â_l = 2π ∫_0^1 t P_l(t) dt, by Gauss–Legendre on [0, 1] (exact: the integrand is a polynomial of
// degree l+1), against the closed form; and the published values π, 2π/3, π/4, 0, −π/24.
TEST(Irradiance, FactorsMatchTheClampedCosineIntegral) {
    EXPECT_DOUBLE_EQ(irradiance_factor(0), pi);
    EXPECT_DOUBLE_EQ(irradiance_factor(1), 2 * pi / 3);
    EXPECT_DOUBLE_EQ(irradiance_factor(2), pi / 4);
    EXPECT_EQ(irradiance_factor(3), 0.0);
    EXPECT_DOUBLE_EQ(irradiance_factor(4), -pi / 24);
    constexpr double rounding = 1e-14;
    for (int l = 0; l <= max_order; ++l) {
        const GaussLegendre gl = gauss_legendre(l / 2 + 2);
        double integral = 0;
        for (std::size_t i = 0; i < gl.nodes.size(); ++i) {
            const double t = 0.5 * (gl.nodes[i] + 1);
            double p0 = 1, p1 = t;
            for (int k = 2; k <= l; ++k) {
                const double p2 = ((2.0 * k - 1) * t * p1 - (k - 1.0) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            const double pl = l == 0 ? 1.0 : p1;
            integral += 0.5 * gl.weights[i] * t * pl;
        }
        EXPECT_NEAR(irradiance_factor(l), 2 * pi * integral, rounding) << "l = " << l;
    }
}

// Rotating coefficients by T must give a function whose value at T·d is the original's at d.
TEST(Rotation, RotatedCoefficientsEvaluateAtRotatedDirections) {
    constexpr double tolerance = 1e-12;
    const int order = 10;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    SHCoefficients a(order);
    for (RGB& v : a.values) v = {u(rng), u(rng), u(rng)};
    const double c = std::cos(0.7), s = std::sin(0.7), c2 = std::cos(-1.9), s2 = std::sin(-1.9);
    const Mat3 rx{{{1, 0, 0}, {0, c, -s}, {0, s, c}}};
    const Mat3 rz{{{c2, -s2, 0}, {s2, c2, 0}, {0, 0, 1}}};
    const Mat3 mirror{{{-1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    for (const Mat3& t : {rx * rz, mirror * rx, Mat3{{{0, 0, 1}, {1, 0, 0}, {0, 1, 0}}}}) {
        const SHCoefficients b = SHRotation(order, t).apply(a);
        for (const Vec3& d : random_directions(50, 3)) {
            const RGB va = evaluate(a, d), vb = evaluate(b, t * d);
            for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(va[ch], vb[ch], tolerance);
        }
    }
}

TEST(Rotation, IdentityIsExactToRounding) {
    constexpr double rounding = 1e-14;
    const SHRotation r(8, Mat3{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}});
    for (int l = 0; l <= 8; ++l) {
        const int n = 2 * l + 1;
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) EXPECT_NEAR(r.band(l)[i * n + j], i == j ? 1.0 : 0.0, rounding);
    }
}

// directions.h's formula, point by point: z_i = 1 − (2i + 1)/n exactly, unit vectors, and successive
// points a golden angle apart in azimuth.
TEST(FibonacciDirections, FollowTheLatticeFormula) {
    constexpr int n = 97;
    constexpr double rounding = 1e-15;
    // φ_i = i · golden angle is rounded at up to 235 rad, where a double's spacing is 2.8e-14.
    constexpr double azimuth_rounding = 1e-12;
    const double golden_angle = pi * (3 - std::sqrt(5.0));
    const std::vector<Vec3> d = fibonacci_directions(n);
    ASSERT_EQ(d.size(), static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
        const Vec3& p = d[static_cast<std::size_t>(i)];
        EXPECT_EQ(p.z, 1.0 - (2.0 * i + 1.0) / n) << i;
        EXPECT_NEAR(p.x * p.x + p.y * p.y + p.z * p.z, 1.0, rounding) << i;
        if (i == 0) continue;
        const Vec3& q = d[static_cast<std::size_t>(i - 1)];
        const double turn = std::remainder(std::atan2(p.y, p.x) - std::atan2(q.y, q.x) - golden_angle, 2 * pi);
        EXPECT_NEAR(turn, 0.0, azimuth_rounding) << i;
    }
    EXPECT_TRUE(fibonacci_directions(0).empty());
    EXPECT_TRUE(fibonacci_directions(-1).empty());
}

// Equal-area slices: the z_i are the midpoints of n equal intervals of [−1, 1], so the lattice's mean
// of z² is the midpoint rule's 1/3 − 1/(3n²) (the sphere's mean is 1/3), and the mean of z is 0.
TEST(FibonacciDirections, SampleEqualAreas) {
    constexpr int n = measurement_direction_count;
    constexpr double rounding = 1e-14;
    double z1 = 0, z2 = 0;
    for (const Vec3& p : fibonacci_directions(n)) {
        z1 += p.z;
        z2 += p.z * p.z;
    }
    EXPECT_NEAR(z1 / n, 0.0, rounding);
    EXPECT_NEAR(z2 / n, 1.0 / 3 - 1.0 / (3.0 * n * n), rounding);
}

}  // namespace
}  // namespace shprobe
