// Run time against error for the ways of turning an environment map into order-2 SH coefficients.
//
// Families: lat-long (W×H, W = 2H), cube (six F×F faces, F = H/2), angular probe (N×N, N = H), for
// H = 32 … 4096. Strategies (all on in-memory float RGB maps unless they read a file; one thread):
//   (a) texel-centre midpoint with the approximate Jacobian at the centre: lat-long (2π/W)(π/H) sin θ_c,
//       cube (2/F)²/(1+u²+v²)^{3/2}, probe (2/N)² π sin(π r)/r (texels whose centre lies outside the
//       disc dropped) — times Y(centre);
//   (b) the exact texel solid angle times Y(centre): lat-long (2π/W)(cos θ_j − cos θ_j+1), cube the
//       corner function atan(uv/√(1+u²+v²)), probe shprobe::disc_texel_solid_angle (the part of the
//       texel inside the disc);
//   (c) shprobe's exact per-texel integration (project_latlong, CubeProjector, DiscProjector);
//   (d) (c) on ×2 … ×64 downsamples of the full map, the downsample timed too (lat-long: texels
//       weighted by their exact solid angle, a row closed form; cube faces and probe: k×k box means,
//       as maketx makes MIP levels);
//   (e) (c) on MIP level 1 … 6 of a tiled, mip-mapped float EXR made by maketx from the full sky map,
//       read directly at that level with OpenImageIO (open, seek_subimage(0, level), read timed);
//   (f) Monte Carlo with N uniform random directions (fixed seed), nearest texel, on the full map.
//
// Scenes and references:
//   band-limited  L = Σ c_lm Y_lm (l ≤ 2, positive everywhere); the map holds EXACT TEXEL AVERAGES
//                 (1/Ω_t) ∫_t L dω, so it is what a box-filtering camera records and what an
//                 area-weighted downsample preserves; the reference is the closed form c_lm itself.
//   cap           a uniform cap (half-angle 20°, off every grid axis) sampled at texel centres (a hard
//                 edge cannot be averaged exactly per texel cheaply); the reference is its closed-form
//                 zonal expansion, rotated: L_lm = √(4π/(2l+1)) z_l Y_lm(axis),
//                 z_l = 2π √((2l+1)/4π) (P_l−1(cos α) − P_l+1(cos α))/(2l+1), z_0 = 2π Y_00 (1 − cos α).
//   sky           a procedural sky with a small, very bright sun (bench_bake's generator), sampled at
//                 texel centres at the family's full size; lower sizes are its downsamples. Reference:
//                 the exact integral of the full-size map, Σ_t L_t ∫_t Y_lm dω, summed in long double by
//                 this file's own code (lat-long: closed-form row × column factors in long double; cube
//                 and probe: Gauss–Legendre per texel, the rim texels of the probe split where the rim
//                 crosses their edges), not by the library's kernel.
// The start-up self-check runs that reference code on maps whose exact integral is a closed form (a
// hemisphere and a polar cap that are unions of texels) and exits 1 if it is off by more than
// self_check_tolerance.
//
// Error (shared with `--max-error`): max over the 4096 directions of comparison_directions() and over
// the channels of |E_est(n) − E_ref(n)| / Ē_ref, with E(n) = Σ_l Â_l Σ_m c_lm Y_lm(n) (order 2) and
// Ē_ref = Â_0 c_00 Y_00 of that channel. Also ‖c_est − c_ref‖ / ‖c_ref‖ (max over channels).
//
// Writes CSV (every measurement), markdown (a few resolutions per family) and an SVG plot.
#include <shprobe/bake.h>
#include <shprobe/compare.h>
#include <shprobe/cube.h>
#include <shprobe/disc.h>
#include <shprobe/sh.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

using shprobe::RGB;
using shprobe::SHCoefficients;
using shprobe::Vec3;
using ld = long double;
constexpr double pi = std::numbers::pi;
constexpr int ncoef = 9;

// The reference code must reproduce closed forms to this fraction of |L00| (lat-long and cube: sums of
// closed-form or 6-node Gauss–Legendre texel integrals, rounding only; probe: the rim texels' split
// Gauss–Legendre, ~1e-15).
constexpr double self_check_tolerance = 1e-12;

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// ---------------------------------------------------------------------------------------------------
// Order-2 real SH, written out (DESIGN.md's polynomials), for the bench's own strategies and references.
template <class T>
inline void basis2(T x, T y, T z, T* out) {
    const T c0 = static_cast<T>(0.28209479177387814347L), c1 = static_cast<T>(0.48860251190291992159L),
            c2 = static_cast<T>(1.09254843059207907054L), c20 = static_cast<T>(0.31539156525252000603L),
            c22 = static_cast<T>(0.54627421529603953527L);
    out[0] = c0;
    out[1] = c1 * y;
    out[2] = c1 * z;
    out[3] = c1 * x;
    out[4] = c2 * x * y;
    out[5] = c2 * y * z;
    out[6] = c20 * (3 * z * z - 1);
    out[7] = c2 * x * z;
    out[8] = c22 * (x * x - y * y);
}

constexpr double irradiance_factor[ncoef] = {pi, 2 * pi / 3, 2 * pi / 3, 2 * pi / 3, pi / 4, pi / 4, pi / 4, pi / 4, pi / 4};

struct Coef {
    std::array<std::array<double, 3>, ncoef> v{};
};

Coef from_sh(const SHCoefficients& c) {
    Coef r;
    for (int i = 0; i < ncoef; ++i)
        for (int ch = 0; ch < 3; ++ch) r.v[i][ch] = c.values[static_cast<std::size_t>(i)][static_cast<std::size_t>(ch)];
    return r;
}

struct ErrorFigures {
    double irradiance = 0;  // max_n |ΔE(n)| / Ē_ref, max over channels
    double coefficients = 0;  // ‖Δc‖ / ‖c_ref‖, max over channels
};

const std::vector<Vec3>& directions() {
    static const std::vector<Vec3> d = shprobe::comparison_directions();
    return d;
}

ErrorFigures error_of(const Coef& est, const Coef& ref) {
    ErrorFigures e;
    for (int ch = 0; ch < 3; ++ch) {
        const double mean = irradiance_factor[0] * ref.v[0][ch] * 0.28209479177387814;
        double worst = 0, d2 = 0, r2 = 0;
        for (int i = 0; i < ncoef; ++i) {
            const double d = est.v[i][ch] - ref.v[i][ch];
            d2 += d * d;
            r2 += ref.v[i][ch] * ref.v[i][ch];
        }
        for (const Vec3& n : directions()) {
            double y[ncoef];
            basis2(n.x, n.y, n.z, y);
            double de = 0;
            for (int i = 0; i < ncoef; ++i) de += irradiance_factor[i] * (est.v[i][ch] - ref.v[i][ch]) * y[i];
            worst = std::max(worst, std::abs(de));
        }
        e.irradiance = std::max(e.irradiance, worst / std::abs(mean));
        e.coefficients = std::max(e.coefficients, std::sqrt(d2 / r2));
    }
    return e;
}

// ---------------------------------------------------------------------------------------------------
// Maps. Lat-long: W×H. Cube: the six faces (+X −X +Y −Y +Z −Z) stacked as an F×6F image, each face as
// stored in the OpenGL / KTX orientation (shprobe::standard_face_frame). Probe: N×N.
enum class Family { latlong, cube, probe };
const char* family_name(Family f) { return f == Family::latlong ? "lat-long" : f == Family::cube ? "cube" : "angular probe"; }
const char* family_key(Family f) { return f == Family::latlong ? "latlong" : f == Family::cube ? "cube" : "probe"; }

