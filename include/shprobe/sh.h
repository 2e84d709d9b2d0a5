// shprobe — real spherical harmonics: the basis, evaluation, irradiance and rotation.
//
// Contract (see also man/shprobe.1, CONVENTIONS):
//  * Real, orthonormal SH over the unit sphere, no Condon–Shortley phase:
//        Y_lm = √2 K_lm P_l^|m|(z) cos(mφ)    m > 0
//        Y_l0 =    K_l0 P_l(z)
//        Y_lm = √2 K_lm P_l^|m|(z) sin(|m|φ)  m < 0
//    with K_lm = √((2l+1)/(4π) · (l−|m|)!/(l+|m|)!), x = sinθ cosφ, y = sinθ sinφ, z = cosθ in the
//    output frame. For l ≤ 2 these are the seed's polynomials: Y00 = 0.282095, Y1−1 = 0.488603 y,
//    Y10 = 0.488603 z, Y11 = 0.488603 x, Y2−2 = 1.092548 xy, Y2−1 = 1.092548 yz,
//    Y20 = 0.315392 (3z² − 1), Y21 = 1.092548 xz, Y22 = 0.546274 (x² − y²).
//  * Index i = l(l+1) + m; order N holds (N+1)² coefficients.
//  * Radiance coefficients L_lm = ∫ L(ω) Y_lm(ω) dω (no π folded in); irradiance E_lm = Â_l L_lm with
//    Â_0 = π, Â_1 = 2π/3, Â_2 = π/4, Â_odd>1 = 0, and for even l
//        Â_l = 2π (−1)^(l/2−1) / ((l+2)(l−1)) · l! / (2^l ((l/2)!)²)
//    (Ramamoorthi & Hanrahan, "An Efficient Representation for Irradiance Environment Maps", 2001).
//
// References: Ramamoorthi & Hanrahan 2001; Sloan, "Stupid Spherical Harmonics Tricks", GDC 2008;
// Ivanic & Ruedenberg 1996 (rotation; here computed by exact quadrature instead).
#pragma once

#include <array>
#include <cstddef>
#include <iosfwd>
#include <vector>

namespace shprobe {

// The largest order the library computes. The recurrences are stable far beyond it; the bound keeps
// the per-texel cost (2N+1 products per channel) and the rotation set-up (O(N^4)) reasonable.
inline constexpr int max_order = 32;

inline constexpr int coefficient_count(int order) { return (order + 1) * (order + 1); }
inline constexpr int sh_index(int l, int m) { return l * (l + 1) + m; }

struct Vec3 {
    double x = 0, y = 0, z = 0;
};
using Mat3 = std::array<std::array<double, 3>, 3>;  // row-major: out[r] = Σ_c m[r][c] in[c]

Vec3 operator*(const Mat3& m, const Vec3& v);
Mat3 operator*(const Mat3& a, const Mat3& b);
Mat3 transpose(const Mat3& m);
Vec3 normalized(const Vec3& v);

using RGB = std::array<double, 3>;

// A set of RGB coefficients for every l ≤ order, in index order.
struct SHCoefficients {
    int order = 0;
    std::vector<RGB> values;  // size coefficient_count(order)

    SHCoefficients() = default;
    explicit SHCoefficients(int order_);

    RGB& at(int l, int m) { return values[static_cast<std::size_t>(sh_index(l, m))]; }
    const RGB& at(int l, int m) const { return values[static_cast<std::size_t>(sh_index(l, m))]; }

    // The same coefficients cut to a lower order (or padded with zeros to a higher one).
    SHCoefficients truncated(int new_order) const;

    friend bool operator==(const SHCoefficients&, const SHCoefficients&) = default;
};
std::ostream& operator<<(std::ostream& os, const SHCoefficients& c);

// The polynomial part of the normalised associated Legendre functions: K_lm P_l^m(z) = sin^m θ · q_lm(z)
// (no Condon–Shortley phase), for every 0 ≤ m ≤ l ≤ order, packed at l(l+1)/2 + m.
inline constexpr int zonal_index(int l, int m) { return l * (l + 1) / 2 + m; }
void legendre_polynomials(int order, double z, double* out);

// Y_lm(d) for every l ≤ order into out[0 .. (order+1)²). `d` must be a unit vector.
void eval_basis(int order, const Vec3& d, double* out);
std::vector<double> eval_basis(int order, const Vec3& d);

// The derivative of every Y_lm along the great circle through unit d in the unit tangent direction t
// (t ⊥ d): d/dε Y_lm(cos ε d + sin ε t) at ε = 0, which is ∇_S Y_lm(d) · t. Exact (forward-mode
// differentiation of the recurrences), not a finite difference.
void eval_basis_derivative(int order, const Vec3& d, const Vec3& t, double* out);

// Â_l, the band-l factor of the clamped-cosine convolution.
double irradiance_factor(int l);

// E_lm = Â_l L_lm.
SHCoefficients irradiance_from_radiance(const SHCoefficients& radiance);

// Σ c_i Y_i(d): radiance from radiance coefficients, irradiance from irradiance coefficients.
RGB evaluate(const SHCoefficients& c, const Vec3& d);

// Band-by-band matrices that re-express coefficients after an orthogonal change of frame.
//
// If an environment has coefficients a in frame A and T (orthogonal, det ±1) maps A's directions to
// B's (ω_B = T ω_A), its coefficients in B are b_lm = Σ_m' D^l_mm' a_lm' with
//     D^l_mm' = ∫ Y_lm(T u) Y_lm'(u) du.
// The integrand is a polynomial of degree 2l on the sphere, so Gauss–Legendre in z with l+1 nodes
// times 2l+2 equally spaced longitudes integrates it exactly: D is exact up to rounding.
class SHRotation {
public:
    SHRotation(int order, const Mat3& t);
    SHCoefficients apply(const SHCoefficients& a) const;
    int order() const { return order_; }
    // D^l as a row-major (2l+1)×(2l+1) matrix.
    const std::vector<double>& band(int l) const { return bands_[static_cast<std::size_t>(l)]; }

private:
    int order_;
    std::vector<std::vector<double>> bands_;
};

// Gauss–Legendre nodes and weights on [−1, 1].
struct GaussLegendre {
    std::vector<double> nodes, weights;
};
GaussLegendre gauss_legendre(int n);

}  // namespace shprobe
