#include <shprobe/disc.h>

#include <shprobe/error.h>

#include "band_projector.h"
#include "testing.h"
#include "texel_sums.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numbers>
#include <utility>
#include <vector>

// The tensor and accumulation kernels are element-wise loops over a fixed number of lanes: every lane
// does the same IEEE operations in the same order whatever the vector width, so the AVX2 build of them
// and the portable one give the same bits (detail::set_portable_disc_kernel picks one).

namespace shprobe {

namespace {

constexpr double pi = std::numbers::pi;
constexpr int max_nodes = 64;  // the largest Gauss–Legendre rule a cell or an edge uses
constexpr int lanes = 4;       // cells integrated together by the tensor kernel

}  // namespace

std::string to_string(DiscMapping mapping) { return mapping == DiscMapping::angular ? "angular" : "mirrorball"; }

Vec3 disc_direction(DiscMapping mapping, double u, double v) {
    const double r2 = u * u + v * v;
    if (mapping == DiscMapping::angular) {
        if (r2 >= 1.0) return {0, 0, -1};
        if (r2 == 0.0) return {0, 0, 1};
        const double r = std::sqrt(r2);
        // sin(πr) = sin(π(1 − r)): the small argument near the rim keeps its relative accuracy.
        const double s = (r > 0.5 ? std::sin(pi * (1.0 - r)) : std::sin(pi * r)) / r;
        return {s * u, s * v, std::cos(pi * r)};
    }
    if (r2 >= 1.0) return {0, 0, -1};
    const double w = std::sqrt(1.0 - r2);
    return {2 * u * w, 2 * v * w, 1.0 - 2.0 * r2};
}

double disc_solid_angle_density(DiscMapping mapping, double u, double v) {
    const double r2 = u * u + v * v;
    if (r2 > 1.0) return 0.0;
    if (mapping == DiscMapping::mirrorball) return 4.0;
    if (r2 == 0.0) return pi * pi;
    const double r = std::sqrt(r2);
    return pi * (r > 0.5 ? std::sin(pi * (1.0 - r)) : std::sin(pi * r)) / r;
}

namespace {

// ---------------------------------------------------------------------------------------------------
// Tables that depend on the order only.

struct Tables {
    int order = 0;
    int ncoef = 0;
    int nzonal = 0;
    // Symmetric Gauss–Legendre rules on [−1, 1], nodes ascending: nodes[n], weights[n] for n ≤ max_nodes.
    std::vector<std::vector<double>> nodes, weights;
    // The Legendre recurrence of sh.cpp, with √2 folded into the seeds of m > 0:
    //   q_mm = seed[m],  q_{m+1,m} = step[m] z q_mm,  q_lm = ra (z q_{l−1,m} − rb q_{l−2,m}).
    std::vector<double> seed, step, ra, rb;  // ra, rb at zonal index
    // G-form cap coefficients (zonal × (order + 2)): G_lm(ψ) = Σ_k cap[k] e_k(ψ) with
    // e_k = sin²(kψ/2) for even m and kψ − sin kψ for odd m (see cap_basis).
    std::vector<double> cap;
    std::vector<double> mirror;  // per coefficient: Y_lm(−x, y, z) = mirror · Y_lm(x, y, z)
};

Tables make_tables(int order) {
    Tables t;
    t.order = order;
    t.ncoef = coefficient_count(order);
    t.nzonal = zonal_index(order + 1, 0);
    t.nodes.resize(max_nodes + 1);
    t.weights.resize(max_nodes + 1);
    for (int n = 1; n <= max_nodes; ++n) {
        const GaussLegendre g = gauss_legendre(n);
        std::vector<std::pair<double, double>> nw;
        for (int i = 0; i < n; ++i) nw.emplace_back(g.nodes[static_cast<std::size_t>(i)], g.weights[static_cast<std::size_t>(i)]);
        std::sort(nw.begin(), nw.end());
        std::vector<double>& x = t.nodes[static_cast<std::size_t>(n)];
        std::vector<double>& w = t.weights[static_cast<std::size_t>(n)];
        x.resize(static_cast<std::size_t>(n));
        w.resize(static_cast<std::size_t>(n));
        for (int i = 0; i < n; ++i) {
            const std::size_t a = static_cast<std::size_t>(i), b = static_cast<std::size_t>(n - 1 - i);
            x[a] = i == n - 1 - i ? 0.0 : (nw[a].first - nw[b].first) / 2;
            w[a] = (nw[a].second + nw[b].second) / 2;
        }
    }

    t.seed.resize(static_cast<std::size_t>(order + 1));
    t.step.resize(static_cast<std::size_t>(order + 1));
    t.ra.assign(static_cast<std::size_t>(t.nzonal), 0.0);
    t.rb.assign(static_cast<std::size_t>(t.nzonal), 0.0);
    double qmm = 0.5 / std::sqrt(pi);
    for (int m = 0; m <= order; ++m) {
        if (m > 0) qmm *= std::sqrt((2.0 * m + 1.0) / (2.0 * m));
        t.seed[static_cast<std::size_t>(m)] = m == 0 ? qmm : std::numbers::sqrt2 * qmm;
        t.step[static_cast<std::size_t>(m)] = std::sqrt(2.0 * m + 3.0);
        for (int l = m + 2; l <= order; ++l) {
            const double ll = l, mm = m;
            t.ra[static_cast<std::size_t>(zonal_index(l, m))] = std::sqrt((4 * ll * ll - 1) / (ll * ll - mm * mm));
            t.rb[static_cast<std::size_t>(zonal_index(l, m))] = std::sqrt(((ll - 1) * (ll - 1) - mm * mm) / (4 * (ll - 1) * (ll - 1) - 1));
        }
    }

    t.mirror.resize(static_cast<std::size_t>(t.ncoef));
    for (int l = 0; l <= order; ++l)
        for (int m = -l; m <= l; ++m) {
            const int am = m < 0 ? -m : m;
            const double parity = am % 2 == 0 ? 1.0 : -1.0;
            t.mirror[static_cast<std::size_t>(sh_index(l, m))] = m >= 0 ? parity : -parity;
        }

    // Fourier series of g_lm(s) = Q_l^m(cos s) sin s (Q without the √2 of m > 0), exactly from
    // M = order + 3 samples as in latlong.cpp: a sine series of degree l + 1 for even m, a cosine series
    // for odd m. The cap integral C_lm(α) = ∫_0^α g_lm is then
    //     even m: Σ (b_k/k)(1 − cos kα) = Σ (2 b_k/k) sin²(kα/2),
    //     odd m:  a_0 α + Σ (a_k/k) sin kα = −Σ (a_k/k)(kα − sin kα)     (Σ_k a_k = g(0) = 0),
    // and the Green form's radial function, measured from the −Z pole (ψ = π − θ), is
    //     G_lm = F_lm(θ) − F_lm(π) = −(−1)^(l+m) C_lm(ψ)     (Q_l^m(−z) = (−1)^(l+m) Q_l^m(z)).
    const int kmax = order + 1;
    const int samples = order + 3;
    t.cap.assign(static_cast<std::size_t>(t.nzonal) * static_cast<std::size_t>(kmax + 1), 0.0);
    std::vector<double> four(t.cap.size(), 0.0);
    std::vector<double> q(static_cast<std::size_t>(zonal_index(order + 1, 0)));
    for (int s = 0; s < samples; ++s) {
        const long long p = 2LL * s + 1, den = 2LL * samples;
        const auto [ct, st] = cos_sin_pi_ratio(p, den);
        legendre_polynomials(order, ct, q.data());
        for (int l = 0; l <= order; ++l)
            for (int m = 0; m <= l; ++m) {
                const std::size_t z = static_cast<std::size_t>(zonal_index(l, m));
                const double g = q[z] * std::pow(st, m) * st;
                double* a = four.data() + z * static_cast<std::size_t>(kmax + 1);
                for (int k = 0; k <= l + 1; ++k) {
                    const auto [ck, sk] = cos_sin_pi_ratio(k * p, den);
                    if (m % 2 == 0)
                        a[k] += (k == 0 ? 0.0 : 2.0 / samples) * g * sk;
                    else
                        a[k] += (k == 0 ? 1.0 / samples : 2.0 / samples) * g * ck;
                }
            }
    }
    for (int l = 0; l <= order; ++l)
        for (int m = 0; m <= l; ++m) {
            const std::size_t z = static_cast<std::size_t>(zonal_index(l, m));
            const double sign = (l + m) % 2 == 0 ? 1.0 : -1.0;
            for (int k = 1; k <= l + 1; ++k) {
                const double f = four[z * static_cast<std::size_t>(kmax + 1) + static_cast<std::size_t>(k)];
                t.cap[z * static_cast<std::size_t>(kmax + 1) + static_cast<std::size_t>(k)] =
                    m % 2 == 0 ? -sign * 2.0 * f / k : sign * f / k;
            }
        }
    return t;
}

// ---------------------------------------------------------------------------------------------------
// Node counts.
//
// A cell is a square [U, U+2] × [V, V+2] in units of 1/D (D = N·k), so Gauss–Legendre works on
// intervals of half-length a = 1/D. Two error models, both relative to the integral:
//   * smooth: an integrand whose derivatives grow like K^j loses (2aK)^2n (n!)^4 / ((2n+1)((2n)!)^3);
//   * branch point at distance d beyond the interval: ρ^−2n with ρ = 1 + β + √((1+β)² − 1), β = d/a.
// The rule takes the smallest n meeting a target for both (per axis). Checked against long-double
// quadrature of 30-node rules on 2×2 to 6×6 sub-cells: the chosen rules sit at the rounding floor
// (≤ 4e-15 of a texel's scale, most ≤ 1e-15); tests/disc_test.cpp keeps them honest.

constexpr double rule_target = 1e-17;

int smooth_nodes(double kappa) {  // kappa = 2aK
    if (kappa <= 0) return 1;
    double lg = 0;  // log of (n!)^4 / ((2n+1)((2n)!)^3) κ^2n, built incrementally
    const double lk = std::log(kappa);
    const double target = std::log(rule_target);
    for (int n = 1; n <= max_nodes; ++n) {
        // n!^4: + 4 log n; (2n)!^3: + 3 (log(2n) + log(2n−1))
        lg += 4 * std::log(static_cast<double>(n)) - 3 * (std::log(2.0 * n) + std::log(2.0 * n - 1)) + 2 * lk;
        const double e = lg - std::log(2.0 * n + 1);
        if (e <= target) return n;
    }
    return max_nodes + 1;
}

// The smallest β at which n nodes meet the target: ρ_n = target^(−1/2n), β_n = (ρ_n + 1/ρ_n)/2 − 1.
struct BranchThresholds {
    double beta[max_nodes + 1];
    BranchThresholds() {
        for (int n = 1; n <= max_nodes; ++n) {
            const double rho = std::exp(-std::log(rule_target) / (2.0 * n));
            beta[n] = (rho + 1 / rho) / 2 - 1;
        }
    }
};
const BranchThresholds branch_thresholds;

int branch_nodes(double beta) {
    for (int n = 1; n <= max_nodes; ++n)
        if (beta >= branch_thresholds.beta[n]) return n;
    return max_nodes + 1;
}

// ---------------------------------------------------------------------------------------------------
// Geometry of one (size, order, mapping).

struct Geometry {
    int size = 0;
    int order = 0;
    DiscMapping mapping = DiscMapping::angular;
    int k = 1;          // cells per texel along each axis
    long long D = 0;    // size · k: cell corners are integers over D, cells 2 wide
    Tables tables;
    int smooth_n = 1;   // the smooth-model node count for a cell (angular; mirror-ball interior)
    int tensor_cap = 0; // mirror-ball cells needing more nodes than this per axis go to Green's theorem
    std::vector<double> rim_root;  // mirror ball: √(D² − q²) for q = 0 … D, the rim's distance along a cell line
};

Geometry make_geometry(int size, int order, DiscMapping mapping) {
    if (size < 1 || size > (1 << 20)) throw Error(ExitCode::internal, "disc: bad image size");
    if (order < 0 || order > max_order) throw Error(ExitCode::internal, "disc: order out of range");
    Geometry g;
    g.size = size;
    g.order = order;
    g.mapping = mapping;
    g.k = size >= 8 ? 1 : (8 + size - 1) / size;
    g.D = static_cast<long long>(size) * g.k;
    g.tables = make_tables(order);
    const double a = 1.0 / static_cast<double>(g.D);
    // Frequencies in the image plane: angular θ = πr, so Y_l varies like e^{i(l+1)πr}, and the density
    // sin(πr)/r adds π; the mirror ball's θ = 2 arcsin r starts at 2(l+1) (its growth toward the rim
    // is the branch point, counted separately).
    const double K = mapping == DiscMapping::angular ? pi * (order + 2) : 2.0 * (order + 1);
    g.smooth_n = order == 0 && mapping == DiscMapping::mirrorball ? 1 : smooth_nodes(2 * a * K);
    if (g.smooth_n > max_nodes) throw Error(ExitCode::internal, "disc: order too high for the cell size");
    g.tensor_cap = 12;
    if (mapping == DiscMapping::mirrorball) {
        g.rim_root.resize(static_cast<std::size_t>(g.D) + 1);
        for (long long q = 0; q <= g.D; ++q) g.rim_root[static_cast<std::size_t>(q)] = std::sqrt(static_cast<double>(g.D * g.D - q * q));
    }
    return g;
}

enum class CellKind { outside, tensor, green };
struct CellPlan {
    CellKind kind = CellKind::outside;
    int nu = 0, nv = 0;
};

CellPlan plan_cell(const Geometry& g, long long U, long long V) {
    const long long D2 = g.D * g.D;
    auto nearest = [](long long lo) { return lo > 0 ? lo : (lo + 2 < 0 ? lo + 2 : 0); };
    auto farthest = [](long long lo) { return std::max(std::llabs(lo), std::llabs(lo + 2)); };
    const long long nu = nearest(U), nv = nearest(V);
    CellPlan p;
    if (nu * nu + nv * nv >= D2) return p;  // no area inside the disc
    const long long fu = farthest(U), fv = farthest(V);
    if (fu * fu + fv * fv > D2) {
        p.kind = CellKind::green;  // straddles the rim
        return p;
    }
    p.kind = CellKind::tensor;
    p.nu = p.nv = g.smooth_n;
    if (g.mapping == DiscMapping::mirrorball && g.order >= 1) {
        // Odd m carry √(1 − u² − v²): along a line v = const it branches at u = ±√(1 − v²). The cell's
        // nearest approach, in units of a = 1/D: β_u = (D² − fu² − fv²)/(√(D² − fv²) + fu).
        const double gap = static_cast<double>(D2 - fu * fu - fv * fv);
        if (gap <= 0) {
            p.kind = CellKind::green;  // a corner on the rim
            return p;
        }
        const double bu = gap / (g.rim_root[static_cast<std::size_t>(fv)] + static_cast<double>(fu));
        const double bv = gap / (g.rim_root[static_cast<std::size_t>(fu)] + static_cast<double>(fv));
        const int branch_u = branch_nodes(bu), branch_v = branch_nodes(bv);
        // Too close to the branch line for Gauss–Legendre: Green's theorem (such cells lie far from the
        // centre, where the rim-referenced form is valid).
        if (branch_u > g.tensor_cap || branch_v > g.tensor_cap) {
            p.kind = CellKind::green;
            return p;
        }
        p.nu = std::max(p.nu, branch_u);
        p.nv = std::max(p.nv, branch_v);
    }
    return p;
}

// ---------------------------------------------------------------------------------------------------
// Tensor Gauss–Legendre over `lanes` cells of one cell row at once.
//
// I[c · lanes + t] = ∫_cell t Y_c dω for cells [ucn[t] − 1, ucn[t] + 1] × [vcn − 1, vcn + 1] / D.

// cos(πx/2) and sin(πx/2)/x as polynomials in x² (Taylor, |error| < 1e-20 for x ≤ 1.6): no libm call in
// the kernel, and the same bits in every lane.
constexpr int cos_terms = 14, sin_terms = 14;
struct HalfAngleSeries {
    double c[cos_terms], s[sin_terms];
    HalfAngleSeries() {
        const double h = pi / 2, h2 = h * h;
        double t = 1;
        for (int k = 0; k < cos_terms; ++k) {  // (−1)^k h^2k / (2k)!
            c[k] = t;
            t *= -h2 / ((2.0 * k + 1) * (2.0 * k + 2));
        }
        t = h;
        for (int k = 0; k < sin_terms; ++k) {  // (−1)^k h^(2k+1) / (2k+1)!
            s[k] = t;
            t *= -h2 / ((2.0 * k + 2) * (2.0 * k + 3));
        }
    }
};
const HalfAngleSeries half_angle;

// Four lanes as one GCC vector: element-wise IEEE arithmetic, whichever instructions carry it.
typedef double v4d __attribute__((vector_size(4 * sizeof(double))));
typedef double v4d_unaligned __attribute__((vector_size(4 * sizeof(double)), aligned(alignof(double))));
static_assert(lanes == 4);
#define splat(x) (v4d{} + (x))

// Lane-wise square root of non-negative lanes (a statement: `to` = √x), correctly rounded on either path,
// so the bits are those of std::sqrt: one vsqrtpd on the AVX2 path (written out: GCC does not vectorise
// the lanes' square roots), each lane's square root (built without errno) on the portable one.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define sqrt4(avx2, to, x)                                                                                             \
    do {                                                                                                               \
        const v4d x_ = (x);                                                                                            \
        if constexpr (avx2) {                                                                                          \
            asm("vsqrtpd %1, %0" : "=x"(to) : "x"(x_));                                                                \
        } else {                                                                                                       \
            to = v4d{__builtin_sqrt(x_[0]), __builtin_sqrt(x_[1]), __builtin_sqrt(x_[2]), __builtin_sqrt(x_[3])};      \
        }                                                                                                              \
    } while (false)
#else
#define sqrt4(avx2, to, x)                                                                                             \
    do {                                                                                                               \
        const v4d x_ = (x);                                                                                            \
        to = v4d{__builtin_sqrt(x_[0]), __builtin_sqrt(x_[1]), __builtin_sqrt(x_[2]), __builtin_sqrt(x_[3])};          \
    } while (false)
#endif

// How a tensor batch turns nodes into directions.
enum class Regime {
    angular_centre,  // r ≤ ½ at the cell centre: cos(πr/2), sin(πr/2)/r from r²
    angular_rim,     // r > ½: from s = 1 − r = (1 − r²)/(1 + r), so sin(πr) = sin(πs) keeps its digits
    mirrorball,
};

// c[a] = cos(πx/2), s[a] = sin(πx/2)/x by Horner in x2[a] = x², for a < n: four nodes at a time, their eight
// chains in registers (each lane's operations are those of one Horner evaluation). x2 and the outputs
// have room for n + 3 entries; the entries past n are filled and computed, and mean nothing.
__attribute__((always_inline)) inline void half_angle_polynomials(v4d* x2, int n, v4d* c, v4d* s) {
    static_assert(cos_terms == sin_terms);
    for (int a = n; a < n + 3; ++a) x2[a] = splat(0.0);
    for (int a0 = 0; a0 < n; a0 += 4) {
        v4d c0 = splat(half_angle.c[cos_terms - 1]), c1 = c0, c2 = c0, c3 = c0;
        v4d s0 = splat(half_angle.s[sin_terms - 1]), s1 = s0, s2 = s0, s3 = s0;
        const v4d x0 = x2[a0], x1 = x2[a0 + 1], xx2 = x2[a0 + 2], x3 = x2[a0 + 3];
        for (int i = cos_terms - 2; i >= 0; --i) {
            const double ci = half_angle.c[i], si = half_angle.s[i];
            c0 = c0 * x0 + ci;
            c1 = c1 * x1 + ci;
            c2 = c2 * xx2 + ci;
            c3 = c3 * x3 + ci;
            s0 = s0 * x0 + si;
            s1 = s1 * x1 + si;
            s2 = s2 * xx2 + si;
            s3 = s3 * x3 + si;
        }
        c[a0] = c0, c[a0 + 1] = c1, c[a0 + 2] = c2, c[a0 + 3] = c3;
        s[a0] = s0, s[a0 + 1] = s1, s[a0 + 2] = s2, s[a0 + 3] = s3;
    }
}

// Uc, Vc: cell-centre numerators (integers), G = D² − Uc² − Vc² (an exact integer), so that at a node
//     D² (1 − r²) = G − 2 Uc x_a − x_a² − 2 Vc x_b − x_b²
// without the cancellation of 1 − u² − v² near the rim.
// Order: the order as a constant (0 … 4 and 8, the highest order of a default bake's truncation
// estimate: the loops unroll, and up to order 4 the accumulators stay in registers), or −1 for tb.order.
// Either way every lane does the same operations in the same order, so the bits are the same. Avx2: the
// instantiation runs in the AVX2 kernel (its square roots are vsqrtpd).
template <Regime regime, int Order, bool Avx2>
__attribute__((always_inline)) inline void tensor_kernel_impl(const Tables& tb, double D, double Vc, int nu, int nv, const double* Uc_,
                                                             const double* G_, double* I) {
    const int order = Order >= 0 ? Order : tb.order;
    const int ncoef = Order >= 0 ? (Order + 1) * (Order + 1) : tb.ncoef;
    v4d acc[Order >= 0 ? (Order + 1) * (Order + 1) : (max_order + 1) * (max_order + 1)];  // one vector of lanes per coefficient
    for (int c = 0; c < ncoef; ++c) acc[c] = splat(0.0);
    const double* xu = tb.nodes[static_cast<std::size_t>(nu)].data();
    const double* wu = tb.weights[static_cast<std::size_t>(nu)].data();
    const double* xv = tb.nodes[static_cast<std::size_t>(nv)].data();
    const double* wv = tb.weights[static_cast<std::size_t>(nv)].data();
    const double area = 1.0 / (D * D);
    const double* seed = tb.seed.data();
    const double* step = tb.step.data();
    const double* ra = tb.ra.data();
    const double* rb = tb.rb.data();
    const v4d Uc{Uc_[0], Uc_[1], Uc_[2], Uc_[3]};
    const v4d G{G_[0], G_[1], G_[2], G_[3]};
    const v4d Dv = splat(D);

    // The directions of one node row (one v node, every u node) first, the polynomials of all its nodes
    // advanced together: independent chains instead of one chain's latency. Each lane's operations and
    // their order are those of one node alone.
    v4d X_[max_nodes], Y_[max_nodes], Z_[max_nodes], W_[max_nodes];
    v4d u[max_nodes], uu[max_nodes], P[max_nodes];  // per u node: u, u², D²(1 − u²) − (the v part)
    for (int a = 0; a < nu; ++a) {
        u[a] = (Uc + xu[a]) / Dv;
        uu[a] = u[a] * u[a];
        P[a] = (G - 2 * Uc * xu[a]) - xu[a] * xu[a];
    }
    for (int b = 0; b < nv; ++b) {
        const double v = (Vc + xv[b]) / D;
        const double v2 = v * v;
        const double vterm = 2 * Vc * xv[b] + xv[b] * xv[b];
        if constexpr (regime == Regime::angular_centre) {
            v4d r2[max_nodes + 3], c[max_nodes + 3], s[max_nodes + 3];
            for (int a = 0; a < nu; ++a) r2[a] = uu[a] + v2;
            half_angle_polynomials(r2, nu, c, s);
            for (int a = 0; a < nu; ++a) {
                const double wab = wu[a] * wv[b] * area;
                const v4d sr = 2 * c[a] * s[a];  // sin(πr)/r
                X_[a] = sr * u[a];
                Y_[a] = sr * v;
                Z_[a] = c[a] * c[a] - r2[a] * (s[a] * s[a]);  // cos(πr) = cos²(πr/2) − sin²(πr/2)
                W_[a] = wab * (pi * sr);
            }
        } else if constexpr (regime == Regime::angular_rim) {
            v4d r[max_nodes], x[max_nodes], x2[max_nodes + 3], c[max_nodes + 3], s[max_nodes + 3];
            for (int a = 0; a < nu; ++a) {
                const v4d om = (P[a] - vterm) * area;  // 1 − r²
                const v4d r2 = uu[a] + v2;
                sqrt4(Avx2, r[a], r2);
                x[a] = 2 * om / (1 + r[a]);  // 2s
                x2[a] = x[a] * x[a];
            }
            half_angle_polynomials(x2, nu, c, s);
            for (int a = 0; a < nu; ++a) {
                const double wab = wu[a] * wv[b] * area;
                const v4d sr = s[a] * x[a] / r[a];  // sin(πs)/r = sin(πr)/r
                X_[a] = sr * u[a];
                Y_[a] = sr * v;
                Z_[a] = -c[a];  // cos(πr) = −cos(πs)
                W_[a] = wab * (pi * sr);
            }
        } else {
            for (int a = 0; a < nu; ++a) {
                const double wab = wu[a] * wv[b] * area;
                const v4d om = (P[a] - vterm) * area;  // 1 − r²
                v4d w;
                sqrt4(Avx2, w, om);
                X_[a] = 2 * u[a] * w;
                Y_[a] = 2 * v * w;
                Z_[a] = 2 * om - 1;
                W_[a] = splat(wab * 4.0);
            }
        }
        for (int a = 0; a < nu; ++a) {
            const v4d X = X_[a], Y = Y_[a], Z = Z_[a], W = W_[a];
            v4d re = splat(1.0), im = splat(0.0);
            for (int m = 0; m <= order; ++m) {
                if (m > 0) {
                    const v4d nre = re * X - im * Y;
                    im = re * Y + im * X;
                    re = nre;
                }
                const v4d wr = W * re, wi = W * im;
                v4d q1 = splat(seed[m]), q2;
                acc[sh_index(m, m)] += q1 * wr;
                if (m > 0) acc[sh_index(m, -m)] += q1 * wi;
                if (m + 1 > order) break;
                q2 = q1;
                q1 = step[m] * Z * q2;
                acc[sh_index(m + 1, m)] += q1 * wr;
                if (m > 0) acc[sh_index(m + 1, -m)] += q1 * wi;
                for (int l = m + 2; l <= order; ++l) {
                    const double A = ra[zonal_index(l, m)], B = rb[zonal_index(l, m)];
                    const v4d q = A * (Z * q1 - B * q2);
                    q2 = q1;
                    q1 = q;
                    acc[sh_index(l, m)] += q * wr;
                    if (m > 0) acc[sh_index(l, -m)] += q * wi;
                }
            }
        }
    }
    for (int c = 0; c < ncoef; ++c) reinterpret_cast<v4d_unaligned*>(I)[c] = acc[c];
}

template <Regime regime, bool Avx2>
__attribute__((always_inline)) inline void tensor_kernel_orders(const Tables& tb, double D, double Vc, int nu, int nv, const double* Uc,
                                                               const double* G, double* I) {
    switch (tb.order) {
        case 0: return tensor_kernel_impl<regime, 0, Avx2>(tb, D, Vc, nu, nv, Uc, G, I);
        case 1: return tensor_kernel_impl<regime, 1, Avx2>(tb, D, Vc, nu, nv, Uc, G, I);
        case 2: return tensor_kernel_impl<regime, 2, Avx2>(tb, D, Vc, nu, nv, Uc, G, I);
        case 3: return tensor_kernel_impl<regime, 3, Avx2>(tb, D, Vc, nu, nv, Uc, G, I);
        case 4: return tensor_kernel_impl<regime, 4, Avx2>(tb, D, Vc, nu, nv, Uc, G, I);
        case 8: return tensor_kernel_impl<regime, 8, Avx2>(tb, D, Vc, nu, nv, Uc, G, I);
        default: return tensor_kernel_impl<regime, -1, Avx2>(tb, D, Vc, nu, nv, Uc, G, I);
    }
}

// The tensor kernel for AVX2 and for any x86-64 (or other) CPU: the same source, the same bits.
#define SHPROBE_TENSOR_KERNELS(suffix, avx2, attributes)                                                                     \
    attributes void tensor_kernel_##suffix(const Tables& tb, Regime regime, double D, double Vc, int nu, int nv,          \
                                           const double* Uc, const double* G, double* I) {                               \
        switch (regime) {                                                                                                \
            case Regime::angular_centre: return tensor_kernel_orders<Regime::angular_centre, avx2>(tb, D, Vc, nu, nv, Uc, G, I); \
            case Regime::angular_rim: return tensor_kernel_orders<Regime::angular_rim, avx2>(tb, D, Vc, nu, nv, Uc, G, I);       \
            case Regime::mirrorball: return tensor_kernel_orders<Regime::mirrorball, avx2>(tb, D, Vc, nu, nv, Uc, G, I);         \
        }                                                                                                                \
    }
SHPROBE_TENSOR_KERNELS(portable, false, __attribute__((optimize("no-math-errno"))))
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
SHPROBE_TENSOR_KERNELS(avx2, true, __attribute__((target("avx2"), optimize("no-math-errno"))))
std::atomic<bool> disc_avx2{__builtin_cpu_supports("avx2") != 0};
#else
std::atomic<bool> disc_avx2{false};
#endif
#undef SHPROBE_TENSOR_KERNELS

void tensor_kernel(const Tables& tb, Regime regime, double D, double Vc, int nu, int nv, const double* Uc, const double* G, double* I) {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    if (disc_avx2.load(std::memory_order_relaxed)) return tensor_kernel_avx2(tb, regime, D, Vc, nu, nv, Uc, G, I);
#endif
    tensor_kernel_portable(tb, regime, D, Vc, nu, nv, Uc, G, I);
}

#undef splat
#undef sqrt4

// ---------------------------------------------------------------------------------------------------
// Green's theorem for cells that straddle the rim (or hug it, mirror ball).
//
// On the disc, Y_lm dω = d[G_lm(r) t_m(φ) dφ] with G_lm = F_lm(θ(r)) − F_lm(π) (disc.h), smooth away
// from the centre and 0 on the rim. So ∫_{cell ∩ disc} Y_lm dω is the sum over the cell's four edges,
// clipped to the disc, of ∫ G_lm t_m dφ; the rim arcs contribute nothing. (Cells that straddle the rim
// never contain the centre: they lie at r > 1 − 2√2/8.)
//
// Along the line u = c (v = p) dφ = c dp / r²; along v = c (u = p) dφ = −c dp / r². Each clipped edge is
// split at p = 0 so that every piece approaches one point e = ±p_s, p_s = √(1 − c²), where the line
// meets the rim; it is integrated in σ = |p − e| (angular: the integrand is entire in σ) or in √σ
// (mirror ball: G_lm carries (1 − r²)^{1/2} = (σ (2p_s − σ))^{1/2} for odd m, analytic in √σ).
// 1 − r² = σ (2 p_s − σ) keeps its relative accuracy at the rim; σ at a cell corner comes from integers.

struct GreenScratch {
    std::vector<double> ek, ok;  // cap basis at one node
    std::vector<double> gz;      // G at zonal index
    std::vector<double> piece;   // one piece's sum: pieces of opposite sign are added only as totals
    explicit GreenScratch(const Tables& t)
        : ek(static_cast<std::size_t>(t.order + 2)), ok(ek.size()), gz(static_cast<std::size_t>(t.nzonal)),
          piece(static_cast<std::size_t>(t.ncoef)) {}
};

// e_k = sin²(kψ/2) and o_k = kψ − sin kψ for k = 1 … K, from (cos ψ/2, sin ψ/2).
void cap_basis(int K, double psi, double ch, double sh, double* ek, double* ok) {
    double c = ch, s = sh;  // cos(kψ/2), sin(kψ/2) by complex powers: no cancellation for small ψ
    for (int k = 1; k <= K; ++k) {
        if (k > 1) {
            const double nc = c * ch - s * sh;
            s = s * ch + c * sh;
            c = nc;
        }
        ek[k] = s * s;
        const double y = k * psi;
        if (y < 1.0) {  // y − sin y = y³ (1/3! − y²/5! + y⁴/7! − …): 9 terms reach 1e-17 at y = 1
            const double y2 = y * y;
            double sum = 0, term = 1.0 / 6.0;
            for (int j = 0; j < 9; ++j) {
                sum += term;
                term *= -y2 / ((2.0 * j + 4) * (2.0 * j + 5));
            }
            ok[k] = y * y2 * sum;
        } else {
            ok[k] = y - 2 * s * c;
        }
    }
}

struct GreenContext {
    const Geometry* g;
    GreenScratch* scratch;
};

int edge_nodes(const Geometry& g, double half_length_x) {
    // The edge integrand, as a function of σ (angular) or √σ (mirror ball), is smooth with derivatives
    // growing like (order + 1)·π (angular) or (order + 1)·2√2 (mirror ball: dψ/d√σ ≤ 2√(2 p_s)), plus the
    // 1/r² and t_m factors (r > 0.6 on these cells); two more in K and two more nodes for margin.
    // Checked against 64-node rules on every rim cell of maps from 1×1 to 1000×1000.
    const double K = g.mapping == DiscMapping::angular ? pi * (g.order + 3) : 2.0 * std::numbers::sqrt2 * (g.order + 3);
    return std::min(max_nodes, smooth_nodes(2 * half_length_x * K) + 2);
}

// Adds ∫ over the piece σ ∈ [s0, s0 + ds] of the line (vertical: u = c; else v = c), p on the side
// `side` (±1) of 0, times `sign`, into out. ds is passed separately because it is known exactly (a
// difference of integer corner coordinates, a corner's σ, or |P|/D), and the length of the piece in √σ
// must not be a difference of two square roots.
void green_piece(const GreenContext& ctx, double c, bool vertical, double ps, int side, double s0, double ds, double sign,
                 double* out) {
    const Geometry& g = *ctx.g;
    const Tables& tb = g.tables;
    const bool mirror = g.mapping == DiscMapping::mirrorball;
    const int order = g.order;
    const int K = order + 1;
    if (!(ds > 0)) return;
    double x0, half;
    if (mirror) {
        x0 = std::sqrt(s0);
        half = ds / (x0 + std::sqrt(s0 + ds)) / 2;
    } else {
        x0 = s0;
        half = ds / 2;
    }
    const double mid = x0 + half;
    const int n = edge_nodes(g, half);
    const double* xs = tb.nodes[static_cast<std::size_t>(n)].data();
    const double* ws = tb.weights[static_cast<std::size_t>(n)].data();
    GreenScratch& S = *ctx.scratch;
    double* ek = S.ek.data();
    double* ok = S.ok.data();
    double* gz = S.gz.data();
    double* acc = S.piece.data();
    std::fill(S.piece.begin(), S.piece.end(), 0.0);
    const double line = vertical ? c : -c;
    for (int i = 0; i < n; ++i) {
        const double x = mid + half * xs[i];
        const double sigma = mirror ? x * x : x;
        const double jac = mirror ? 2 * x : 1.0;
        const double om = sigma * (2 * ps - sigma);  // 1 − r²
        const double p = side * (ps - sigma);
        const double r2 = c * c + p * p;
        const double r = std::sqrt(r2);
        double psi, ch, sh;
        if (mirror) {  // ψ = π − 2 arcsin r = 2 arccos r: cos(ψ/2) = r, sin(ψ/2) = √(1 − r²)
            sh = std::sqrt(om);
            ch = r;
            psi = 2 * std::atan2(sh, ch);
        } else {  // ψ = π (1 − r)
            psi = pi * om / (1 + r);
            ch = std::cos(psi / 2);
            sh = std::sin(psi / 2);
        }
        cap_basis(K, psi, ch, sh, ek, ok);
        for (int l = 0; l <= order; ++l)
            for (int m = 0; m <= l; ++m) {
                const std::size_t z = static_cast<std::size_t>(zonal_index(l, m));
                const double* cf = tb.cap.data() + z * static_cast<std::size_t>(K + 1);
                const double* e = m % 2 == 0 ? ek : ok;
                double sum = 0;
                for (int k = 1; k <= l + 1; ++k) sum += cf[k] * e[k];
                gz[z] = sum;
            }
        const double u = vertical ? c : p, v = vertical ? p : c;
        const double wt = sign * ws[i] * half * jac * line / r2;
        const double cu = u / r, sv = v / r;
        double re = 1, im = 0;
        for (int m = 0; m <= order; ++m) {
            if (m > 0) {
                const double nre = re * cu - im * sv;
                im = re * sv + im * cu;
                re = nre;
            }
            const double f = m == 0 ? 1.0 : std::numbers::sqrt2;
            const double wr = wt * f * re, wi = wt * f * im;
            for (int l = m; l <= order; ++l) {
                const double G = gz[zonal_index(l, m)];
                acc[sh_index(l, m)] += G * wr;
                if (m > 0) acc[sh_index(l, -m)] += G * wi;
            }
        }
    }
    for (int i = 0; i < tb.ncoef; ++i) out[i] += acc[i];
}

// ∫ along the line (vertical: u = C/D, v = p; else v = C/D, u = p) from p = P0/D to P1/D (P0 ≠ P1, either
// order), clipped to the disc, into out.
void green_edge(const GreenContext& ctx, long long C, bool vertical, long long P0, long long P1, double* out) {
    const Geometry& g = *ctx.g;
    if (C == 0) return;  // a radial line: dφ = 0
    const long long D = g.D, D2 = D * D;
    const long long rest = D2 - C * C;  // D² (1 − c²)
    if (rest <= 0) return;              // the line misses the disc's interior
    const double sign = P1 > P0 ? 1.0 : -1.0;
    const long long lo = std::min(P0, P1), hi = std::max(P0, P1);
    if (lo >= 0 && lo * lo >= rest) return;
    if (hi <= 0 && hi * hi >= rest) return;
    const double Dd = static_cast<double>(D);
    const double psn = std::sqrt(static_cast<double>(rest));  // p_s in units of 1/D
    const double ps = psn / Dd;
    const double c = static_cast<double>(C) / Dd;
    // An end of a piece: a corner inside the disc (σ from integers), or the rim point (σ = 0).
    struct End {
        bool rim;
        long long a;  // |P| for a corner
        double sigma;
    };
    auto end_at = [&](long long P) {
        const long long a = P < 0 ? -P : P;
        if (a * a >= rest) return End{true, 0, 0.0};
        return End{false, a, static_cast<double>(rest - a * a) / (psn + static_cast<double>(a)) / Dd};
    };
    // Δσ between the near end (closer to the rim) and the far end of a piece on one side.
    auto piece = [&](int side, const End& near, const End& far) {
        const double ds = near.rim ? far.sigma : static_cast<double>(near.a - far.a) / Dd;
        green_piece(ctx, c, vertical, ps, side, near.sigma, ds, sign, out);
    };
    const End zero{false, 0, ps};
    if (lo < 0 && hi > 0) {
        const End a = end_at(lo), b = end_at(hi);
        // to p = 0: Δσ = p_s − σ(end) = |P|/D for a corner, p_s from the rim
        green_piece(ctx, c, vertical, ps, -1, a.sigma, a.rim ? ps : static_cast<double>(a.a) / Dd, sign, out);
        green_piece(ctx, c, vertical, ps, +1, b.sigma, b.rim ? ps : static_cast<double>(b.a) / Dd, sign, out);
    } else if (hi <= 0) {
        piece(-1, end_at(lo), hi == 0 ? zero : end_at(hi));
    } else {
        piece(+1, end_at(hi), lo == 0 ? zero : end_at(lo));
    }
}

void green_cell(const GreenContext& ctx, long long U, long long V, double* out) {
    // The form vanishes on the rim but not at the centre: it is valid on cells that do not reach r = 0.
    if (U <= 0 && U + 2 >= 0 && V <= 0 && V + 2 >= 0) throw Error(ExitCode::internal, "disc: Green's theorem on a cell at the centre");
    std::fill(out, out + ctx.g->tables.ncoef, 0.0);
    green_edge(ctx, V, false, U, U + 2, out);          // bottom, left to right
    green_edge(ctx, U + 2, true, V, V + 2, out);       // right, upward
    green_edge(ctx, V + 2, false, U + 2, U, out);      // top, right to left
    green_edge(ctx, U, true, V + 2, V, out);           // left, downward
}

// ---------------------------------------------------------------------------------------------------
// One texel row: the texel integrals T[c · stride + i] of every texel i of row j.

class RowIntegrator {
public:
    explicit RowIntegrator(const Geometry& g)
        : g_(&g), green_(g.tables), batch_(static_cast<std::size_t>(g.tables.ncoef) * lanes), cell_(static_cast<std::size_t>(g.tables.ncoef)) {}