struct Map {
    Family family = Family::latlong;
    int size = 0;  // H (lat-long), F (cube), N (probe)
    int width = 0, height = 0;
    std::vector<float> px;  // RGB, row-major
    float* texel(int x, int y) { return &px[(static_cast<std::size_t>(y) * width + x) * 3]; }
    const float* texel(int x, int y) const { return &px[(static_cast<std::size_t>(y) * width + x) * 3]; }
    std::size_t texels() const { return family == Family::probe ? static_cast<std::size_t>(std::llround(pi / 4 * width * height)) : px.size() / 3; }
};

Map empty_map(Family f, int size) {
    Map m;
    m.family = f;
    m.size = size;
    m.width = f == Family::latlong ? 2 * size : size;
    m.height = f == Family::cube ? 6 * size : size;
    m.px.assign(static_cast<std::size_t>(m.width) * m.height * 3, 0.0f);
    return m;
}

std::string size_label(Family f, int size) {
    if (f == Family::latlong) return std::to_string(2 * size) + "x" + std::to_string(size);
    if (f == Family::cube) return "6x" + std::to_string(size) + "^2";
    return std::to_string(size) + "^2";
}

const std::array<shprobe::Mat3, 6>& face_frames() {
    static const std::array<shprobe::Mat3, 6> f = [] {
        std::array<shprobe::Mat3, 6> r{};
        for (int i = 0; i < 6; ++i) r[static_cast<std::size_t>(i)] = shprobe::standard_face_frame(i);
        return r;
    }();
    return f;
}

inline Vec3 apply(const shprobe::Mat3& m, double x, double y, double z) {
    return {m[0][0] * x + m[0][1] * y + m[0][2] * z, m[1][0] * x + m[1][1] * y + m[1][2] * z, m[2][0] * x + m[2][1] * y + m[2][2] * z};
}

// Runs body(row) for rows [0, n) on two threads (fixed interleaving; callers write per-row results).
void parallel_rows(int n, const std::function<void(int)>& body) {
    const int workers = std::max(1u, std::min(2u, std::thread::hardware_concurrency()));
    std::vector<std::thread> t;
    for (int w = 1; w < workers; ++w)
        t.emplace_back([&, w] {
            for (int r = w; r < n; r += workers) body(r);
        });
    for (int r = 0; r < n; r += workers) body(r);
    for (auto& x : t) x.join();
}

// ---------------------------------------------------------------------------------------------------
// Exact texel integrals ∫_t Y_lm dω (l ≤ 2), this file's own code.
//
// Lat-long, canonical frame: d = (sin φ sin θ, cos θ, cos φ sin θ), dω = sin θ dθ dφ, every monomial
// separates into a φ factor and a θ factor with closed-form antiderivatives (computed in long double):
//   row (θ) primitives:   A1 = −cos θ (∫ sin θ), Ac = −cos²θ/2 (∫ cos θ sin θ), As2 = θ/2 − sin 2θ/4,
//                         As2c = sin³θ/3, As3 = −cos θ + cos³θ/3, Ac2s = −cos³θ/3.
//   column (φ) primitives: φ, sin φ, −cos φ, φ/2 + sin 2φ/4, sin²φ/2, φ/2 − sin 2φ/4.
struct LatLongFactors {
    int w, h;
    std::vector<ld> col;  // per column, 6 values: Δφ, ∫cos φ, ∫sin φ, ∫cos²φ, ∫sin φ cos φ, ∫sin²φ
    std::vector<ld> row;  // per row, 6 values: ∫sin θ, ∫cos θ sin θ, ∫sin²θ, ∫sin²θ cos θ, ∫sin³θ, ∫cos²θ sin θ
    LatLongFactors(int w_, int h_) : w(w_), h(h_), col(static_cast<std::size_t>(w_) * 6), row(static_cast<std::size_t>(h_) * 6) {
        const ld pl = std::numbers::pi_v<ld>;
        auto colp = [](ld p, ld* o) {
            o[0] = p;
            o[1] = std::sin(p);
            o[2] = -std::cos(p);
            o[3] = p / 2 + std::sin(2 * p) / 4;
            o[4] = std::sin(p) * std::sin(p) / 2;
            o[5] = p / 2 - std::sin(2 * p) / 4;
        };
        auto rowp = [](ld t, ld* o) {
            const ld c = std::cos(t), s = std::sin(t);
            o[0] = -c;
            o[1] = -c * c / 2;
            o[2] = t / 2 - std::sin(2 * t) / 4;
            o[3] = s * s * s / 3;
            o[4] = -c + c * c * c / 3;
            o[5] = -c * c * c / 3;
        };
        for (int i = 0; i < w; ++i) {
            ld a[6], b[6];
            colp(2 * pl * (static_cast<ld>(i) / w - 0.5L), a);
            colp(2 * pl * (static_cast<ld>(i + 1) / w - 0.5L), b);
            for (int k = 0; k < 6; ++k) col[static_cast<std::size_t>(i) * 6 + k] = b[k] - a[k];
        }
        for (int j = 0; j < h; ++j) {
            ld a[6], b[6];
            rowp(pl * j / h, a);
            rowp(pl * (j + 1) / h, b);
            for (int k = 0; k < 6; ++k) row[static_cast<std::size_t>(j) * 6 + k] = b[k] - a[k];
        }
    }
    // From the 6 column sums S_k = Σ_i L_i col_k(i) of one row, the 9 integrals Σ_i L_i ∫_texel Y dω.
    void combine(int j, const ld* S, ld* out) const {
        const ld* R = &row[static_cast<std::size_t>(j) * 6];
        const ld c0 = 0.28209479177387814347L, c1 = 0.48860251190291992159L, c2 = 1.09254843059207907054L, c20 = 0.31539156525252000603L,
                 c22 = 0.54627421529603953527L;
        out[0] = c0 * S[0] * R[0];
        out[1] = c1 * S[0] * R[1];                          // y = cos θ
        out[2] = c1 * S[1] * R[2];                          // z = cos φ sin θ
        out[3] = c1 * S[2] * R[2];                          // x = sin φ sin θ
        out[4] = c2 * S[2] * R[3];                          // xy
        out[5] = c2 * S[1] * R[3];                          // yz
        out[6] = c20 * (3 * S[3] * R[4] - S[0] * R[0]);     // 3z² − 1
        out[7] = c2 * S[4] * R[4];                          // xz
        out[8] = c22 * (S[5] * R[4] - S[0] * R[5]);         // x² − y²
    }
    void texel(int i, int j, ld* out) const {
        combine(j, &col[static_cast<std::size_t>(i) * 6], out);
    }
};

// Gauss–Legendre on [a, b] from the library's nodes on [−1, 1].
struct GL {
    std::vector<double> x, w;
    explicit GL(int n) {
        const shprobe::GaussLegendre g = shprobe::gauss_legendre(n);
        x = g.nodes;
        w = g.weights;
    }
};

