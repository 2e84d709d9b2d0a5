#include <shprobe/sh.h>

#include <shprobe/error.h>

#include <cmath>
#include <numbers>
#include <ostream>
#include <utility>
#include <vector>

namespace shprobe {

Vec3 operator*(const Mat3& m, const Vec3& v) {
    return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z, m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
}

Mat3 operator*(const Mat3& a, const Mat3& b) {
    Mat3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) r[i][j] += a[i][k] * b[k][j];
    return r;
}

Mat3 transpose(const Mat3& m) {
    Mat3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r[i][j] = m[j][i];
    return r;
}

Vec3 normalized(const Vec3& v) {
    const double n = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    return {v.x / n, v.y / n, v.z / n};
}

SHCoefficients::SHCoefficients(int order_)
    : order(order_), values(static_cast<std::size_t>(coefficient_count(order_)), RGB{0, 0, 0}) {}

SHCoefficients SHCoefficients::truncated(int new_order) const {
    SHCoefficients out(new_order);
    const std::size_t n = std::min(values.size(), out.values.size());
    for (std::size_t i = 0; i < n; ++i) out.values[i] = values[i];
    return out;
}

std::ostream& operator<<(std::ostream& os, const SHCoefficients& c) {
    os << "SHCoefficients(order " << c.order << ")";
    for (int l = 0; l <= c.order; ++l)
        for (int m = -l; m <= l; ++m) {
            const RGB& v = c.at(l, m);
            os << "\n  L" << l << "," << m << " = [" << v[0] << ", " << v[1] << ", " << v[2] << "]";
        }
    return os;
}

// Writing K_lm P_l^m(z) = sin^m θ · q_lm(z), the q_lm are polynomials with the stable recurrences
//     q_00 = 1/√(4π),  q_mm = √((2m+1)/(2m)) q_{m−1,m−1},  q_{m+1,m} = √(2m+3) z q_mm,
//     q_lm = a_lm (z q_{l−1,m} − b_lm q_{l−2,m}),
//     a_lm = √((4l²−1)/(l²−m²)),  b_lm = √(((l−1)²−m²)/(4(l−1)²−1)).
namespace {

// The recurrences' constants up to the largest order eval_basis accepts, computed once with the very
// expressions the recurrence would evaluate (so the polynomials keep every bit): they cost two square
// roots and two divisions per term, five times the rest of the recurrence.
struct LegendreConstants {
    static constexpr int orders = max_order + 9;
    std::vector<double> qmm, first, a, b;  // q_mm; √(2m+3); a_lm, b_lm at zonal_index(l, m)
    LegendreConstants() : qmm(orders), first(orders), a(zonal_index(orders, 0)), b(a.size()) {
        double q = 0.5 / std::sqrt(std::numbers::pi);
        for (int m = 0; m < orders; ++m) {
            if (m > 0) q *= std::sqrt((2.0 * m + 1.0) / (2.0 * m));
            qmm[static_cast<std::size_t>(m)] = q;
            first[static_cast<std::size_t>(m)] = std::sqrt(2.0 * m + 3.0);
            for (int l = m + 2; l < orders; ++l) {
                const double ll = l, mm = m;
                a[static_cast<std::size_t>(zonal_index(l, m))] = std::sqrt((4 * ll * ll - 1) / (ll * ll - mm * mm));
                b[static_cast<std::size_t>(zonal_index(l, m))] = std::sqrt(((ll - 1) * (ll - 1) - mm * mm) / (4 * (ll - 1) * (ll - 1) - 1));
            }
        }
    }
};

const LegendreConstants& legendre_constants() {
    static const LegendreConstants k;
    return k;
}

}  // namespace

void legendre_polynomials(int order, double z, double* out) {
    const LegendreConstants& k = legendre_constants();
    if (order >= LegendreConstants::orders) throw Error(ExitCode::internal, "legendre_polynomials: order out of range");
    for (int m = 0; m <= order; ++m) {
        const double qmm = k.qmm[static_cast<std::size_t>(m)];
        double q_prev2 = 0, q_prev = qmm;
        out[zonal_index(m, m)] = qmm;
        for (int l = m + 1; l <= order; ++l) {
            double q;
            if (l == m + 1) {
                q = k.first[static_cast<std::size_t>(m)] * z * qmm;
            } else {
                const std::size_t i = static_cast<std::size_t>(zonal_index(l, m));
                q = k.a[i] * (z * q_prev - k.b[i] * q_prev2);
            }
            q_prev2 = q_prev;
            q_prev = q;
            out[zonal_index(l, m)] = q;
        }
    }
}