    // The texels of row j that meet the disc: [begin, end), symmetric about the centre column.
    static std::pair<int, int> disc_columns(int size, int j) {
        const long long N = size;
        const long long V0 = N - 2LL * j - 2;
        const long long nv = V0 > 0 ? V0 : (V0 + 2 < 0 ? V0 + 2 : 0);
        int begin = 0;
        while (begin < size) {
            const long long U0 = 2LL * begin - N;
            const long long nu = U0 > 0 ? U0 : (U0 + 2 < 0 ? U0 + 2 : 0);
            if (nu * nu + nv * nv < N * N) break;
            ++begin;
        }
        if (begin >= size) return {0, 0};
        return {begin, size - begin};
    }

    // Fills T for the texels [i0, i1) of row j (texels that miss the disc get 0; texels outside [i0, i1)
    // may be written too). Texels of the right half are mirror images of the left half's.
    void integrate(int j, double* T, std::size_t stride, int i0, int i1) {
        const Geometry& g = *g_;
        const int N = g.size, k = g.k, nc = g.tables.ncoef;
        const auto [begin, end] = disc_columns(N, j);
        // Every texel of [begin, end) is written below; the others meet no disc and are 0.
        for (int c = 0; c < nc; ++c) {
            double* row = T + static_cast<std::size_t>(c) * stride;
            std::fill(row, row + begin, 0.0);
            std::fill(row + std::max(begin, end), row + N, 0.0);
        }
        if (begin >= end) return;
        const int half = N / 2;  // texels [0, half) are integrated; [N − half, N) mirrored; N odd: centre too
        // The texels to integrate: left-half images of [i0, i1) ∩ [begin, end).
        int lo = N, hi = -1;
        for (int i = std::max(i0, begin); i < std::min(i1, end); ++i) {
            const int src = i < N - half ? i : N - 1 - i;
            lo = std::min(lo, src);
            hi = std::max(hi, src);
        }
        if (hi < lo) return;
        const int count = hi - lo + 1;
        // Cells: k > 1 only for maps under 8×8; their per-cell results are summed in a fixed order.
        if (k > 1) cells_.assign(static_cast<std::size_t>(count) * k * k * nc, 0.0);
        for (int b = 0; b < k; ++b) {  // sub-rows from the top
            const long long V = (static_cast<long long>(N) - 2LL * j - 2) * k + 2LL * (k - 1 - b);
            pending_.clear();
            for (int i = lo; i <= hi; ++i)
                for (int a = 0; a < k; ++a) {
                    const long long U = (2LL * i - N) * k + 2LL * a;
                    const CellPlan p = plan_cell(g, U, V);
                    double* dst;
                    std::size_t dstride;
                    if (k == 1) {
                        dst = T + i;
                        dstride = stride;
                    } else {
                        dst = cells_.data() + ((static_cast<std::size_t>(i - lo) * k + static_cast<std::size_t>(b)) * k + static_cast<std::size_t>(a)) * nc;
                        dstride = 1;
                    }
                    if (p.kind == CellKind::outside) continue;
                    if (p.kind == CellKind::green) {
                        GreenContext ctx{&g, &green_};
                        green_cell(ctx, U, V, cell_.data());
                        for (int c = 0; c < nc; ++c) dst[static_cast<std::size_t>(c) * dstride] = cell_[static_cast<std::size_t>(c)];
                        continue;
                    }
                    add_to_batch(p, U + 1, V + 1, dst, dstride);
                }
            for (Pending& q : pending_)
                if (q.count > 0) run_batch(q);
        }
        if (k > 1)
            for (int i = lo; i <= hi; ++i)
                for (int c = 0; c < nc; ++c) {
                    double sum = 0;
                    for (int b = 0; b < k; ++b)
                        for (int a = 0; a < k; ++a)
                            sum += cells_[((static_cast<std::size_t>(i - lo) * k + static_cast<std::size_t>(b)) * k + static_cast<std::size_t>(a)) * nc +
                                          static_cast<std::size_t>(c)];
                    T[static_cast<std::size_t>(c) * stride + static_cast<std::size_t>(i)] = sum;
                }
        // The right half: Y_lm(−x, y, z) = ±Y_lm(x, y, z), and the mirror of texel i is texel N − 1 − i.
        for (int c = 0; c < nc; ++c) {
            double* row = T + static_cast<std::size_t>(c) * stride;
            const double sign = g.tables.mirror[static_cast<std::size_t>(c)];
            for (int i = std::max(lo, 0); i <= std::min(hi, half - 1); ++i) row[N - 1 - i] = sign * row[i];
        }
    }

private:
    struct Pending {
        int nu = 0, nv = 0, count = 0;
        Regime regime = Regime::mirrorball;
        double vc = 0;
        double uc[lanes] = {}, gap[lanes] = {};
        double* dst[lanes] = {};
        std::size_t dstride[lanes] = {};
    };