// Cube face texel (a, b) of face f: ∫ Y dω = ∫∫ Y(R_f (u, v, 1)/ρ) / ρ³ du dv, ρ² = 1 + u² + v², by
// n×n Gauss–Legendre (the integrand is analytic on the texel; relative error ~ (2/F)^{2n} ≪ 1e-16).
void cube_texel_integrals(int f, int size, int a, int b, const GL& g, double* out) {
    const double h = 2.0 / size, u0 = -1 + h * a, v0 = -1 + h * b;
    const shprobe::Mat3& R = face_frames()[static_cast<std::size_t>(f)];
    for (int k = 0; k < ncoef; ++k) out[k] = 0;
    const std::size_t n = g.x.size();
    for (std::size_t p = 0; p < n; ++p) {
        const double u = u0 + h * (g.x[p] + 1) / 2;
        for (std::size_t q = 0; q < n; ++q) {
            const double v = v0 + h * (g.x[q] + 1) / 2;
            const double rho2 = 1 + u * u + v * v, rho = std::sqrt(rho2);
            const double wt = g.w[p] * g.w[q] * (h / 2) * (h / 2) / (rho2 * rho);
            const Vec3 d = apply(R, u / rho, v / rho, 1 / rho);
            double y[ncoef];
            basis2(d.x, d.y, d.z, y);
            for (int k = 0; k < ncoef; ++k) out[k] += wt * y[k];
        }
    }
}

inline void probe_point(double u, double v, double wt, double* out) {
    const double r = std::sqrt(u * u + v * v);
    double dens, x, y, z;
    if (r == 0) {
        dens = pi * pi;
        x = 0, y = 0, z = 1;
    } else {
        const double s = std::sin(pi * r);
        dens = pi * s / r;
        x = s * u / r, y = s * v / r, z = std::cos(pi * r);
    }
    double b[ncoef];
    basis2(x, y, z, b);
    for (int k = 0; k < ncoef; ++k) out[k] += wt * dens * b[k];
}

// Probe texel (i, j): ∫∫_{texel ∩ disc} Y(d(u, v)) π sin(π r)/r du dv. Cells inside the disc: n×n
// Gauss–Legendre (analytic integrand). Cells the rim crosses: the u-range split where the rim crosses
// the cell's top and bottom edges, and on each piece Gauss–Legendre in u of the exact clipped v-interval
// [max(v0, −√(1−u²)), min(v1, √(1−u²))], itself by Gauss–Legendre.
void probe_texel_integrals(int size, int i, int j, const GL& g, const GL& grim, double* out) {
    const double h = 2.0 / size, u0 = -1 + h * i, u1 = u0 + h, v1 = 1 - h * j, v0 = v1 - h;
    for (int k = 0; k < ncoef; ++k) out[k] = 0;
    auto sq = [](double t) { return t * t; };
    const double near = sq(std::max({0.0, u0, -u1})) + sq(std::max({0.0, v0, -v1}));
    const double far = std::max(sq(u0), sq(u1)) + std::max(sq(v0), sq(v1));
    if (near >= 1) return;
    if (far <= 1) {
        for (std::size_t p = 0; p < g.x.size(); ++p)
            for (std::size_t q = 0; q < g.x.size(); ++q)
                probe_point(u0 + h * (g.x[p] + 1) / 2, v0 + h * (g.x[q] + 1) / 2, g.w[p] * g.w[q] * h * h / 4, out);
        return;
    }
    std::vector<double> cuts = {u0, u1};
    for (double vv : {v0, v1})
        if (std::abs(vv) < 1) {
            const double s = std::sqrt(1 - vv * vv);
            for (double c : {-s, s})
                if (c > u0 && c < u1) cuts.push_back(c);
        }
    if (u0 < -1 && -1 < u1) cuts.push_back(-1);
    if (u0 < 1 && 1 < u1) cuts.push_back(1);
    std::sort(cuts.begin(), cuts.end());
    for (std::size_t c = 0; c + 1 < cuts.size(); ++c) {
        const double a = cuts[c], b = cuts[c + 1];
        // A piece ending on the rim's extreme u = ±1 has a (1 − u²)^{3/2}-like end point: substitute
        // u = ±1 ∓ (b − a) t² there, which makes the integrand smooth in t.
        const int end = b == 1 ? 1 : a == -1 ? -1 : 0;
        for (std::size_t p = 0; p < grim.x.size(); ++p) {
            const double t = (grim.x[p] + 1) / 2;
            double u, du;
            if (end == 0) u = a + (b - a) * t, du = (b - a);
            else u = end * (1 - (b - a) * t * t), du = 2 * (b - a) * t;
            if (std::abs(u) >= 1) continue;
            const double s = std::sqrt(1 - u * u), lo = std::max(v0, -s), hi = std::min(v1, s);
            if (hi <= lo) continue;
            for (std::size_t q = 0; q < grim.x.size(); ++q)
                probe_point(u, lo + (hi - lo) * (grim.x[q] + 1) / 2, grim.w[p] * grim.w[q] * du * (hi - lo) / 4, out);
        }
    }
}

int gl_nodes(int size) { return size >= 256 ? 3 : 6; }

// Σ_t L_t ∫_t Y_lm dω of a map, per-texel integrals as above, sums in long double (per row, then rows in
// order: the same for any thread count).
Coef reference_integral(const Map& m) {
    const int rows = m.family == Family::cube ? 6 * m.size : m.height;
    std::vector<std::array<ld, ncoef * 3>> per_row(static_cast<std::size_t>(rows));
    const GL g(gl_nodes(m.size)), grim(8);
    if (m.family == Family::latlong) {
        const LatLongFactors f(m.width, m.height);
        parallel_rows(rows, [&](int j) {
            ld S[3][6] = {};
            for (int i = 0; i < m.width; ++i) {
                const float* t = m.texel(i, j);
                const ld* c = &f.col[static_cast<std::size_t>(i) * 6];
                for (int ch = 0; ch < 3; ++ch)
                    for (int k = 0; k < 6; ++k) S[ch][k] += static_cast<ld>(t[ch]) * c[k];
            }
            auto& o = per_row[static_cast<std::size_t>(j)];
            for (int ch = 0; ch < 3; ++ch) {
                ld out[ncoef];
                f.combine(j, S[ch], out);
                for (int k = 0; k < ncoef; ++k) o[static_cast<std::size_t>(k * 3 + ch)] = out[k];
            }
        });
    } else {
        parallel_rows(rows, [&](int y) {
            auto& o = per_row[static_cast<std::size_t>(y)];
            o.fill(0);
            for (int x = 0; x < m.width; ++x) {
                double in[ncoef];
                if (m.family == Family::cube) cube_texel_integrals(y / m.size, m.size, x, y % m.size, g, in);
                else probe_texel_integrals(m.size, x, y, g, grim, in);
                const float* t = m.texel(x, y);
                for (int k = 0; k < ncoef; ++k)
                    for (int ch = 0; ch < 3; ++ch) o[static_cast<std::size_t>(k * 3 + ch)] += static_cast<ld>(t[ch]) * in[k];
            }
        });
    }
    std::array<ld, ncoef * 3> sum{};
    for (const auto& r : per_row)
        for (std::size_t k = 0; k < sum.size(); ++k) sum[k] += r[k];
    Coef c;
    for (int k = 0; k < ncoef; ++k)
        for (int ch = 0; ch < 3; ++ch) c.v[k][ch] = static_cast<double>(sum[static_cast<std::size_t>(k * 3 + ch)]);
    return c;
}