// Y_lm = √2 q_lm(z) · (Re, Im) of (x + iy)^m: sin^m θ (cos mφ, sin mφ) without trigonometry or a pole.
void eval_basis(int order, const Vec3& d, double* out) {
    double q[zonal_index(max_order + 9, 0)];
    if (order > max_order + 8) throw Error(ExitCode::internal, "eval_basis: order out of range");
    legendre_polynomials(order, d.z, q);
    double re = 1.0, im = 0.0;  // (x + iy)^m
    for (int m = 0; m <= order; ++m) {
        if (m > 0) {
            const double nre = re * d.x - im * d.y;
            im = re * d.y + im * d.x;
            re = nre;
        }
        const double cos_part = m == 0 ? 1.0 : std::numbers::sqrt2 * re;
        const double sin_part = std::numbers::sqrt2 * im;
        for (int l = m; l <= order; ++l) {
            out[sh_index(l, m)] = q[zonal_index(l, m)] * cos_part;
            if (m > 0) out[sh_index(l, -m)] = q[zonal_index(l, m)] * sin_part;
        }
    }
}

void eval_basis_derivative(int order, const Vec3& d, const Vec3& t, double* out) {
    if (order > max_order + 8) throw Error(ExitCode::internal, "eval_basis_derivative: order out of range");
    // Along the curve c(ε) = cos ε d + sin ε t, dc/dε = t at ε = 0: differentiate q_lm(z) and (x + iy)^m.
    double q[zonal_index(max_order + 9, 0)], dq[zonal_index(max_order + 9, 0)];
    const double z = d.z, dz = t.z;
    double qmm = 0.5 / std::sqrt(std::numbers::pi);
    for (int m = 0; m <= order; ++m) {
        if (m > 0) qmm *= std::sqrt((2.0 * m + 1.0) / (2.0 * m));
        q[zonal_index(m, m)] = qmm;
        dq[zonal_index(m, m)] = 0;
        for (int l = m + 1; l <= order; ++l) {
            if (l == m + 1) {
                q[zonal_index(l, m)] = std::sqrt(2.0 * m + 3.0) * z * qmm;
                dq[zonal_index(l, m)] = std::sqrt(2.0 * m + 3.0) * dz * qmm;
            } else {
                const double ll = l, mm = m;
                const double a = std::sqrt((4 * ll * ll - 1) / (ll * ll - mm * mm));
                const double b = std::sqrt(((ll - 1) * (ll - 1) - mm * mm) / (4 * (ll - 1) * (ll - 1) - 1));
                const int i1 = zonal_index(l - 1, m), i2 = zonal_index(l - 2, m);
                q[zonal_index(l, m)] = a * (z * q[i1] - b * q[i2]);
                dq[zonal_index(l, m)] = a * (dz * q[i1] + z * dq[i1] - b * dq[i2]);
            }
        }
    }
    double re = 1.0, im = 0.0, dre = 0.0, dim = 0.0;  // (x + iy)^m and its derivative
    for (int m = 0; m <= order; ++m) {
        if (m > 0) {
            const double nre = re * d.x - im * d.y, nim = re * d.y + im * d.x;
            const double ndre = dre * d.x - dim * d.y + re * t.x - im * t.y;
            const double ndim = dre * d.y + dim * d.x + re * t.y + im * t.x;
            re = nre;
            im = nim;
            dre = ndre;
            dim = ndim;
        }
        const double c = m == 0 ? 1.0 : std::numbers::sqrt2;
        for (int l = m; l <= order; ++l) {
            const double ql = q[zonal_index(l, m)], dql = dq[zonal_index(l, m)];
            out[sh_index(l, m)] = c * (dql * re + ql * dre);
            if (m > 0) out[sh_index(l, -m)] = c * (dql * im + ql * dim);
        }
    }
}

std::vector<double> eval_basis(int order, const Vec3& d) {
    std::vector<double> out(static_cast<std::size_t>(coefficient_count(order)));
    eval_basis(order, d, out.data());
    return out;
}

double irradiance_factor(int l) {
    constexpr double pi = std::numbers::pi;
    if (l == 0) return pi;
    if (l == 1) return 2.0 * pi / 3.0;
    if (l % 2 == 1) return 0.0;
    // l! / (2^l ((l/2)!)²) = C(l, l/2) / 2^l, built as a product to stay in range.
    double central = 1.0;
    for (int k = 1; k <= l / 2; ++k) central *= static_cast<double>(l / 2 + k) / (4.0 * k);
    const double sign = (l / 2 - 1) % 2 == 0 ? 1.0 : -1.0;
    return 2.0 * pi * sign / ((l + 2.0) * (l - 1.0)) * central;
}