    // Cells of one cell row wait in a batch per (n_u, n_v, regime) until `lanes` of them are there.
    void add_to_batch(const CellPlan& p, long long Uc, long long Vc, double* dst, std::size_t dstride) {
        const Geometry& g = *g_;
        Regime regime = Regime::mirrorball;
        if (g.mapping == DiscMapping::angular) regime = 4 * (Uc * Uc + Vc * Vc) > g.D * g.D ? Regime::angular_rim : Regime::angular_centre;
        Pending* q = nullptr;
        for (Pending& e : pending_)
            if (e.nu == p.nu && e.nv == p.nv && e.regime == regime) q = &e;
        if (!q) {
            pending_.push_back(Pending{});
            q = &pending_.back();
            q->nu = p.nu;
            q->nv = p.nv;
            q->regime = regime;
        }
        q->vc = static_cast<double>(Vc);
        q->uc[q->count] = static_cast<double>(Uc);
        q->gap[q->count] = static_cast<double>(g.D * g.D - Uc * Uc - Vc * Vc);
        q->dst[q->count] = dst;
        q->dstride[q->count] = dstride;
        if (++q->count == lanes) run_batch(*q);
    }

    void run_batch(Pending& q) {
        const Geometry& g = *g_;
        for (int t = q.count; t < lanes; ++t) {  // idle lanes repeat a real cell
            q.uc[t] = q.uc[0];
            q.gap[t] = q.gap[0];
        }
        double* I = batch_.data();
        tensor_kernel(g.tables, q.regime, static_cast<double>(g.D), q.vc, q.nu, q.nv, q.uc, q.gap, I);
        const int nc = g.tables.ncoef;
        bool adjacent = q.count == lanes;
        for (int t = 1; t < q.count; ++t) adjacent = adjacent && q.dst[t] == q.dst[0] + t && q.dstride[t] == q.dstride[0];
        if (adjacent) {  // four neighbouring texels of the row table: one block per coefficient
            for (int c = 0; c < nc; ++c) {
                const double* from = I + static_cast<std::size_t>(c) * lanes;
                double* to = q.dst[0] + static_cast<std::size_t>(c) * q.dstride[0];
                for (int t = 0; t < lanes; ++t) to[t] = from[t];
            }
        } else {
            for (int t = 0; t < q.count; ++t)
                for (int c = 0; c < nc; ++c)
                    q.dst[t][static_cast<std::size_t>(c) * q.dstride[t]] = I[static_cast<std::size_t>(c) * lanes + static_cast<std::size_t>(t)];
        }
        q.count = 0;
    }