// ---------------------------------------------------------------------------------------------------
// Scenes.
// The closed-form coefficients of a uniform cap of half-angle alpha around unit `axis`, radiance rgb.
Coef cap_coefficients(const Vec3& axis, double alpha, const RGB& rgb) {
    const double c = std::cos(alpha);
    const double P[4] = {1, c, (3 * c * c - 1) / 2, (5 * c * c * c - 3 * c) / 2};
    double zl[3];
    zl[0] = 2 * pi * 0.28209479177387814 * (1 - c);
    for (int l = 1; l <= 2; ++l) zl[l] = 2 * pi * std::sqrt((2 * l + 1) / (4 * pi)) * (P[l - 1] - P[l + 1]) / (2 * l + 1);
    double y[ncoef];
    basis2(axis.x, axis.y, axis.z, y);
    Coef r;
    for (int i = 0; i < ncoef; ++i) {
        const int l = i == 0 ? 0 : i < 4 ? 1 : 2;
        for (int ch = 0; ch < 3; ++ch) r.v[i][ch] = std::sqrt(4 * pi / (2 * l + 1)) * zl[l] * y[i] * rgb[ch];
    }
    return r;
}

Coef band_limited_coefficients() {
    // Positive everywhere: |Σ_{l≥1} c Y| ≤ Σ|c| |Y|max < c00 Y00 for each channel.
    Coef c;
    const double v[ncoef][3] = {{3.0, 2.5, 2.0},   {0.6, 0.5, 0.7},    {-0.3, 0.2, 0.1}, {0.25, -0.4, 0.3}, {0.15, 0.1, -0.2},
                                {-0.12, 0.2, 0.1}, {0.2, -0.15, 0.25}, {0.1, 0.12, -0.1}, {-0.18, 0.1, 0.15}};
    for (int i = 0; i < ncoef; ++i)
        for (int ch = 0; ch < 3; ++ch) c.v[i][ch] = v[i][ch];
    return c;
}

const Vec3 cap_axis = shprobe::normalized({-0.55, 0.35, 0.62});
const double cap_alpha = 20 * pi / 180;
const RGB cap_rgb = {4.0, 3.0, 2.0};

RGB cap_radiance(const Vec3& d) {
    const double c = d.x * cap_axis.x + d.y * cap_axis.y + d.z * cap_axis.z;
    return c >= std::cos(cap_alpha) ? cap_rgb : RGB{0, 0, 0};
}

// bench_bake's sky: a gradient above, dark ground, a sun of half-angle acos(0.9995) ≈ 1.8° at 5000
// and a glow around it.
RGB sky_radiance(const Vec3& d) {
    const Vec3 sun = shprobe::normalized({0.4, 0.6, 0.7});
    const double c = d.x * sun.x + d.y * sun.y + d.z * sun.z;
    const double s = (c > 0.9995 ? 5000.0 : 0.0) + 3 * std::pow(std::max(0.0, c), 40);
    const double sky = d.y > 0 ? 1 - 0.6 * d.y : 0.2;
    return {0.4 * sky + s, 0.6 * sky + 0.9 * s, 1.0 * sky + 0.7 * s};
}

// Texel-centre directions.
Vec3 centre_direction(Family f, int size, int x, int y) {
    if (f == Family::latlong) return shprobe::latlong_direction((x + 0.5) / (2 * size), (y + 0.5) / size);
    if (f == Family::cube) {
        const double u = -1 + (2 * x + 1.0) / size, v = -1 + (2 * (y % size) + 1.0) / size;
        const double rho = std::sqrt(1 + u * u + v * v);
        return apply(face_frames()[static_cast<std::size_t>(y / size)], u / rho, v / rho, 1 / rho);
    }
    const double u = -1 + (2 * x + 1.0) / size, v = 1 - (2 * y + 1.0) / size;
    const double r = std::min(1.0, std::sqrt(u * u + v * v));
    if (r == 0) return {0, 0, 1};
    const double s = std::sin(pi * r);
    return {s * u / r, s * v / r, std::cos(pi * r)};
}

bool probe_texel_in_disc(int size, int x, int y) {
    const double h = 2.0 / size, u0 = -1 + h * x, u1 = u0 + h, v1 = 1 - h * y, v0 = v1 - h;
    auto sq = [](double t) { return t * t; };
    return sq(std::max({0.0, u0, -u1})) + sq(std::max({0.0, v0, -v1})) < 1;
}

Map centre_sampled(Family f, int size, RGB (*radiance)(const Vec3&)) {
    Map m = empty_map(f, size);
    parallel_rows(m.height, [&](int y) {
        for (int x = 0; x < m.width; ++x) {
            if (f == Family::probe && !probe_texel_in_disc(size, x, y)) continue;
            const RGB c = radiance(centre_direction(f, size, x, y));
            float* t = m.texel(x, y);
            for (int ch = 0; ch < 3; ++ch) t[ch] = static_cast<float>(c[static_cast<std::size_t>(ch)]);
        }
    });
    return m;
}

// Exact texel averages (1/Ω_t) Σ c_lm ∫_t Y_lm dω of a band-limited environment.
Map band_limited_map(Family f, int size, const Coef& c) {
    Map m = empty_map(f, size);
    const GL g(gl_nodes(size)), grim(8);
    std::unique_ptr<LatLongFactors> llf;
    if (f == Family::latlong) llf = std::make_unique<LatLongFactors>(m.width, m.height);
    parallel_rows(m.height, [&](int y) {
        for (int x = 0; x < m.width; ++x) {
            double in[ncoef];
            if (f == Family::latlong) {
                ld t[ncoef];
                llf->texel(x, y, t);
                for (int k = 0; k < ncoef; ++k) in[k] = static_cast<double>(t[k]);
            } else if (f == Family::cube) cube_texel_integrals(y / size, size, x, y % size, g, in);
            else probe_texel_integrals(size, x, y, g, grim, in);
            const double omega = in[0] / 0.28209479177387814;
            if (!(omega > 0)) continue;
            float* t = m.texel(x, y);
            for (int ch = 0; ch < 3; ++ch) {
                double s = 0;
                for (int k = 0; k < ncoef; ++k) s += c.v[k][ch] * in[k];
                t[ch] = static_cast<float>(s / omega);
            }
        }
    });
    return m;
}

// ---------------------------------------------------------------------------------------------------
// Downsampling by k (timed as part of strategy d). Lat-long: each fine row weighted by its exact solid
// angle (∝ cos θ_j − cos θ_j+1), so every coarse texel is the exact average of the fine ones it covers.
// Cube faces and probe: plain k×k box means (as maketx's MIP levels; the face Jacobian varies slowly,
// and texels outside the disc hold 0).
Map downsample(const Map& m, int k) {
    Map out = empty_map(m.family, m.size / k);
    std::vector<double> acc(static_cast<std::size_t>(out.width) * 3);
    std::vector<double> wrow(static_cast<std::size_t>(k));
    for (int Y = 0; Y < out.height; ++Y) {
        std::fill(acc.begin(), acc.end(), 0.0);
        double wsum = 0;
        for (int r = 0; r < k; ++r) {
            const int y = Y * k + r;
            double w = 1;
            if (m.family == Family::latlong) w = std::cos(pi * y / m.height) - std::cos(pi * (y + 1) / m.height);
            wsum += w;
            const float* row = m.texel(0, y);
            for (int X = 0; X < out.width; ++X) {
                double s0 = 0, s1 = 0, s2 = 0;
                const float* p = row + static_cast<std::size_t>(X) * k * 3;
                for (int i = 0; i < k; ++i) {
                    s0 += p[3 * i];
                    s1 += p[3 * i + 1];
                    s2 += p[3 * i + 2];
                }
                acc[3 * X] += w * s0;
                acc[3 * X + 1] += w * s1;
                acc[3 * X + 2] += w * s2;
            }
        }
        const double norm = 1.0 / (wsum * k);
        float* o = out.texel(0, Y);
        for (std::size_t i = 0; i < acc.size(); ++i) o[i] = static_cast<float>(acc[i] * norm);
    }
    return out;
}