SHCoefficients irradiance_from_radiance(const SHCoefficients& radiance) {
    SHCoefficients out = radiance;
    for (int l = 0; l <= radiance.order; ++l) {
        const double a = irradiance_factor(l);
        for (int m = -l; m <= l; ++m)
            for (double& v : out.at(l, m)) v *= a;
    }
    return out;
}

RGB evaluate(const SHCoefficients& c, const Vec3& d) {
    std::vector<double> y = eval_basis(c.order, d);
    RGB sum{0, 0, 0};
    for (std::size_t i = 0; i < y.size(); ++i)
        for (int ch = 0; ch < 3; ++ch) sum[ch] += c.values[i][ch] * y[i];
    return sum;
}

namespace {
// P_n(x) and P_n'(x) by the three-term recurrence.
std::pair<double, double> legendre_and_derivative(int n, double x) {
    double p_prev = 1.0, p = x;
    for (int k = 2; k <= n; ++k) {
        const double next = ((2.0 * k - 1) * x * p - (k - 1.0) * p_prev) / k;
        p_prev = p;
        p = next;
    }
    return {p, n * (x * p - p_prev) / (x * x - 1)};
}
}  // namespace

GaussLegendre gauss_legendre(int n) {
    GaussLegendre g;
    for (int i = 0; i < n; ++i) {
        // Newton's method on P_n from Tricomi's initial guess; converges in a handful of steps.
        double x = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
        for (int iter = 0; iter < 100; ++iter) {
            const auto [p, dp] = legendre_and_derivative(n, x);
            const double dx = p / dp;
            x -= dx;
            if (std::abs(dx) < 1e-16) break;
        }
        const double dp = legendre_and_derivative(n, x).second;
        g.nodes.push_back(x);
        g.weights.push_back(2.0 / ((1 - x * x) * dp * dp));
    }
    return g;
}

SHRotation::SHRotation(int order, const Mat3& t) : order_(order), bands_(static_cast<std::size_t>(order + 1)) {
    if (order < 0 || order > max_order + 8) throw Error(ExitCode::internal, "SHRotation: order out of range");
    for (int l = 0; l <= order; ++l) bands_[static_cast<std::size_t>(l)].assign(static_cast<std::size_t>((2 * l + 1) * (2 * l + 1)), 0.0);
    // Band 0 is invariant: exactly 1. Band l ≥ 1 by its own quadrature, exact for degree 2l, so its
    // bits do not depend on how many bands were asked for.
    bands_[0][0] = 1.0;
    std::vector<double> yu(static_cast<std::size_t>(coefficient_count(order)));
    std::vector<double> ytu(yu.size());
    for (int l = 1; l <= order; ++l) {
        const GaussLegendre gl = gauss_legendre(l + 1);
        const int nphi = 2 * l + 2;
        std::vector<double>& d = bands_[static_cast<std::size_t>(l)];
        const int n = 2 * l + 1, base = l * l;
        for (std::size_t iz = 0; iz < gl.nodes.size(); ++iz) {
            const double z = gl.nodes[iz];
            const double s = std::sqrt(std::max(0.0, 1 - z * z));
            for (int ip = 0; ip < nphi; ++ip) {
                const double phi = 2 * std::numbers::pi * (ip + 0.5) / nphi;
                const Vec3 u{s * std::cos(phi), s * std::sin(phi), z};
                const double w = gl.weights[iz] * 2 * std::numbers::pi / nphi;
                eval_basis(l, u, yu.data());
                eval_basis(l, t * u, ytu.data());
                for (int r = 0; r < n; ++r) {
                    const double a = w * ytu[static_cast<std::size_t>(base + r)];
                    for (int c = 0; c < n; ++c) d[static_cast<std::size_t>(r * n + c)] += a * yu[static_cast<std::size_t>(base + c)];
                }
            }
        }
    }
}

SHCoefficients SHRotation::apply(const SHCoefficients& a) const {
    SHCoefficients b(a.order);
    for (int l = 0; l <= a.order; ++l) {
        const std::vector<double>& d = bands_[static_cast<std::size_t>(l)];
        const int n = 2 * l + 1, base = l * l;
        for (int r = 0; r < n; ++r)
            for (int ch = 0; ch < 3; ++ch) {
                double sum = 0;
                for (int c = 0; c < n; ++c) sum += d[static_cast<std::size_t>(r * n + c)] * a.values[static_cast<std::size_t>(base + c)][ch];
                b.values[static_cast<std::size_t>(base + r)][ch] = sum;
            }
    }
    return b;
}

}  // namespace shprobe