    const Geometry* g_;
    GreenScratch green_;
    std::vector<double> batch_, cell_, cells_;
    std::vector<Pending> pending_;
};

// ---------------------------------------------------------------------------------------------------
// The radiance side of a row: census, non-finite handling, and Σ_i T[c][i] · L(i) in a fixed order.

// acc[(c·planes + p)·4 + k] = Σ T[c][i] · plane_p[i] over i = k (mod 4), n a multiple of 4: in blocks of 64
// columns, each summed in increasing i and then added to the lane's total, so that a long row of
// near-equal terms does not drift (a 4096-wide furnace row would otherwise lose ~1e-14).
__attribute__((always_inline)) inline void accumulate_row_impl(const double* T, std::size_t stride, int ncoef, const double* const* planes,
                                                              int nplanes, int n, double* acc) {
    constexpr int block = 64;
    for (int c = 0; c < ncoef; ++c) {
        const double* f = T + static_cast<std::size_t>(c) * stride;
        for (int p = 0; p < nplanes; ++p) {
            double a[4] = {0, 0, 0, 0};
            const double* v = planes[p];
            for (int i0 = 0; i0 < n; i0 += block) {
                const int i1 = std::min(n, i0 + block);
                double b[4] = {0, 0, 0, 0};
                for (int i = i0; i < i1; i += 4)
                    for (int t = 0; t < 4; ++t) b[t] = b[t] + f[i + t] * v[i + t];
                for (int t = 0; t < 4; ++t) a[t] = a[t] + b[t];
            }
            double* o = acc + (static_cast<std::size_t>(c) * static_cast<std::size_t>(nplanes) + static_cast<std::size_t>(p)) * 4;
            for (int t = 0; t < 4; ++t) o[t] = a[t];
        }
    }
}

void accumulate_row_portable(const double* T, std::size_t stride, int ncoef, const double* const* planes, int nplanes, int n, double* acc) {
    accumulate_row_impl(T, stride, ncoef, planes, nplanes, n, acc);
}
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target("avx2"))) void accumulate_row_avx2(const double* T, std::size_t stride, int ncoef, const double* const* planes,
                                                         int nplanes, int n, double* acc) {
    accumulate_row_impl(T, stride, ncoef, planes, nplanes, n, acc);
}
#endif