// ---------------------------------------------------------------------------------------------------
// Strategies.
shprobe::RowBand band_of(const Map& m, int first_row, int rows) {
    shprobe::RowBand b;
    b.first_row = first_row;
    b.rows = rows;
    b.first_column = 0;
    b.end_column = m.width;
    b.channels = 3;
    b.row_stride = static_cast<std::size_t>(m.width) * 3;
    b.data = m.px.data() + static_cast<std::size_t>(first_row) * b.row_stride;
    return b;
}

// (c) the library.
Coef exact_projection(const Map& m) {
    if (m.family == Family::latlong) return from_sh(shprobe::project_latlong(m.px.data(), m.width, m.height, 2, 1));
    if (m.family == Family::cube) {
        shprobe::CubeProjector p(m.size, 2, face_frames(), shprobe::CubeGrid::cells);
        for (int f = 0; f < 6; ++f) {
            shprobe::RowBand b = band_of(m, f * m.size, m.size);
            b.first_row = 0;
            p.add_face_rows(f, b);
        }
        return from_sh(p.result().coefficients);
    }
    shprobe::DiscProjector p(m.size, 2, shprobe::DiscMapping::angular, 0);
    p.project(band_of(m, 0, m.height));
    return from_sh(p.result().coefficients);
}

// The cube corner function: the solid angle of [0, u] × [0, v] on a face.
inline double corner(double u, double v) { return std::atan2(u * v, std::sqrt(1 + u * u + v * v)); }

// The exact solid angles of the probe's texels (0 outside the disc), from one octant: the table is
// symmetric under u → −u, v → −v and u ↔ v.
std::vector<double> probe_solid_angles(int N) {
    std::vector<double> t(static_cast<std::size_t>(N) * N);
    const int half = N / 2;
    for (int j = 0; j < half; ++j)
        for (int i = j; i < half; ++i) {
            const double w = probe_texel_in_disc(N, i, j) ? shprobe::disc_texel_solid_angle(shprobe::DiscMapping::angular, N, i, j) : 0.0;
            for (auto [x, y] : {std::pair{i, j}, std::pair{j, i}})
                for (int sx : {0, 1})
                    for (int sy : {0, 1}) {
                        const int X = sx ? N - 1 - x : x, Y = sy ? N - 1 - y : y;
                        t[static_cast<std::size_t>(Y) * N + X] = w;
                    }
        }
    return t;
}

// (a) and (b): Σ_t w_t Y(centre_t) L_t, the weights built inside the timing (they depend only on the
// size) unless the probe's exact-Ω table is given (for the untimed runs of the other scenes).
Coef centre_rule(const Map& m, bool exact_weight, const std::vector<double>* probe_table = nullptr) {
    double acc[ncoef][3] = {};
    auto add = [&](const float* t, double w, double x, double y, double z) {
        double b[ncoef];
        basis2(x, y, z, b);
        for (int k = 0; k < ncoef; ++k) {
            const double wb = w * b[k];
            acc[k][0] += wb * t[0];
            acc[k][1] += wb * t[1];
            acc[k][2] += wb * t[2];
        }
    };
    if (m.family == Family::latlong) {
        const int W = m.width, H = m.height;
        std::vector<double> sp(static_cast<std::size_t>(W)), cp(static_cast<std::size_t>(W));
        for (int i = 0; i < W; ++i) {
            const double phi = 2 * pi * ((i + 0.5) / W - 0.5);
            sp[static_cast<std::size_t>(i)] = std::sin(phi);
            cp[static_cast<std::size_t>(i)] = std::cos(phi);
        }
        for (int j = 0; j < H; ++j) {
            const double th = pi * (j + 0.5) / H, st = std::sin(th), ct = std::cos(th);
            const double w = exact_weight ? (2 * pi / W) * (std::cos(pi * j / H) - std::cos(pi * (j + 1) / H)) : (2 * pi / W) * (pi / H) * st;
            for (int i = 0; i < W; ++i) add(m.texel(i, j), w, sp[static_cast<std::size_t>(i)] * st, ct, cp[static_cast<std::size_t>(i)] * st);
        }
    } else if (m.family == Family::cube) {
        const int F = m.size;
        const double h = 2.0 / F;
        std::vector<double> w(static_cast<std::size_t>(F) * F);
        if (exact_weight) {
            std::vector<double> c(static_cast<std::size_t>(F + 1) * (F + 1));
            for (int b = 0; b <= F; ++b)
                for (int a = 0; a <= F; ++a) c[static_cast<std::size_t>(b) * (F + 1) + a] = corner(-1 + h * a, -1 + h * b);
            for (int b = 0; b < F; ++b)
                for (int a = 0; a < F; ++a) {
                    const std::size_t i = static_cast<std::size_t>(b) * (F + 1) + a;
                    w[static_cast<std::size_t>(b) * F + a] = c[i + F + 2] - c[i + F + 1] - c[i + 1] + c[i];
                }
        } else {
            for (int b = 0; b < F; ++b)
                for (int a = 0; a < F; ++a) {
                    const double u = -1 + h * (a + 0.5), v = -1 + h * (b + 0.5), r2 = 1 + u * u + v * v;
                    w[static_cast<std::size_t>(b) * F + a] = h * h / (r2 * std::sqrt(r2));
                }
        }
        for (int f = 0; f < 6; ++f) {
            const shprobe::Mat3& R = face_frames()[static_cast<std::size_t>(f)];
            for (int b = 0; b < F; ++b)
                for (int a = 0; a < F; ++a) {
                    const double u = -1 + h * (a + 0.5), v = -1 + h * (b + 0.5), rho = std::sqrt(1 + u * u + v * v);
                    const Vec3 d = apply(R, u / rho, v / rho, 1 / rho);
                    add(m.texel(a, f * F + b), w[static_cast<std::size_t>(b) * F + a], d.x, d.y, d.z);
                }
        }
    } else {
        const int N = m.size;
        const double h = 2.0 / N;
        std::vector<double> own;
        const std::vector<double>& table = probe_table ? *probe_table : own;
        if (exact_weight && !probe_table) own = probe_solid_angles(N);
        for (int j = 0; j < N; ++j)
            for (int i = 0; i < N; ++i) {
                const double u = -1 + h * (i + 0.5), v = 1 - h * (j + 0.5), r = std::sqrt(u * u + v * v);
                double w;
                if (exact_weight) {
                    w = table[static_cast<std::size_t>(j) * N + i];
                    if (w == 0) continue;
                } else {
                    if (r > 1) continue;
                    w = h * h * (r == 0 ? pi * pi : pi * std::sin(pi * r) / r);
                }
                const Vec3 d = centre_direction(Family::probe, N, i, j);
                add(m.texel(i, j), w, d.x, d.y, d.z);
            }
    }
    Coef c;
    for (int k = 0; k < ncoef; ++k)
        for (int ch = 0; ch < 3; ++ch) c.v[k][ch] = acc[k][ch];
    return c;
}