void accumulate_row(const double* T, std::size_t stride, int ncoef, const double* const* planes, int nplanes, int n, double* acc) {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    if (disc_avx2.load(std::memory_order_relaxed)) return accumulate_row_avx2(T, stride, ncoef, planes, nplanes, n, acc);
#endif
    accumulate_row_portable(T, stride, ncoef, planes, nplanes, n, acc);
}

class DiscRowKernel {
public:
    explicit DiscRowKernel(const Geometry& g)
        : g_(&g), integrator_(g), stride_(static_cast<std::size_t>(g.size) + 8),
          T_(static_cast<std::size_t>(g.tables.ncoef) * stride_), planes_(3 * stride_),
          acc_(static_cast<std::size_t>(g.tables.ncoef) * 3 * 4) {}

    // out[c · 3 + ch] = Σ over the row's texels of texel · ∫_texel Y_c dω.
    TexelCensus project_row(const RowBand& band, int row, const NonFiniteOptions& nonfinite, double* out) {
        const Geometry& g = *g_;
        const int nc = g.tables.ncoef;
        std::fill(out, out + static_cast<std::size_t>(nc) * 3, 0.0);
        TexelCensus census;
        const auto [begin, end] = RowIntegrator::disc_columns(g.size, row);
        const int x0 = std::max(begin, band.first_column), x1 = std::min(end, band.end_column);
        if (x0 >= x1) return census;
        census.texels = static_cast<std::uint64_t>(x1 - x0);

        // Planes of doubles over [begin, end) padded to a multiple of 4; texels outside the data window
        // are 0. Non-finite channels are replaced (zero, clamp) or, under `error`, left in: the census
        // reports them and the caller fails.
        const float* src = band.data + static_cast<std::size_t>(row - band.first_row) * band.row_stride;
        const int n = end - begin, padded = (n + 3) / 4 * 4;
        const int channels = band.channels;
        double* pl[3] = {planes_.data(), planes_.data() + stride_, planes_.data() + 2 * stride_};
        for (int p = 0; p < channels; ++p) std::fill(pl[p], pl[p] + padded, 0.0);
        // Most rows hold finite, non-negative values only: one pass that tells, then a plain copy.
        bool plain = true;
        const std::size_t values = static_cast<std::size_t>(x1 - x0) * static_cast<std::size_t>(channels);
        const float* first = src + static_cast<std::size_t>(x0 - band.first_column) * static_cast<std::size_t>(channels);
        for (std::size_t k = 0; k < values; ++k) plain &= first[k] >= 0.0f && first[k] <= std::numeric_limits<float>::max();
        if (plain) {
            for (int ch = 0; ch < channels; ++ch)
                for (int x = x0; x < x1; ++x) pl[ch][x - begin] = first[static_cast<std::size_t>(x - x0) * static_cast<std::size_t>(channels) + static_cast<std::size_t>(ch)];
        }
        for (int x = plain ? x1 : x0; x < x1; ++x) {
            const float* t = src + static_cast<std::size_t>(x - band.first_column) * static_cast<std::size_t>(channels);
            for (int ch = 0; ch < channels; ++ch) {
                float v = t[ch];
                if (!std::isfinite(v)) {
                    if (!census.first_nonfinite) census.first_nonfinite = TexelPosition{x, row, ch};
                    ++census.nonfinite;
                    if (nonfinite.policy != NonFinitePolicy::error) v = detail::nonfinite_replacement(v, nonfinite);
                } else if (v < 0.0f) {
                    ++census.negative;
                }
                pl[ch][x - begin] = v;
            }
        }

        integrator_.integrate(row, T_.data(), stride_, begin, end);
        for (int c = 0; c < nc; ++c) std::fill(T_.data() + static_cast<std::size_t>(c) * stride_ + end, T_.data() + static_cast<std::size_t>(c) * stride_ + begin + padded, 0.0);
        std::vector<const double*> planes(pl, pl + channels);
        // T from column `begin`: T_ + begin, same stride.
        accumulate_row(T_.data() + begin, stride_, nc, planes.data(), channels, padded, acc_.data());
        for (int c = 0; c < nc; ++c)
            for (int ch = 0; ch < 3; ++ch) {
                const int p = channels == 1 ? 0 : ch;
                const double* a = acc_.data() + (static_cast<std::size_t>(c) * static_cast<std::size_t>(channels) + static_cast<std::size_t>(p)) * 4;
                out[static_cast<std::size_t>(c) * 3 + static_cast<std::size_t>(ch)] = (a[0] + a[1]) + (a[2] + a[3]);
            }
        return census;
    }

private:
    const Geometry* g_;
    RowIntegrator integrator_;
    std::size_t stride_;
    std::vector<double> T_, planes_, acc_;
};

}  // namespace

bool detail::set_portable_disc_kernel(bool portable) {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    disc_avx2 = !portable && __builtin_cpu_supports("avx2");
#else
    (void)portable;
#endif
    return disc_avx2;
}

double disc_texel_solid_angle(DiscMapping mapping, int size, int i, int j) {
    if (i < 0 || j < 0 || i >= size || j >= size) throw Error(ExitCode::internal, "disc_texel_solid_angle: texel outside the image");
    double y00 = 0;
    disc_texel_integrals(mapping, size, 0, i, j, &y00);
    return 2 * std::sqrt(pi) * y00;
}

void disc_texel_integrals(DiscMapping mapping, int size, int order, int i, int j, double* out) {
    if (i < 0 || j < 0 || i >= size || j >= size) throw Error(ExitCode::internal, "disc_texel_integrals: texel outside the image");
    // The tables of the last (size, order, mapping) asked for on this thread, so that a loop over
    // texels does not rebuild them.
    struct Cache {
        Geometry g;
        RowIntegrator integrator;
        std::size_t stride;
        std::vector<double> T;
        explicit Cache(Geometry geo)
            : g(std::move(geo)), integrator(g), stride(static_cast<std::size_t>(g.size) + 8),
              T(static_cast<std::size_t>(g.tables.ncoef) * stride) {}
    };
    thread_local std::unique_ptr<Cache> cache;
    if (!cache || cache->g.size != size || cache->g.order != order || cache->g.mapping != mapping)
        cache = std::make_unique<Cache>(make_geometry(size, order, mapping));
    cache->integrator.integrate(j, cache->T.data(), cache->stride, i, i + 1);
    for (int c = 0; c < cache->g.tables.ncoef; ++c) out[c] = cache->T[static_cast<std::size_t>(c) * cache->stride + static_cast<std::size_t>(i)];
}