// (f) Monte Carlo: (4π/N) Σ L(nearest texel of ω_s) Y(ω_s), ω_s uniform on the sphere.
Coef monte_carlo(const Map& m, long long n, unsigned seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    double acc[ncoef][3] = {};
    std::array<shprobe::Mat3, 6> inv{};
    for (int f = 0; f < 6; ++f) inv[static_cast<std::size_t>(f)] = shprobe::transpose(face_frames()[static_cast<std::size_t>(f)]);
    for (long long s = 0; s < n; ++s) {
        const double z = 1 - 2 * U(rng), phi = 2 * pi * U(rng), rxy = std::sqrt(std::max(0.0, 1 - z * z));
        const double x = rxy * std::cos(phi), y = rxy * std::sin(phi);
        const float* t;
        if (m.family == Family::latlong) {
            const double az = std::atan2(x, z), th = std::acos(std::clamp(y, -1.0, 1.0));
            const int i = std::clamp(static_cast<int>((az / (2 * pi) + 0.5) * m.width), 0, m.width - 1);
            const int j = std::clamp(static_cast<int>(th / pi * m.height), 0, m.height - 1);
            t = m.texel(i, j);
        } else if (m.family == Family::cube) {
            int best = 0;
            double bz = -2;
            for (int f = 0; f < 6; ++f) {
                const shprobe::Mat3& R = inv[static_cast<std::size_t>(f)];
                const double lz = R[2][0] * x + R[2][1] * y + R[2][2] * z;
                if (lz > bz) bz = lz, best = f;
            }
            const shprobe::Mat3& R = inv[static_cast<std::size_t>(best)];
            const double lu = (R[0][0] * x + R[0][1] * y + R[0][2] * z) / bz, lv = (R[1][0] * x + R[1][1] * y + R[1][2] * z) / bz;
            const int a = std::clamp(static_cast<int>((lu + 1) / 2 * m.size), 0, m.size - 1);
            const int b = std::clamp(static_cast<int>((lv + 1) / 2 * m.size), 0, m.size - 1);
            t = m.texel(a, best * m.size + b);
        } else {
            const double r = std::acos(std::clamp(z, -1.0, 1.0)) / pi, ph = std::atan2(y, x);
            const double u = r * std::cos(ph), v = r * std::sin(ph);
            const int i = std::clamp(static_cast<int>((u + 1) / 2 * m.size), 0, m.size - 1);
            const int j = std::clamp(static_cast<int>((1 - v) / 2 * m.size), 0, m.size - 1);
            t = m.texel(i, j);
        }
        double b[ncoef];
        basis2(x, y, z, b);
        for (int k = 0; k < ncoef; ++k)
            for (int ch = 0; ch < 3; ++ch) acc[k][ch] += b[k] * t[ch];
    }
    Coef c;
    for (int k = 0; k < ncoef; ++k)
        for (int ch = 0; ch < 3; ++ch) c.v[k][ch] = acc[k][ch] * 4 * pi / static_cast<double>(n);
    return c;
}

// ---------------------------------------------------------------------------------------------------
// (e) maketx and reading a MIP level.
void write_exr(const Map& m, const std::string& path) {
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw std::runtime_error("cannot create " + path);
    OIIO::ImageSpec spec(m.width, m.height, 3, OIIO::TypeFloat);
    spec.attribute("compression", "none");  // maketx's input only; the MIP file is maketx's (zip)
    if (!out->open(path, spec) || !out->write_image(OIIO::TypeFloat, m.px.data()) || !out->close())
        throw std::runtime_error("cannot write " + path + ": " + out->geterror());
}

Map read_level(Family f, const std::string& path, int level) {
    auto in = OIIO::ImageInput::open(path);
    if (!in || !in->seek_subimage(0, level)) throw std::runtime_error("cannot read level " + std::to_string(level) + " of " + path);
    const OIIO::ImageSpec& s = in->spec();
    Map m;
    m.family = f;
    m.width = s.width;
    m.height = s.height;
    m.size = f == Family::latlong ? s.height : f == Family::cube ? s.width : s.width;
    m.px.resize(static_cast<std::size_t>(s.width) * s.height * 3);
    if (!in->read_image(0, level, 0, 3, OIIO::TypeFloat, m.px.data())) throw std::runtime_error("cannot read " + path + ": " + in->geterror());
    in->close();
    return m;
}

// ---------------------------------------------------------------------------------------------------
// Measurements.
struct Row {
    std::string family, scene, strategy, resolution, parameter;
    std::size_t texels = 0;
    double seconds = 0;
    int runs = 0;
    ErrorFigures error;
};

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// Fewer repetitions for the large maps (each run of those takes a sizeable fraction of a second).
int runs_for(std::size_t texels, int base) {
    if (texels > 8'000'000) return 1;
    if (texels > 1'000'000) return std::max(1, std::min(base, 3));
    return base;
}

template <class F>
double timed(int runs, F&& f) {
    std::vector<double> t;
    for (int r = 0; r < runs; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        f();
        t.push_back(seconds_since(t0));
    }
    return median(t);
}

// The self-check: the reference code on maps whose exact integral is a closed form.
bool self_check() {
    bool ok = true;
    const RGB rgb = {1, 2, 3};
    auto check = [&](const char* what, const Map& m, const Coef& expected) {
        const Coef got = reference_integral(m);
        double worst = 0;
        for (int k = 0; k < ncoef; ++k)
            for (int ch = 0; ch < 3; ++ch) worst = std::max(worst, std::abs(got.v[k][ch] - expected.v[k][ch]) / std::abs(expected.v[0][ch]));
        std::fprintf(stderr, "self-check %-40s worst |Δc|/|c00| = %.2e (tolerance %.0e)\n", what, worst, self_check_tolerance);
        if (!(worst <= self_check_tolerance)) ok = false;
    };
    const Coef hemi_x = cap_coefficients({1, 0, 0}, pi / 2, rgb);
    for (Family f : {Family::latlong, Family::cube, Family::probe})
        for (int size : {16, 64, 512}) {
            Map m = empty_map(f, size);
            for (int y = 0; y < m.height; ++y)
                for (int x = 0; x < m.width; ++x) {
                    // x > 0 is a union of texels: lat-long columns right of the centre, face +X and the
                    // halves of ±Y, ±Z facing +X, the right half of the probe.
                    const Vec3 d = centre_direction(f, size, x, y);
                    if (d.x > 0 && (f != Family::probe || probe_texel_in_disc(size, x, y)))
                        for (int ch = 0; ch < 3; ++ch) m.texel(x, y)[ch] = static_cast<float>(rgb[static_cast<std::size_t>(ch)]);
                }
            check((std::string("hemisphere x > 0, ") + family_name(f) + " " + size_label(f, size)).c_str(), m, hemi_x);
        }
    // A polar cap of 45° around +Y: the top quarter of a lat-long map's rows.
    Map m = empty_map(Family::latlong, 64);
    for (int y = 0; y < 16; ++y)
        for (int x = 0; x < m.width; ++x)
            for (int ch = 0; ch < 3; ++ch) m.texel(x, y)[ch] = static_cast<float>(rgb[static_cast<std::size_t>(ch)]);
    check("cap 45 deg around +Y, lat-long 128x64", m, cap_coefficients({0, 1, 0}, pi / 4, rgb));
    return ok;
}