// ---------------------------------------------------------------------------------------------------
// The projector: the band projector (band_projector.h, as LatLongProjector) over the disc's row kernel.

struct DiscProjector::Impl {
    Geometry geometry;
    detail::BandProjector<DiscRowKernel> band;  // after the geometry its kernels use

    Impl(int size, int order, DiscMapping mapping, int workers, NonFiniteOptions nf)
        : geometry(make_geometry(size, order, mapping)),
          band(size, size, order, workers, nf, "DiscProjector: band outside the image", [this] { return DiscRowKernel(geometry); }) {}
};

DiscProjector::DiscProjector(int size, int order, DiscMapping mapping, int workers, NonFiniteOptions nonfinite)
    : impl_(std::make_unique<Impl>(size, order, mapping, std::max(0, workers), nonfinite)) {}
DiscProjector::~DiscProjector() = default;

void DiscProjector::submit(const RowBand& band) { impl_->band.submit(band); }
void DiscProjector::wait() { impl_->band.wait(); }
void DiscProjector::project(const RowBand& band) {
    impl_->band.submit(band);
    impl_->band.wait();
}
int DiscProjector::size() const { return impl_->geometry.size; }
int DiscProjector::order() const { return impl_->geometry.order; }
DiscMapping DiscProjector::mapping() const { return impl_->geometry.mapping; }

Projection DiscProjector::result() { return impl_->band.result(CoefficientFrame::canonical); }

}  // namespace shprobe