std::string number(double v, const char* f = "%.3g") {
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

// ---------------------------------------------------------------------------------------------------
// The SVG: one panel per (scene, family), log10 error against log10 seconds, one series per strategy.
void write_svg(const std::vector<Row>& rows, const std::string& path) {
    const std::vector<std::string> scenes = {"sky", "band-limited", "cap"};
    const std::vector<std::string> fams = {"lat-long", "cube", "angular probe"};
    const std::vector<std::pair<std::string, std::string>> series = {{"a", "#d62728"}, {"b", "#ff7f0e"}, {"c", "#2ca02c"},
                                                                     {"d", "#1f77b4"}, {"e", "#9467bd"}, {"f", "#7f7f7f"}};
    const std::map<std::string, std::string> names = {{"a", "(a) centre, sin θ / Jacobian"}, {"b", "(b) centre, exact Ω"},
                                                      {"c", "(c) shprobe exact"},           {"d", "(d) (c) on downsample ×2…×64"},
                                                      {"e", "(e) (c) on MIP level 1…6"},    {"f", "(f) Monte Carlo 1e3…1e7"}};
    const double pw = 330, ph = 250, ml = 60, mt = 40, gap = 30;
    const double W = ml + 3 * (pw + gap) + 20, H = mt + 3 * (ph + gap + 20) + 60;
    double tmin = 1e9, tmax = -1e9, emin = 1e9, emax = -1e9;
    for (const Row& r : rows) {
        tmin = std::min(tmin, std::log10(r.seconds));
        tmax = std::max(tmax, std::log10(r.seconds));
        const double e = std::log10(std::max(r.error.irradiance, 1e-16));
        emin = std::min(emin, e);
        emax = std::max(emax, e);
    }
    tmin = std::floor(tmin), tmax = std::ceil(tmax), emin = std::floor(emin), emax = std::ceil(emax);
    std::ofstream o(path);
    o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
    o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    o << "<text x=\"" << ml << "\" y=\"20\" font-size=\"14\">shprobe bench_strategies: worst-direction irradiance error / mean "
         "irradiance against run time (log–log, one thread)</text>\n";
    for (std::size_t si = 0; si < scenes.size(); ++si)
        for (std::size_t fi = 0; fi < fams.size(); ++fi) {
            const double x0 = ml + fi * (pw + gap), y0 = mt + si * (ph + gap + 20);
            auto X = [&](double s) { return x0 + (std::log10(s) - tmin) / (tmax - tmin) * pw; };
            auto Y = [&](double e) { return y0 + (emax - std::log10(std::max(e, 1e-16))) / (emax - emin) * ph; };
            o << "<rect x=\"" << x0 << "\" y=\"" << y0 << "\" width=\"" << pw << "\" height=\"" << ph << "\" fill=\"none\" stroke=\"#444\"/>\n";
            o << "<text x=\"" << x0 + 4 << "\" y=\"" << y0 - 4 << "\" font-size=\"12\">" << scenes[si] << " — " << fams[fi] << "</text>\n";
            for (double t = tmin; t <= tmax; t += 1) {
                const double x = X(std::pow(10, t));
                o << "<line x1=\"" << x << "\" y1=\"" << y0 << "\" x2=\"" << x << "\" y2=\"" << y0 + ph << "\" stroke=\"#ddd\"/>\n";
                o << "<text x=\"" << x << "\" y=\"" << y0 + ph + 12 << "\" text-anchor=\"middle\">1e" << static_cast<int>(t) << "</text>\n";
            }
            for (double e = emin; e <= emax; e += 2) {
                const double y = Y(std::pow(10, e));
                o << "<line x1=\"" << x0 << "\" y1=\"" << y << "\" x2=\"" << x0 + pw << "\" y2=\"" << y << "\" stroke=\"#ddd\"/>\n";
                o << "<text x=\"" << x0 - 3 << "\" y=\"" << y + 4 << "\" text-anchor=\"end\">1e" << static_cast<int>(e) << "</text>\n";
            }
            if (fi == 0)
                o << "<text transform=\"translate(14," << y0 + ph / 2 << ") rotate(-90)\" text-anchor=\"middle\">max error / mean irradiance</text>\n";
            if (si == scenes.size() - 1) o << "<text x=\"" << x0 + pw / 2 << "\" y=\"" << y0 + ph + 26 << "\" text-anchor=\"middle\">run time (s)</text>\n";
            for (const auto& [key, colour] : series) {
                std::vector<std::pair<double, double>> pts;
                for (const Row& r : rows)
                    if (r.scene == scenes[si] && r.family == fams[fi] && r.strategy == key) pts.emplace_back(r.seconds, r.error.irradiance);
                if (pts.empty()) continue;
                std::sort(pts.begin(), pts.end());
                o << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"1.5\" points=\"";
                for (auto& [s, e] : pts) o << X(s) << ',' << Y(e) << ' ';
                o << "\"/>\n";
                for (auto& [s, e] : pts) o << "<circle cx=\"" << X(s) << "\" cy=\"" << Y(e) << "\" r=\"2.5\" fill=\"" << colour << "\"/>\n";
            }
        }
    double lx = ml, ly = H - 30;
    for (const auto& [key, colour] : series) {
        o << "<rect x=\"" << lx << "\" y=\"" << ly - 9 << "\" width=\"12\" height=\"10\" fill=\"" << colour << "\"/>\n";
        o << "<text x=\"" << lx + 16 << "\" y=\"" << ly << "\">" << names.at(key) << "</text>\n";
        lx += 175;
    }
    o << "</svg>\n";
}

}  // namespace

int main(int argc, char** argv) {
    std::string dir = "bench-maps", out_dir = "bench/results";
    int max_h = 4096, runs = 5;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--dir" && i + 1 < argc) dir = argv[++i];
        else if (a == "--out" && i + 1 < argc) out_dir = argv[++i];
        else if (a == "--max-height" && i + 1 < argc) max_h = std::atoi(argv[++i]);
        else if (a == "--runs" && i + 1 < argc) runs = std::atoi(argv[++i]);
        else if (a == "--self-check") return self_check() ? 0 : 1;
        else {
            std::fprintf(stderr, "usage: bench_strategies [--dir MAPS] [--out DIR] [--max-height H] [--runs N] [--self-check]\n");
            return 2;
        }
    }
    if (max_h < 256 || (max_h & (max_h - 1)) != 0) {
        std::fprintf(stderr, "bench_strategies: --max-height must be a power of two >= 256\n");
        return 2;
    }
    const auto start = std::chrono::steady_clock::now();
    if (!self_check()) {
        std::fprintf(stderr, "bench_strategies: the reference code does not reproduce the closed forms\n");
        return 1;
    }
    std::filesystem::create_directories(dir);
    std::filesystem::create_directories(out_dir);
    const Coef band = band_limited_coefficients();
    const Coef cap = cap_coefficients(cap_axis, cap_alpha, cap_rgb);
    std::vector<Row> rows;
    const std::vector<std::string> scene_names = {"sky", "band-limited", "cap"};

    for (Family fam : {Family::latlong, Family::cube, Family::probe}) {
        // Family sizes: H for lat-long and probe, H/2 for cube faces.
        const int full = fam == Family::cube ? max_h / 2 : max_h, smallest = fam == Family::cube ? 16 : 32;
        std::vector<int> sizes;
        for (int s = smallest; s <= full; s *= 2) sizes.push_back(s);

        // The sky at full size and its exact extended-precision integral.
        auto t0 = std::chrono::steady_clock::now();
        const Map sky_full = centre_sampled(fam, full, sky_radiance);
        const Coef sky_ref = reference_integral(sky_full);
        std::fprintf(stderr, "%s: sky %s generated and its long-double reference in %.1f s\n", family_name(fam), size_label(fam, full).c_str(),
                     seconds_since(t0));

        // Maps per scene and size. Closed-form scenes: made at each size; sky: downsamples of the full map.
        for (int size : sizes) {
            std::vector<double> probe_table;
            for (const std::string& scene : scene_names) {
                Map m;
                if (scene == "sky") m = size == full ? sky_full : downsample(sky_full, full / size);
                else if (scene == "band-limited") m = band_limited_map(fam, size, band);
                else m = centre_sampled(fam, size, cap_radiance);
                const Coef& ref = scene == "sky" ? sky_ref : scene == "band-limited" ? band : cap;
                const bool time_it = scene == "sky";
                const int n = runs_for(m.texels(), runs);
                // Runs one strategy (timed over `nr` runs on the sky; once on the closed-form
                // scenes), measures its error against the scene's reference and records the row.
                auto measure = [&](Row r, int nr, const std::function<Coef()>& f) {
                    Coef c;
                    if (time_it) {
                        r.seconds = timed(nr, [&] { c = f(); });
                        r.runs = nr;
                    } else
                        c = f();
                    r.error = error_of(c, ref);
                    rows.push_back(r);
                };
                struct S {
                    const char* key;
                    std::function<Coef()> f;
                };
                if (fam == Family::probe && time_it) probe_table = probe_solid_angles(size);
                const S strategies[] = {{"a", [&] { return centre_rule(m, false); }},
                                        {"b", [&] { return time_it ? centre_rule(m, true) : centre_rule(m, true, &probe_table); }},
                                        {"c", [&] { return exact_projection(m); }}};
                for (const S& s : strategies) {
                    // The probe's exact-Ω table is expensive to build; time it on fewer runs.
                    const int nr = (fam == Family::probe && std::string(s.key) == "b") ? std::min(n, 3) : n;
                    measure(Row{family_name(fam), scene, s.key, size_label(fam, size), "", m.texels(), 0, 0, {}}, nr, s.f);
                }
                // (d) and (f) on the full map only.
                if (size == full) {
                    for (int k = 2; k <= 64; k *= 2)
                        measure(Row{family_name(fam), scene, "d", size_label(fam, size / k), "x" + std::to_string(k), m.texels() / (k * k), 0, 0, {}},
                                n, [&] { return exact_projection(downsample(m, k)); });
                    // Monte Carlo's error hardly depends on the scene's resolution; N = 1e7 on the sky only.
                    for (long long ns = 1000; ns <= (time_it ? 10'000'000 : 1'000'000); ns *= 10)
                        measure(Row{family_name(fam), scene, "f", size_label(fam, size), "N=" + number(static_cast<double>(ns), "%.0e"), m.texels(), 0, 0, {}},
                                ns >= 1'000'000 ? 1 : 3, [&] { return monte_carlo(m, ns, 12345); });
                }
            }
            std::fprintf(stderr, "%s: %s done (%.0f s so far)\n", family_name(fam), size_label(fam, size).c_str(), seconds_since(start));
        }

        // (e) maketx on the full sky, then (c) on each MIP level read directly.
        t0 = std::chrono::steady_clock::now();
        // v1: the generator's version; change it with sky_radiance or centre_sampled.
        const std::string stem = dir + "/strategies_sky_v1_" + family_key(fam) + "_" + std::to_string(full);
        const std::string src = stem + ".exr", tx = stem + ".tx.exr";
        if (!std::filesystem::exists(tx)) {
            write_exr(sky_full, src);
            const std::string cmd = "maketx --filter box -d float --tile 64 64 -o '" + tx + "' '" + src + "' >/dev/null";
            if (std::system(cmd.c_str()) != 0) {
                std::fprintf(stderr, "bench_strategies: %s failed\n", cmd.c_str());
                return 1;
            }
            std::filesystem::remove(src);
        }
        std::fprintf(stderr, "%s: maketx file ready in %.1f s\n", family_name(fam), seconds_since(t0));
        for (int level = 1; level <= 6; ++level) {
            const std::size_t texels = sky_full.texels() >> (2 * level);
            const int n = runs_for(texels, runs);
            Coef c;
            Row r{family_name(fam), "sky", "e", size_label(fam, full >> level), "level " + std::to_string(level), texels, 0, 0, {}};
            r.seconds = timed(n, [&] { c = exact_projection(read_level(fam, tx, level)); });
            r.runs = n;
            r.error = error_of(c, sky_ref);
            rows.push_back(r);
        }
    }

    // CSV: everything.
    {
        std::ofstream csv(out_dir + "/strategies.csv");
        csv << "family,scene,strategy,resolution,parameter,texels,seconds,runs,irradiance_error,coefficient_error\n";
        for (const Row& r : rows)
            csv << '"' << r.family << "\"," << r.scene << ',' << r.strategy << ',' << r.resolution << ',' << r.parameter << ',' << r.texels << ','
                << (r.runs ? number(r.seconds, "%.6g") : "") << ',' << r.runs << ',' << number(r.error.irradiance, "%.4e") << ','
                << number(r.error.coefficients, "%.4e") << '\n';
    }
    write_svg([&] {
        std::vector<Row> timed_rows;
        // Times are measured on the sky; the other scenes' points take the sky's time of the same run.
        std::map<std::string, double> t;
        for (const Row& r : rows)
            if (r.runs) t[r.family + r.strategy + r.resolution + r.parameter] = r.seconds;
        for (Row r : rows) {
            auto it = t.find(r.family + r.strategy + r.resolution + r.parameter);
            if (it == t.end()) continue;
            r.seconds = it->second;
            timed_rows.push_back(r);
        }
        return timed_rows;
    }(), out_dir + "/strategies.svg");

    // Markdown: per family, a few resolutions; errors of the three scenes side by side.
    std::ostringstream md;
    md << "# Run time against error (bench_strategies)\n\n";
    md << "Error: max over 4096 Fibonacci directions and the channels of |E_est − E_ref| / mean E_ref (order 2). "
          "Time: median, one thread, measured on the sky map (the other scenes cost the same). Full grid: strategies.csv.\n";
    for (Family fam : {Family::latlong, Family::cube, Family::probe}) {
        md << "\n## " << family_name(fam) << "\n\n| strategy | resolution | parameter | time (s) | error sky | error band-limited | error cap |\n|---|---|---|---|---|---|---|\n";
        const int full = fam == Family::cube ? max_h / 2 : max_h;
        std::vector<std::string> shown;
        for (int s : {full / 32, full / 8, full / 2, full}) shown.push_back(size_label(fam, s));
        auto err = [&](const Row& key, const std::string& scene) {
            for (const Row& r : rows)
                if (r.family == key.family && r.strategy == key.strategy && r.resolution == key.resolution && r.parameter == key.parameter && r.scene == scene)
                    return number(r.error.irradiance, "%.2e");
            return std::string("—");
        };
        for (const Row& r : rows) {
            if (r.family != family_name(fam) || r.scene != "sky") continue;
            const bool keep = ((r.strategy == "a" || r.strategy == "b" || r.strategy == "c") && std::find(shown.begin(), shown.end(), r.resolution) != shown.end()) ||
                              (r.strategy == "d" && (r.parameter == "x4" || r.parameter == "x16" || r.parameter == "x64")) ||
                              (r.strategy == "e" && (r.parameter == "level 2" || r.parameter == "level 4" || r.parameter == "level 6")) ||
                              (r.strategy == "f" && (r.parameter == "N=1e+05" || r.parameter == "N=1e+06" || r.parameter == "N=1e+07"));
            if (!keep) continue;
            md << "| (" << r.strategy << ") | " << r.resolution << " | " << r.parameter << " | " << number(r.seconds, "%.4f") << " | " << err(r, "sky") << " | "
               << err(r, "band-limited") << " | " << err(r, "cap") << " |\n";
        }
    }
    md << "\nTotal run time of bench_strategies: " << number(seconds_since(start), "%.0f") << " s.\n";
    std::ofstream(out_dir + "/strategies.md") << md.str();
    std::fputs(md.str().c_str(), stdout);
    return 0;
}
