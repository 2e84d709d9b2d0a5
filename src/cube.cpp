#include <shprobe/cube.h>

#include <shprobe/error.h>

#include "row_pool.h"
#include "testing.h"
#include "texel_sums.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <numbers>
#include <span>
#include <utility>

#ifdef __linux__
#include <sys/mman.h>
#endif

namespace shprobe {

const std::array<const char*, 6> cube_face_names = {"+X", "-X", "+Y", "-Y", "+Z", "-Z"};

namespace {

std::atomic<std::size_t> geometry_table_limit{cube_geometry_table_bytes};

Mat3 from_columns(const Vec3& eu, const Vec3& ev, const Vec3& en) {
    return Mat3{{{eu.x, ev.x, en.x}, {eu.y, ev.y, en.y}, {eu.z, ev.z, en.z}}};
}

double corner_solid_angle(double u, double v) { return std::atan(u * v / std::sqrt(1 + u * u + v * v)); }

}  // namespace

Mat3 standard_face_frame(int face) {
    // OpenGL / KTX: +X (sc, tc) = (−z, −y); −X (z, −y); +Y (x, z); −Y (x, −z); +Z (x, −y); −Z (−x, −y),
    // with u = sc to the right and v = tc down the rows.
    switch (face) {
        case 0: return from_columns({0, 0, -1}, {0, -1, 0}, {1, 0, 0});
        case 1: return from_columns({0, 0, 1}, {0, -1, 0}, {-1, 0, 0});
        case 2: return from_columns({1, 0, 0}, {0, 0, 1}, {0, 1, 0});
        case 3: return from_columns({1, 0, 0}, {0, 0, -1}, {0, -1, 0});
        case 4: return from_columns({1, 0, 0}, {0, -1, 0}, {0, 0, 1});
        case 5: return from_columns({-1, 0, 0}, {0, -1, 0}, {0, 0, -1});
    }
    throw Error(ExitCode::internal, "standard_face_frame: no such face");
}

Mat3 transformed_face_frame(const Mat3& standard, int rotate_cw, bool flip_x, bool flip_y) {
    // Stored = flip(rotate(standard)); R_stored = R_standard · S with S: stored (u, v) → standard (u, v).
    // Turning an image 90° clockwise takes standard (u, v) to stored (−v, u) (v grows downward).
    Mat3 s{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    const Mat3 flip{{{flip_x ? -1.0 : 1.0, 0, 0}, {0, flip_y ? -1.0 : 1.0, 0}, {0, 0, 1}}};
    Mat3 unrotate{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    switch (((rotate_cw % 360) + 360) % 360) {
        case 0: break;
        case 90: unrotate = Mat3{{{0, 1, 0}, {-1, 0, 0}, {0, 0, 1}}}; break;
        case 180: unrotate = Mat3{{{-1, 0, 0}, {0, -1, 0}, {0, 0, 1}}}; break;
        case 270: unrotate = Mat3{{{0, -1, 0}, {1, 0, 0}, {0, 0, 1}}}; break;
        default: throw Error(ExitCode::usage, "face rotation must be 0, 90, 180 or 270 degrees");
    }
    s = unrotate * flip;
    return standard * s;
}

std::vector<double> cube_grid_lines(int size, CubeGrid grid) {
    std::vector<double> u(static_cast<std::size_t>(size) + 1);
    for (int i = 0; i <= size; ++i) {
        if (grid == CubeGrid::cells || size == 1 || i == 0 || i == size)
            u[static_cast<std::size_t>(i)] = grid == CubeGrid::cells ? static_cast<double>(2 * i - size) / size : (i == 0 ? -1.0 : 1.0);
        else
            u[static_cast<std::size_t>(i)] = static_cast<double>(2 * i - 1 - (size - 1)) / (size - 1);
    }
    return u;
}

Vec3 cube_texel_direction(const Mat3& frame, int size, CubeGrid grid, double a, double b) {
    auto centre = [&](double t) {
        if (grid == CubeGrid::cells) return -1 + (2 * t + 1) / size;
        return size == 1 ? 0.0 : -1 + 2 * t / (size - 1);
    };
    return normalized(frame * Vec3{centre(a), centre(b), 1.0});
}

double cube_texel_solid_angle(int size, CubeGrid grid, int a, int b) {
    const std::vector<double> u = cube_grid_lines(size, grid);
    const double u0 = u[static_cast<std::size_t>(a)], u1 = u[static_cast<std::size_t>(a) + 1];
    const double v0 = u[static_cast<std::size_t>(b)], v1 = u[static_cast<std::size_t>(b) + 1];
    return corner_solid_angle(u1, v1) - corner_solid_angle(u0, v1) - corner_solid_angle(u1, v0) + corner_solid_angle(u0, v0);
}

// --- the projector ---
//
// A face is cut into fixed column segments of vertices (the partition depends on the face size
// alone). One task projects the rows of one face that a submission brings, over one segment: it
// converts its texels to planar doubles, forms the mixed differences w of its vertices, adds
// w·(α, sin kα, cos kα) to the moments of its own vertical lines (each line's sum in row order,
// whoever runs the task), and leaves per vertex row its share of the horizontal moments and of the
// l = 0 sum, each summed over four lanes in a fixed order. Then, on the same threads, a task per vertex
// row adds the segments' shares in segment order (and one per vertical line of a completing face
// gathers its moments), and a task per coefficient contracts the rows with their horizontal lines,
// adding the results to the face's compensated sums in row order, then the vertical lines in line
// order when the face is complete. No value depends on the thread that computed it, on the band heights,
// or on the instruction set: the same bits for any of them.

namespace {

constexpr int lanes = 4;

// Four vertices as one GCC vector: element-wise IEEE arithmetic (the build has no fused multiply-add),
// whichever instructions carry it, so the AVX2 kernel and the portable one give the same bits.
typedef double v4d __attribute__((vector_size(lanes * sizeof(double))));
typedef double v4d_unaligned __attribute__((vector_size(lanes * sizeof(double)), aligned(alignof(double))));

// Macros, not functions: a vector argument or result of a function built for the portable target
// would have another ABI than in the AVX2 kernel.
#define SHPROBE_LOAD4(p) (*reinterpret_cast<const v4d_unaligned*>(p))
#define SHPROBE_STORE4(p, v) (*reinterpret_cast<v4d_unaligned*>(p) = (v))
#define SHPROBE_LANE_SUM(v) (((v)[0] + (v)[1]) + ((v)[2] + (v)[3]))

// Lane-wise square root, correctly rounded: SSE2's (part of every x86-64) on each half, which does
// not go through errno as std::sqrt does.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
typedef double v2d __attribute__((vector_size(2 * sizeof(double))));
#define SHPROBE_SQRT4(x, out)                                                                   \
    do {                                                                                        \
        const v2d lo_ = __builtin_ia32_sqrtpd(v2d{(x)[0], (x)[1]}), hi_ = __builtin_ia32_sqrtpd(v2d{(x)[2], (x)[3]}); \
        (out) = v4d{lo_[0], lo_[1], hi_[0], hi_[1]};                                            \
    } while (false)
#else
#define SHPROBE_SQRT4(x, out) ((out) = v4d{std::sqrt((x)[0]), std::sqrt((x)[1]), std::sqrt((x)[2]), std::sqrt((x)[3])})
#endif

typedef long long v4l __attribute__((vector_size(lanes * sizeof(long long))));

// One vertex row over one segment: vertices a … a + 4·vectors − 1 (those past the face have w = 0).
// The geometry comes either from arrays indexed i − a (forward), or from the quadrant tables read
// backwards (mirrored: element −k of the array is vertex a + k, texel a + k for ω), times a sign.
struct VertexRow {
    int vectors = 0;
    int last_lanes = lanes;                         // vertices of the last vector that are the segment's
    int order = 0;
    int nmom = 0;                                   // moments per channel (0 at order 0)
    const double* cur[3];                           // texel row j: index p holds texel a − 1 + p
    const double* prev[3];                          // texel row j − 1, likewise
    const double* alpha = nullptr;                  // α, β and 1/√(1 + u² + v²) of the vertices
    const double* beta = nullptr;
    const double* inv_r = nullptr;
    const double* omega = nullptr;                  // texel row j − 1's solid angles (null: no such row)
    double alpha_sign = 1, beta_sign = 1;
    const double* u = nullptr;                      // grid line u_i and √(1 + u_i²), index i − a
    const double* nu = nullptr;
    double v = 0, nv = 0;                           // line j: v, √(1 + v²)
    // The vertical moments, four lines side by side: moment m of channel c of line i at
    // [((i − a)/4 · 3 nmom + c · nmom + m) · 4 + (i − a) mod 4].
    double* moments = nullptr;
    double* out = nullptr;                          // 3·nmom horizontal moments, then 3 l = 0 sums
};

// KC > 0: the order, fixed at compile time (the moments stay in registers); 0: row.order. M: the
// geometry is read mirrored.
template <int KC, bool M>
__attribute__((always_inline)) inline void vertex_row_body(const VertexRow& row) {
    const int order = KC > 0 ? KC : row.order;
    const int nm = KC > 0 ? 2 * KC - 1 : row.nmom;
    constexpr int cap = KC > 0 ? 2 * KC - 1 : 2 * max_order - 1;
    v4d h[3][cap];
    for (int c = 0; c < 3; ++c)
        for (int m = 0; m < nm; ++m) h[c][m] = v4d{};
    v4d l0[3] = {};
    // Locals: the compiler cannot know that the stores to the moments leave `row` alone.
    const double* const cur[3] = {row.cur[0], row.cur[1], row.cur[2]};
    const double* const prev[3] = {row.prev[0], row.prev[1], row.prev[2]};
    const double* const alpha = row.alpha;
    const double* const beta = row.beta;
    const double* const inv_r = row.inv_r;
    const double* const omega = row.omega;
    const double alpha_sign = row.alpha_sign, beta_sign = row.beta_sign;
    const double* const lu = row.u;
    const double* const lnu = row.nu;
    double* const moments = row.moments;
    const double v = row.v, nv = row.nv;
    const int vectors = row.vectors;
    const v4l last_mask = v4l{0, 1, 2, 3} < row.last_lanes;  // w = 0 on the lanes past the segment
    // Four consecutive vertices (texels) from o on (a macro: see SHPROBE_LOAD4).
#define SHPROBE_GEOMETRY(p, o) (M ? __builtin_shufflevector(SHPROBE_LOAD4((p) - (o) - (lanes - 1)), SHPROBE_LOAD4((p) - (o) - (lanes - 1)), 3, 2, 1, 0) : SHPROBE_LOAD4((p) + (o)))
    for (int q = 0; q < vectors; ++q) {
        const int o = q * lanes;
        v4d w[3], above[3];
        for (int c = 0; c < 3; ++c) {
            above[c] = SHPROBE_LOAD4(prev[c] + o + 1);
            w[c] = (SHPROBE_LOAD4(cur[c] + o + 1) - above[c]) - (SHPROBE_LOAD4(cur[c] + o) - SHPROBE_LOAD4(prev[c] + o));
        }
        if (q == vectors - 1)
            for (int c = 0; c < 3; ++c) w[c] = reinterpret_cast<v4d>(reinterpret_cast<v4l>(w[c]) & last_mask);
        if (nm > 0) {
            // Moment m of the vertical lines += w·g_α, of the horizontal ones += w·g_β, as the angles'
            // terms come from the recurrence: no term is kept past its use.
#define SHPROBE_UPDATE(m, g_alpha, g_beta)                                                          \
    do {                                                                                        \
        const v4d ga_ = (g_alpha), gb_ = (g_beta);                                              \
        for (int c = 0; c < 3; ++c) {                                                           \
            double* p = moments + (static_cast<std::size_t>(q) * 3 * nm + static_cast<std::size_t>(c) * nm + static_cast<std::size_t>(m)) * lanes; \
            SHPROBE_STORE4(p, SHPROBE_LOAD4(p) + w[c] * ga_);                                   \
            h[c][m] += w[c] * gb_;                                                              \
        }                                                                                       \
    } while (false)
            SHPROBE_UPDATE(0, SHPROBE_GEOMETRY(alpha, o) * alpha_sign, SHPROBE_GEOMETRY(beta, o) * beta_sign);
            if (order > 1) {
                const v4d u = SHPROBE_LOAD4(lu + o), ir = SHPROBE_GEOMETRY(inv_r, o);
                const v4d ca = SHPROBE_LOAD4(lnu + o) * ir, sa = v * ir, cb = nv * ir, sb = u * ir;
                // [α, sin kα (k < order), cos kα] by the angle-addition recurrence; β likewise.
                v4d ck = ca, sk = sa, dk = cb, ek = sb;
                for (int k = 1; k < order; ++k) {
                    SHPROBE_UPDATE(k, sk, ek);
                    SHPROBE_UPDATE(order - 1 + k, ck, dk);
                    const v4d nc = ck * ca - sk * sa;
                    sk = sk * ca + ck * sa;
                    ck = nc;
                    const v4d nd = dk * cb - ek * sb;
                    ek = ek * cb + dk * sb;
                    dk = nd;
                }
            }
#undef SHPROBE_UPDATE
        }
        if (omega) {  // l = 0: texel row j − 1, between vertex rows j − 1 and j
            const v4d om = SHPROBE_GEOMETRY(omega, o);
            for (int c = 0; c < 3; ++c) l0[c] += om * above[c];
        }
    }
    for (int c = 0; c < 3; ++c)
        for (int m = 0; m < nm; ++m) row.out[c * nm + m] = SHPROBE_LANE_SUM(h[c][m]);
    for (int c = 0; c < 3; ++c) row.out[3 * nm + c] = SHPROBE_LANE_SUM(l0[c]);
}

typedef float v4f __attribute__((vector_size(lanes * sizeof(float))));
typedef float v4f_unaligned __attribute__((vector_size(lanes * sizeof(float)), aligned(alignof(float))));

// Texels [0, n) of a row (1 or 3 channels of float) into three planes of doubles (a grey value into
// all three). Returns false when a value is negative or not finite: the caller then looks at the
// texels one by one.
__attribute__((always_inline)) inline bool deinterleave_body(const float* src, int n, int channels, double* r, double* g, double* b) {
    v4d zero = {};  // Σ v·0: stays 0 unless a value is infinite or NaN
    v4l negative = {};
    int i = 0;
    if (channels == 3) {
        for (; i + lanes <= n; i += lanes) {
            // x = r0 g0 b0 r1 | y = g1 b1 r2 g2 | z = b2 r3 g3 b3
            const v4d x = __builtin_convertvector(static_cast<v4f>(*reinterpret_cast<const v4f_unaligned*>(src + 3 * i)), v4d);
            const v4d y = __builtin_convertvector(static_cast<v4f>(*reinterpret_cast<const v4f_unaligned*>(src + 3 * i + 4)), v4d);
            const v4d z = __builtin_convertvector(static_cast<v4f>(*reinterpret_cast<const v4f_unaligned*>(src + 3 * i + 8)), v4d);
            const v4d vr = __builtin_shufflevector(__builtin_shufflevector(x, y, 0, 3, 6, 6), z, 0, 1, 2, 5);
            const v4d vg = __builtin_shufflevector(__builtin_shufflevector(x, y, 1, 4, 7, 7), z, 0, 1, 2, 6);
            const v4d vb = __builtin_shufflevector(__builtin_shufflevector(x, y, 2, 5, 5, 5), z, 0, 1, 4, 7);
            SHPROBE_STORE4(r + i, vr);
            SHPROBE_STORE4(g + i, vg);
            SHPROBE_STORE4(b + i, vb);
            zero += (vr * 0.0 + vg * 0.0) + vb * 0.0;
            negative |= (vr < 0.0) | (vg < 0.0) | (vb < 0.0);
        }
    } else {
        for (; i + lanes <= n; i += lanes) {
            const v4d v = __builtin_convertvector(static_cast<v4f>(*reinterpret_cast<const v4f_unaligned*>(src + i)), v4d);
            SHPROBE_STORE4(r + i, v);
            SHPROBE_STORE4(g + i, v);
            SHPROBE_STORE4(b + i, v);
            zero += v * 0.0;
            negative |= v < 0.0;
        }
    }
    bool plain = true;
    for (int k = 0; k < lanes; ++k) plain = plain && zero[k] == 0.0 && negative[k] == 0;
    for (; i < n; ++i)
        for (int c = 0; c < channels; ++c) {
            const float v = src[static_cast<std::size_t>(i) * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c)];
            plain = plain && std::fabs(v) <= FLT_MAX && !(v < 0.0f);
            if (channels == 1)
                r[i] = g[i] = b[i] = v;
            else
                (c == 0 ? r : c == 1 ? g : b)[i] = v;
        }
    return plain;
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
template <int KC, bool M>
__attribute__((target("avx2"))) void vertex_row_avx2(const VertexRow& row) {
    vertex_row_body<KC, M>(row);
}
__attribute__((target("avx2"))) bool deinterleave_avx2(const float* src, int n, int channels, double* r, double* g, double* b) {
    return deinterleave_body(src, n, channels, r, g, b);
}
std::atomic<bool> cube_avx2{__builtin_cpu_supports("avx2") != 0};
#else
std::atomic<bool> cube_avx2{false};
#endif
template <int KC, bool M>
void vertex_row_portable(const VertexRow& row) {
    vertex_row_body<KC, M>(row);
}
bool deinterleave_portable(const float* src, int n, int channels, double* r, double* g, double* b) {
    return deinterleave_body(src, n, channels, r, g, b);
}

bool deinterleave(const float* src, int n, int channels, double* r, double* g, double* b) {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    if (cube_avx2.load(std::memory_order_relaxed)) return deinterleave_avx2(src, n, channels, r, g, b);
#endif
    return deinterleave_portable(src, n, channels, r, g, b);
}

// The kernels of each instruction set: [0] the one for any order, [k] the one for order k.
using VertexRowKernel = void (*)(const VertexRow&);
constexpr int fixed_orders = 8;
template <bool M, std::size_t... K>
constexpr std::array<VertexRowKernel, fixed_orders + 1> portable_kernels(std::index_sequence<K...>) {
    return {&vertex_row_portable<static_cast<int>(K), M>...};
}
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
template <bool M, std::size_t... K>
constexpr std::array<VertexRowKernel, fixed_orders + 1> avx2_kernels(std::index_sequence<K...>) {
    return {&vertex_row_avx2<static_cast<int>(K), M>...};
}
#endif

void vertex_row_kernel(const VertexRow& row, bool mirrored) {
    using Orders = std::make_index_sequence<fixed_orders + 1>;
    static constexpr std::array<VertexRowKernel, fixed_orders + 1> portable[2] = {portable_kernels<false>(Orders{}), portable_kernels<true>(Orders{})};
    const std::size_t k = static_cast<std::size_t>(row.order <= fixed_orders ? row.order : 0), m = mirrored ? 1 : 0;
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    static constexpr std::array<VertexRowKernel, fixed_orders + 1> avx2[2] = {avx2_kernels<false>(Orders{}), avx2_kernels<true>(Orders{})};
    if (cube_avx2.load(std::memory_order_relaxed)) return avx2[m][k](row);
#endif
    portable[m][k](row);
}

std::size_t round_up(std::size_t n, std::size_t to) { return (n + to - 1) / to * to; }

// Uninitialised doubles for a large table (the tables, line coefficients and slots of a 1024-texel
// face at order 8 are some 30 MB): from 2 MiB on, in whole huge pages where Linux gives them on
// request, so that first touching them costs a page fault per 2 MiB rather than per 4 KiB.
struct FreeDoubles {
    void operator()(double* p) const { std::free(p); }
};
using LargeDoubles = std::unique_ptr<double[], FreeDoubles>;
LargeDoubles large_doubles(std::size_t n) {
    constexpr std::size_t huge = std::size_t{2} << 20;
    const std::size_t bytes = std::max<std::size_t>(n, 1) * sizeof(double);
    void* p = bytes >= huge ? std::aligned_alloc(huge, round_up(bytes, huge)) : std::malloc(bytes);
    if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
    if (bytes >= huge) madvise(p, round_up(bytes, huge), MADV_HUGEPAGE);  // advice only: a refusal changes nothing
#endif
    return LargeDoubles(static_cast<double*>(p));
}

}  // namespace

bool detail::set_portable_cube_kernel(bool portable) {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    cube_avx2 = !portable && __builtin_cpu_supports("avx2");
#else
    (void)portable;
#endif
    return cube_avx2;
}

struct CubeProjector::Impl {
    int size, order;
    CubeGrid grid;
    NonFiniteOptions nonfinite;
    int ncoef, nmom;
    int half;                   // ⌊F/2⌋: line F − i is −(line i), so vertices i ≤ half cover every |u|
    int texel_half;             // ⌈F/2⌉: texel F − 1 − t mirrors texel t, so t < texel_half covers all
    std::vector<double> lines;  // grid-line coordinates, shared by u and v, padded with 0 past F
    std::vector<double> nus;    // √(1 + u_i²), padded with 1
    // Fourier coefficients of ∂Y_lm/∂ν along each grid line, packed per line: for l ≥ 1 and every m,
    // [a0, A1/1, B1/1, …, A_{l−1}/(l−1), B_{l−1}/(l−1)] (divided by k: the antiderivative's factors);
    // offset(l, m) locates them.
    std::vector<std::size_t> offset;
    std::vector<double> dft_trig;
    std::size_t per_line = 0;
    // vertical, horizontal: (size + 1) · per_line each, coefficient after coefficient: those of (l, m)
    // for line i at (size + 1) offset(l, m) + (2l − 1) i, so that one coefficient's lines are contiguous.
    LargeDoubles vertical, horizontal;
    std::array<SHRotation, 6> rotations;

    // The geometry of the vertices with i, j ≤ half (u, v ≤ 0), from which the grid's mirror
    // symmetries give every vertex of every face: α(i, j) = atan2(u_j, √(1 + u_i²)) is odd in u_j,
    // β(i, j) = α(j, i) is odd in u_i, 1/√(1 + u_i² + u_j²) is even in both; and the solid angles ω of
    // the texels t, r < texel_half, even in both (column half too: for even F the mirror image of
    // texel half, so that the segments left of the middle read every texel forward). Each table has
    // `pad` zeros at both ends, which the lanes past a segment's end find (their w is 0).
    static constexpr std::size_t pad = lanes;
    bool use_tables = false;
    LargeDoubles alpha_q, beta_q, inv_r_q;  // [pad + jq (half + 1) + iq]
    LargeDoubles omega_q;                   // [pad + rq (half + 1) + tq]

    int segments = 0;
    std::size_t slot_size = 0;  // doubles a vertex row leaves per segment: 3 nmom + 3
    struct Segment {
        int a = 0, b = 0, width = 0;                  // vertices [a, b); width: b − a rounded up to 4 lanes
        std::vector<double> prev, cur;                // 3 planes of width + 4 texels a − 1 …
        std::vector<double> moments;                  // 3 nmom · width, four lines side by side (VertexRow)
        std::vector<double> alpha, beta, inv_r, omega;  // width + 4 vertices (texels) a …, when copied
    };
    struct Face {
        int rows_received = 0;  // texel rows submitted
        bool finished = false;
        std::vector<Segment> segs;
        std::vector<detail::CompensatedSum> local;  // ncoef · 3, face-local frame
        TexelCensus census;
        // The submission in flight: its bands, its vertex rows (the closing row F too when the
        // face completes), and where in the slots its tasks leave their shares of each vertex row.
        std::vector<RowBand> bands;
        int first_vertex_row = 0, vertex_rows = 0;
        bool completes = false;
        std::size_t first_slot = 0;
        std::size_t first_line = 0;  // the face's vertical lines in line_sums, when it completes
    };
    // What each task of the submission in flight left per vertex row and segment, face after face
    // (kept from one submission to the next: a face file's bands are all of one size).
    LargeDoubles slots;
    std::size_t slot_capacity = 0;  // doubles
    // Per vertex row of the submission: the segments' slots added up; per vertical line of the faces
    // completing: its moments. Both with the three channels of a moment side by side (4 lanes).
    std::vector<double> row_sums, line_sums;
    std::size_t row_quads = 0;  // nmom + 1: the moments, then the l = 0 sums
    std::vector<TexelCensus> slot_census;
    std::array<Face, 6> faces;
    std::vector<std::pair<int, int>> tasks;  // (face, segment)
    bool in_flight = false;
    detail::RowPool pool;  // last: destroyed (drained) first

    Impl(int f, int k, const std::array<Mat3, 6>& fr, CubeGrid g, NonFiniteOptions nf, int workers)
        : size(f), order(k), grid(g), nonfinite(nf), ncoef(coefficient_count(k)), nmom(k > 0 ? 2 * k - 1 : 0), half(f / 2), texel_half((f + 1) / 2),
          lines(cube_grid_lines(f, g)),
          rotations{SHRotation(k, fr[0]), SHRotation(k, fr[1]), SHRotation(k, fr[2]), SHRotation(k, fr[3]), SHRotation(k, fr[4]),
                    SHRotation(k, fr[5])},
          pool(std::max(0, workers)) {
        const int samples = 2 * std::max(k, 1);
        for (int t = 0; t < samples; ++t) {  // cos, sin of 2π t/M: the DFT's only angles
            const auto [c, sn] = cos_sin_pi_ratio(2LL * t, samples);
            dft_trig.push_back(c);
            dft_trig.push_back(sn);
        }
        offset.assign(static_cast<std::size_t>(ncoef), 0);
        for (int l = 1; l <= order; ++l)
            for (int m = -l; m <= l; ++m) {
                offset[static_cast<std::size_t>(sh_index(l, m))] = per_line;
                per_line += static_cast<std::size_t>(2 * l - 1);
            }
        // Each line on its own (and its memory first touched there): on the projector's threads.
        vertical = large_doubles(static_cast<std::size_t>(size + 1) * per_line);
        horizontal = large_doubles(static_cast<std::size_t>(size + 1) * per_line);
        on_threads(size + 1, [&](int i) {
            std::vector<double> v(per_line), h(per_line);
            const double a = lines[static_cast<std::size_t>(i)];
            const double n = std::sqrt(1 + a * a);
            line_coefficients({a / n, 0, 1 / n}, {0, 1, 0}, {1 / n, 0, -a / n}, v.data());
            line_coefficients({0, a / n, 1 / n}, {1, 0, 0}, {0, 1 / n, -a / n}, h.data());
            for (int l = 1; l <= order; ++l)
                for (int m = -l; m <= l; ++m) {
                    const std::size_t o = offset[static_cast<std::size_t>(sh_index(l, m))], len = static_cast<std::size_t>(2 * l - 1);
                    const std::size_t to = static_cast<std::size_t>(size + 1) * o + len * static_cast<std::size_t>(i);
                    std::copy(v.data() + o, v.data() + o + len, vertical.get() + to);
                    std::copy(h.data() + o, h.data() + o + len, horizontal.get() + to);
                }
        });

        // Segments of about an eighth of a face (at least 32 vertices): four on each side of the middle,
        // vertices 0 … half and half + 1 … F, so that each reads the quadrant tables in one direction.
        const std::size_t nv = static_cast<std::size_t>(size) + 1;
        std::vector<std::pair<int, int>> bounds;
        for (const auto& [first, end] : {std::pair{0, half + 1}, std::pair{half + 1, size + 1}}) {
            const int width = static_cast<int>(std::max<std::size_t>(32, round_up((static_cast<std::size_t>(end - first) + 3) / 4, lanes)));
            for (int a = first; a < end; a += width) bounds.emplace_back(a, std::min(end, a + width));
        }
        segments = static_cast<int>(bounds.size());
        slot_size = 3 * static_cast<std::size_t>(nmom) + 3;
        row_quads = static_cast<std::size_t>(nmom) + 1;
        const std::size_t padded = nv + 2 * lanes;
        lines.resize(padded, 0.0);
        nus.assign(padded, 1.0);
        for (std::size_t i = 0; i < nv; ++i) nus[i] = std::sqrt(1 + lines[i] * lines[i]);
        for (Face& face : faces) {
            face.local.assign(static_cast<std::size_t>(ncoef) * 3, {});
            face.segs.resize(static_cast<std::size_t>(segments));
            for (int s = 0; s < segments; ++s) {
                Segment& seg = face.segs[static_cast<std::size_t>(s)];
                seg.a = bounds[static_cast<std::size_t>(s)].first;
                seg.b = bounds[static_cast<std::size_t>(s)].second;
                seg.width = static_cast<int>(round_up(static_cast<std::size_t>(seg.b - seg.a), lanes));
                const std::size_t w = static_cast<std::size_t>(seg.width);
                seg.prev.assign(3 * (w + lanes), 0.0);
                seg.cur.assign(3 * (w + lanes), 0.0);
                for (auto* v : {&seg.alpha, &seg.beta, &seg.inv_r, &seg.omega}) v->assign(w + lanes, 0.0);
            }
        }

        const std::size_t q = static_cast<std::size_t>(half) + 1;  // ≥ texel_half
        use_tables = q <= geometry_table_limit.load() / (4 * sizeof(double)) / q;  // at most 32 q² bytes, no overflow
        if (use_tables) fill_tables();
    }

    // body(i) for every i in [0, n) on the projector's threads, the caller among them (the items write
    // disjoint outputs: the same bits whoever runs one).
    template <typename Body>
    void on_threads(int n, Body&& body) {
        if (n <= 0) return;
        pool.submit(n, [&body](int, int i) { body(i); });
        pool.wait();
    }

    // The great circle d(α) = cos α p + sin α q, with unit normal `normal` (toward growing u or v):
    // g(α) = ∂Y_lm/∂normal at d(α), a trigonometric polynomial of degree l − 1, from M = 2K samples.
    void line_coefficients(const Vec3& p, const Vec3& q, const Vec3& normal, double* out) const {
        const int samples = 2 * std::max(order, 1);
        std::vector<double> g(static_cast<std::size_t>(ncoef)), factor(static_cast<std::size_t>(std::max(order, 1)));
        for (int k = 1; k < order; ++k) factor[static_cast<std::size_t>(k)] = 2.0 / (static_cast<double>(samples) * k);
        for (int s = 0; s < samples; ++s) {
            const auto [c, sn] = cos_sin_pi_ratio(2LL * s, samples);  // α_s = 2π s/M
            const Vec3 d{c * p.x + sn * q.x, c * p.y + sn * q.y, c * p.z + sn * q.z};
            eval_basis_derivative(order, d, normal, g.data());
            for (int l = 1; l <= order; ++l)
                for (int m = -l; m <= l; ++m) {
                    double* o = out + offset[static_cast<std::size_t>(sh_index(l, m))];
                    const double v = g[static_cast<std::size_t>(sh_index(l, m))];
                    o[0] += v / samples;
                    for (int k = 1, sk = s; k < l; ++k, sk = sk + s >= samples ? sk + s - samples : sk + s) {  // sk = s k mod M
                        const std::size_t t = 2 * static_cast<std::size_t>(sk);
                        const double f = factor[static_cast<std::size_t>(k)] * v;
                        o[2 * k - 1] += f * dft_trig[t];
                        o[2 * k] += f * dft_trig[t + 1];
                    }
                }
        }
    }

    // The three channels' compensated sums of one coefficient side by side (the fourth lane unused):
    // detail::CompensatedSum::add lane by lane, its branch a selection.
    struct Sums3 {
        v4d sum{}, compensation{};
        __attribute__((always_inline)) void add(const v4d& v) {
            const v4l magnitude = {INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX};
            const v4d t = sum + v;
            const v4l sum_larger = (reinterpret_cast<v4l>(sum) & magnitude) >= (reinterpret_cast<v4l>(v) & magnitude);
            const v4d x = (sum - t) + v, y = (v - t) + sum;
            compensation += reinterpret_cast<v4d>((reinterpret_cast<v4l>(x) & sum_larger) | (reinterpret_cast<v4l>(y) & ~sum_larger));
            sum = t;
        }
    };

    // A coefficient of degree l ≥ 1 of Σ_w G(α) over one line's moments (moment k of the three
    // channels at moments[4k …]), its line's coefficients at `a`, added to `acc` (face-local frame).
    __attribute__((always_inline)) void contract_one(int l, const double* a, const double* moments, Sums3& acc) const {
        const double scale = -1.0 / (l * (l + 1.0));
        v4d s = a[0] * SHPROBE_LOAD4(moments);
        for (int k = 1; k < l; ++k)
            s += a[2 * k - 1] * SHPROBE_LOAD4(moments + lanes * k) - a[2 * k] * SHPROBE_LOAD4(moments + lanes * (order - 1 + k));
        acc.add(scale * s);
    }

    // The geometry of vertex (iq, jq), iq, jq ≤ half, and of texel (tq, rq), tq, rq < texel_half: the
    // one definition that the tables and the table-less path share, so that both give the same bits.
    double quadrant_alpha(int iq, int jq) const {
        return std::atan2(lines[static_cast<std::size_t>(jq)], nus[static_cast<std::size_t>(iq)]);
    }
    double quadrant_inv_r(int iq, int jq) const {
        const double u = lines[static_cast<std::size_t>(iq)], v = lines[static_cast<std::size_t>(jq)];
        return 1.0 / std::sqrt(1 + (u * u + v * v));  // symmetric in u and v, bit for bit
    }
    double quadrant_corner(int iq, int jq) const {
        const double u = lines[static_cast<std::size_t>(iq)], v = lines[static_cast<std::size_t>(jq)];
        return std::atan(u * v / std::sqrt(1 + (u * u + v * v)));
    }
    // ω of texel (tq, rq) from the corner function, `corner(iq, jq)` on the quadrant.
    template <typename Corner>
    double quadrant_omega(int tq, int rq, Corner&& corner) const {
        auto at = [&](int i, int j) {  // odd in u and in v
            const bool mi = i > half, mj = j > half;
            const double c = corner(mi ? size - i : i, mj ? size - j : j);
            return mi != mj ? -c : c;
        };
        return ((at(tq + 1, rq + 1) - at(tq, rq + 1)) - at(tq + 1, rq)) + at(tq, rq);
    }

    // The tables, their rows on the projector's threads: (half + 1)² atan2 for α (β is α transposed) and
    // half of that for the corner function (kept only while ω is formed).
    void fill_tables() {
        const std::size_t q = static_cast<std::size_t>(half) + 1, tn = static_cast<std::size_t>(texel_half);
        // Every entry is written below (first touched on the threads that fill it); the pads are 0.
        for (auto* t : {&alpha_q, &beta_q, &inv_r_q, &omega_q}) {
            const std::size_t n = 2 * pad + (t == &omega_q ? tn : q) * q;
            *t = large_doubles(n);
            std::fill(t->get(), t->get() + pad, 0.0);
            std::fill(t->get() + n - pad, t->get() + n, 0.0);
        }
        const auto corner_q = large_doubles(q * q);
        double* const at = alpha_q.get() + pad;
        double* const bt = beta_q.get() + pad;
        double* const rt = inv_r_q.get() + pad;
        double* const ot = omega_q.get() + pad;
        on_threads(half + 1, [&](int jq) {
            const std::size_t j = static_cast<std::size_t>(jq);
            for (int iq = 0; iq <= half; ++iq) at[j * q + static_cast<std::size_t>(iq)] = quadrant_alpha(iq, jq);
            for (int iq = 0; iq <= jq; ++iq) {  // pairs (iq ≤ jq) are this row's alone
                const std::size_t i = static_cast<std::size_t>(iq);
                corner_q[j * q + i] = corner_q[i * q + j] = quadrant_corner(iq, jq);
                rt[j * q + i] = rt[i * q + j] = quadrant_inv_r(iq, jq);
            }
        });
        on_threads(half + 1, [&](int jq) {
            const std::size_t j = static_cast<std::size_t>(jq);
            for (std::size_t i = 0; i < q; ++i) bt[j * q + i] = at[i * q + j];
            if (jq >= texel_half) return;
            double* const o = ot + j * q;
            for (int tq = 0; tq < texel_half; ++tq)
                o[tq] = quadrant_omega(tq, jq, [&](int iq, int kq) { return corner_q[static_cast<std::size_t>(kq) * q + static_cast<std::size_t>(iq)]; });
            if (texel_half == half) o[half] = o[half - 1];  // texel F − 1 − half
        });
    }

    // Without the tables: the geometry of vertex row j (and ω of texel row j − 1) of the segment, signs
    // applied, into its arrays, from the same quadrant values as the tables hold.
    void copy_geometry(Segment& s, int j) const {
        const bool mj = j > half;
        const int jq = mj ? size - j : j, r = j - 1, rq = r < texel_half ? r : size - 1 - r;
        for (int idx = 0; idx < s.width; ++idx) {
            const int i = s.a + idx;
            const std::size_t x = static_cast<std::size_t>(idx);
            if (i >= s.b) {
                s.alpha[x] = s.beta[x] = s.inv_r[x] = s.omega[x] = 0.0;
                continue;
            }
            const bool mi = i > half;
            const int iq = mi ? size - i : i;
            const int tq = i < texel_half ? i : size - 1 - i;
            s.alpha[x] = (mj ? -1.0 : 1.0) * quadrant_alpha(iq, jq);
            s.beta[x] = (mi ? -1.0 : 1.0) * quadrant_alpha(jq, iq);
            s.inv_r[x] = quadrant_inv_r(iq, jq);
            s.omega[x] = j > 0 && i < size ? quadrant_omega(tq, rq, [this](int a, int b) { return quadrant_corner(a, b); }) : 0.0;
        }
    }

    // Texel row j of the segment's texels a − 1 … b − 1 into s.cur (0 outside the face), with the
    // non-finite policy; the census counts the segment's own texels a … b − 1.
    TexelCensus convert(Segment& s, const float* texels, int channels, int j) const {
        TexelCensus census;
        const std::size_t pw = static_cast<std::size_t>(s.width) + lanes;
        double* plane[3] = {s.cur.data(), s.cur.data() + pw, s.cur.data() + 2 * pw};
        const int lo = std::max(s.a - 1, 0), hi = std::min(s.b, size);
        const std::size_t p0 = static_cast<std::size_t>(lo - (s.a - 1));
        if (!texels) {
            for (int c = 0; c < 3; ++c) std::fill(plane[c] + p0, plane[c] + p0 + static_cast<std::size_t>(hi - lo), 0.0);
            return census;
        }
        census.texels = static_cast<std::uint64_t>(std::max(0, hi - s.a));
        const float* src = texels + static_cast<std::size_t>(lo) * static_cast<std::size_t>(channels);
        if (deinterleave(src, hi - lo, channels, plane[0] + p0, plane[1] + p0, plane[2] + p0)) return census;
        // Texel by texel: the census of the own texels, and the policy's value for every non-finite one.
        // (A negative texel of the segment's left neighbour also comes here, and is not counted.)
        src = texels + static_cast<std::size_t>(lo) * static_cast<std::size_t>(channels);
        for (int i = lo; i < hi; ++i, src += channels) {
            const std::size_t p = static_cast<std::size_t>(i - (s.a - 1));
            const bool own = i >= s.a;
            for (int c = 0; c < channels; ++c) {
                const float v = src[c];
                if (!std::isfinite(v)) {
                    if (own) {
                        if (!census.first_nonfinite) census.first_nonfinite = TexelPosition{i, j, c};
                        ++census.nonfinite;
                    }
                    const double x = detail::nonfinite_replacement(v, nonfinite);
                    if (channels == 3)
                        plane[c][p] = x;
                    else
                        plane[0][p] = plane[1][p] = plane[2][p] = x;
                } else if (v < 0 && own) {
                    ++census.negative;
                }
            }
        }
        return census;
    }

    // Points `r` at the geometry of vertex row j over the segment; true when it is to be read mirrored.
    // With the tables, a segment left of the middle reads them in place forward, one right of it backward.
    bool geometry_of_row(Segment& s, int j, VertexRow& r) const {
        if (!use_tables) {
            copy_geometry(s, j);
            r.alpha = s.alpha.data();
            r.beta = s.beta.data();
            r.inv_r = s.inv_r.data();
            r.omega = j > 0 ? s.omega.data() : nullptr;
            return false;
        }
        const bool mirrored = s.a > half, mj = j > half;
        const int jq = mj ? size - j : j, rq = j - 1 < texel_half ? j - 1 : size - j;
        const std::size_t q = static_cast<std::size_t>(half) + 1;
        const std::size_t row = pad + static_cast<std::size_t>(jq) * q, orow = pad + static_cast<std::size_t>(std::max(rq, 0)) * q;
        // The texel of a mirrored segment that starts at the face's last vertex is −1: the index is
        // formed first (orow ≥ pad, so it stays in the table, on its leading zeros), then the pointer.
        const std::ptrdiff_t i0 = mirrored ? size - s.a : s.a, t0 = mirrored ? size - 1 - s.a : s.a;
        r.alpha = alpha_q.get() + (static_cast<std::ptrdiff_t>(row) + i0);
        r.beta = beta_q.get() + (static_cast<std::ptrdiff_t>(row) + i0);
        r.inv_r = inv_r_q.get() + (static_cast<std::ptrdiff_t>(row) + i0);
        r.omega = j > 0 ? omega_q.get() + (static_cast<std::ptrdiff_t>(orow) + t0) : nullptr;
        r.alpha_sign = mj ? -1.0 : 1.0;
        r.beta_sign = mirrored ? -1.0 : 1.0;
        return mirrored;
    }

    // The task of (face f, segment s) in the submission in flight.
    void run_task(int f, int si) {
        Face& face = faces[static_cast<std::size_t>(f)];
        Segment& s = face.segs[static_cast<std::size_t>(si)];
        const std::size_t pw = static_cast<std::size_t>(s.width) + lanes;
        if (s.moments.empty()) s.moments.assign(3 * static_cast<std::size_t>(nmom) * static_cast<std::size_t>(s.width), 0.0);  // on this thread
        int vr = 0;
        auto vertex_row = [&](const float* texels, int channels, int j) {
            const std::size_t slot = face.first_slot + static_cast<std::size_t>(vr) * static_cast<std::size_t>(segments) + static_cast<std::size_t>(si);
            slot_census[slot] = convert(s, texels, channels, j);
            VertexRow r;
            r.vectors = s.width / lanes;
            r.last_lanes = s.b - s.a - (s.width - lanes);
            r.order = order;
            r.nmom = nmom;
            for (int c = 0; c < 3; ++c) {
                r.cur[c] = s.cur.data() + static_cast<std::size_t>(c) * pw;
                r.prev[c] = s.prev.data() + static_cast<std::size_t>(c) * pw;
            }
            const bool mirrored = geometry_of_row(s, j, r);
            r.u = lines.data() + s.a;
            r.nu = nus.data() + s.a;
            r.v = lines[static_cast<std::size_t>(j)];
            r.nv = nus[static_cast<std::size_t>(j)];
            r.moments = s.moments.data();
            r.out = slots.get() + slot * slot_size;
            vertex_row_kernel(r, mirrored);
            std::swap(s.prev, s.cur);
            ++vr;
        };
        // The segment's texels of the next row are fetched while this row is summed: a task reads
        // short pieces of many rows, which the hardware prefetcher alone does not run ahead on.
        const std::size_t first_byte = static_cast<std::size_t>(std::max(s.a - 1, 0)) * sizeof(float);
        const std::size_t end_byte = static_cast<std::size_t>(std::min(s.b, size)) * sizeof(float);
        for (const RowBand& b : face.bands)
            for (int y = 0; y < b.rows; ++y) {
                const float* texels = b.data + static_cast<std::size_t>(y) * b.row_stride;
                if (y + 1 < b.rows) {
                    const char* next = reinterpret_cast<const char*>(texels + b.row_stride);
                    for (std::size_t at = first_byte * static_cast<std::size_t>(b.channels); at < end_byte * static_cast<std::size_t>(b.channels); at += 64)
                        __builtin_prefetch(next + at);
                }
                vertex_row(texels, b.channels, b.first_row + y);
            }
        if (face.completes) vertex_row(nullptr, 3, size);
    }

    void submit(std::span<const CubeProjector::FaceRows> list) {
        wait();
        for (const CubeProjector::FaceRows& fr : list) {
            const RowBand& band = fr.rows;
            if (fr.face < 0 || fr.face >= 6 || band.first_column != 0 || band.end_column != size || (band.channels != 1 && band.channels != 3))
                throw Error(ExitCode::internal, "CubeProjector: band does not cover a face row");
            Face& face = faces[static_cast<std::size_t>(fr.face)];
            if (band.rows <= 0) continue;
            if (band.first_row != face.rows_received || band.rows > size - band.first_row)
                throw Error(ExitCode::internal, "CubeProjector: face rows out of order");
            if (face.bands.empty()) face.first_vertex_row = face.rows_received;
            face.bands.push_back(band);
            face.rows_received += band.rows;
        }
        tasks.clear();
        std::size_t n = 0;
        for (int f = 0; f < 6; ++f) {
            Face& face = faces[static_cast<std::size_t>(f)];
            if (face.bands.empty()) continue;
            face.completes = face.rows_received == size;
            face.vertex_rows = face.rows_received - face.first_vertex_row + (face.completes ? 1 : 0);
            face.first_slot = n;
            n += static_cast<std::size_t>(face.vertex_rows) * static_cast<std::size_t>(segments);
            for (int s = 0; s < segments; ++s) tasks.emplace_back(f, s);
        }
        if (slot_capacity < n * slot_size) {  // every slot in use is written
            slots = large_doubles(n * slot_size);
            slot_capacity = n * slot_size;
        }
        if (slot_census.size() < n) slot_census.resize(n);
        if (tasks.empty()) return;
        in_flight = true;
        pool.submit(static_cast<int>(tasks.size()), [this](int, int t) {
            run_task(tasks[static_cast<std::size_t>(t)].first, tasks[static_cast<std::size_t>(t)].second);
        });
    }

    // Coefficient x of every face in the submission just run: its rows' contributions (horizontal
    // line, or l = 0) in row order, then, when the face completes, its vertical lines in line order, into
    // the face's compensated sums: the order of a plain loop, whichever thread runs it.
    void contract_coefficient(int x) {
        int l = 0;
        while ((l + 1) * (l + 1) <= x) ++l;
        const double y00 = 0.5 / std::sqrt(std::numbers::pi);
        const std::size_t nm = static_cast<std::size_t>(nmom);
        const std::size_t block = static_cast<std::size_t>(size + 1) * (l > 0 ? offset[static_cast<std::size_t>(x)] : 0);
        const std::size_t len = static_cast<std::size_t>(std::max(2 * l - 1, 0));
        for (Face& face : faces) {
            if (face.bands.empty()) continue;
            Sums3 acc;  // on this thread's stack: the faces' sums of neighbouring x share cache lines
            for (std::size_t c = 0; c < 3; ++c) {
                acc.sum[c] = face.local[static_cast<std::size_t>(x) * 3 + c].sum;
                acc.compensation[c] = face.local[static_cast<std::size_t>(x) * 3 + c].compensation;
            }
            const std::size_t first = face.first_slot / static_cast<std::size_t>(segments);
            for (int vr = 0; vr < face.vertex_rows; ++vr) {
                const int j = face.first_vertex_row + vr;
                const double* sum = row_sums.data() + (first + static_cast<std::size_t>(vr)) * row_quads * lanes;
                if (l > 0)
                    contract_one(l, horizontal.get() + block + len * static_cast<std::size_t>(j), sum, acc);
                else if (j > 0)
                    acc.add(y00 * SHPROBE_LOAD4(sum + lanes * nm));
            }
            if (face.completes && l > 0)
                for (int i = 0; i <= size; ++i)
                    contract_one(l, vertical.get() + block + len * static_cast<std::size_t>(i),
                                 line_sums.data() + (face.first_line + static_cast<std::size_t>(i)) * lanes * nm, acc);
            for (std::size_t c = 0; c < 3; ++c) {
                face.local[static_cast<std::size_t>(x) * 3 + c].sum = acc.sum[c];
                face.local[static_cast<std::size_t>(x) * 3 + c].compensation = acc.compensation[c];
            }
        }
    }

    // Waits for the submission in flight and adds its rows to the faces' sums, in row order: the
    // segments' shares of each vertex row added in segment order (a row per task), then the
    // coefficients contracted (a coefficient per task, the costly ones first).
    void wait() {
        if (!in_flight) return;
        in_flight = false;
        pool.wait();
        std::size_t rows = 0, vlines = 0;
        std::array<int, 6> completing{};
        for (int f = 0; f < 6; ++f) {
            Face& face = faces[static_cast<std::size_t>(f)];
            if (face.bands.empty()) continue;
            for (std::size_t k = 0; k < static_cast<std::size_t>(face.vertex_rows) * static_cast<std::size_t>(segments); ++k)
                detail::add_census(face.census, slot_census[face.first_slot + k]);
            rows += static_cast<std::size_t>(face.vertex_rows);
            if (face.completes && nmom > 0) {
                face.first_line = vlines;
                completing[vlines / (static_cast<std::size_t>(size) + 1)] = f;
                vlines += static_cast<std::size_t>(size) + 1;
            }
        }
        const std::size_t nm3 = 3 * static_cast<std::size_t>(nmom);
        if (row_sums.size() < rows * row_quads * lanes) row_sums.resize(rows * row_quads * lanes);
        if (line_sums.size() < vlines * nm3 / 3 * lanes) line_sums.resize(vlines * nm3 / 3 * lanes);
        // On the pool's threads when there is enough to share (a low order's contraction costs less
        // than waking the workers), else on the caller: the same tasks, the same bits.
        const bool share = (rows + vlines) * per_line >= 100000;
        auto run = [&](int n, const detail::RowPool::RowFunction& task) {
            if (share) {
                pool.submit(n, task);
                pool.wait();
            } else {
                for (int t = 0; t < n; ++t) task(0, t);
            }
        };
        run(static_cast<int>(rows + vlines), [this, rows, nm3, &completing](int, int t) {
            const std::size_t r = static_cast<std::size_t>(t);
            if (r >= rows) {  // a vertical line of a completing face: its moments side by side
                const std::size_t n = r - rows, line = n % (static_cast<std::size_t>(size) + 1);
                const Face& face = faces[static_cast<std::size_t>(completing[n / (static_cast<std::size_t>(size) + 1)])];
                std::size_t si = 0;
                while (static_cast<int>(line) >= face.segs[si].b) ++si;
                const Segment& s = face.segs[si];
                const std::size_t nm = nm3 / 3;
                double* const mu = line_sums.data() + n * nm * lanes;
                const std::size_t x = line - static_cast<std::size_t>(s.a), block = x / lanes * nm3 * lanes + x % lanes;
                for (std::size_t c = 0; c < 3; ++c)
                    for (std::size_t m = 0; m < nm; ++m) mu[m * lanes + c] = s.moments[block + (c * nm + m) * lanes];
                for (std::size_t m = 0; m < nm; ++m) mu[m * lanes + 3] = 0.0;
                return;
            }
            // Channel c of moment k (k = nmom: the l = 0 sum) at sum[4k + c].
            double* const sum = row_sums.data() + r * row_quads * lanes;
            const double* part = slots.get() + r * static_cast<std::size_t>(segments) * slot_size;
            std::fill(sum, sum + row_quads * lanes, 0.0);
            const std::size_t nm = row_quads - 1;
            for (int s = 0; s < segments; ++s, part += slot_size)
                for (std::size_t c = 0; c < 3; ++c) {
                    for (std::size_t m = 0; m < nm; ++m) sum[m * lanes + c] += part[c * nm + m];
                    sum[nm * lanes + c] += part[3 * nm + c];
                }
        });
        run(ncoef, [this](int, int t) { contract_coefficient(ncoef - 1 - t); });
        for (Face& face : faces) {
            if (face.bands.empty()) continue;
            if (face.completes) face.finished = true;
            face.bands.clear();
        }
    }
};

std::size_t detail::set_cube_geometry_table_limit(std::size_t bytes) { return geometry_table_limit.exchange(bytes); }

CubeProjector::CubeProjector(int face_size, int order, const std::array<Mat3, 6>& frames, CubeGrid grid, NonFiniteOptions nonfinite,
                             int workers) {
    if (face_size < 1 || order < 0) throw Error(ExitCode::internal, "CubeProjector: bad size or order");
    impl_ = std::make_unique<Impl>(face_size, order, frames, grid, nonfinite, workers);
}
CubeProjector::~CubeProjector() = default;

void CubeProjector::submit(std::span<const FaceRows> bands) { impl_->submit(bands); }
void CubeProjector::wait() { impl_->wait(); }

void CubeProjector::add_face_rows(int face, const RowBand& band) {
    const FaceRows one{face, band};
    impl_->submit(std::span(&one, 1));
    impl_->wait();
}

const TexelCensus& CubeProjector::face_census(int face) const { return impl_->faces[static_cast<std::size_t>(face)].census; }

Projection CubeProjector::result() {
    Impl& s = *impl_;
    s.wait();
    Projection p;
    p.coefficients = SHCoefficients(s.order);
    // Faces are rotated into the canonical frame and added in face order, with compensation.
    std::vector<detail::CompensatedSum> total(static_cast<std::size_t>(s.ncoef) * 3);
    for (int f = 0; f < 6; ++f) {
        Impl::Face& face = s.faces[static_cast<std::size_t>(f)];
        if (!face.finished) throw Error(ExitCode::internal, std::string("CubeProjector: face ") + cube_face_names[static_cast<std::size_t>(f)] + " incomplete");
        SHCoefficients local(s.order);
        for (std::size_t i = 0; i < local.values.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) local.values[i][c] = face.local[i * 3 + c].value();
        const SHCoefficients world = s.rotations[static_cast<std::size_t>(f)].apply(local);
        for (std::size_t i = 0; i < world.values.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) total[i * 3 + c].add(world.values[i][c]);
        detail::add_census_counts(p.census, face.census);
    }
    for (std::size_t i = 0; i < p.coefficients.values.size(); ++i)
        for (std::size_t c = 0; c < 3; ++c) p.coefficients.values[i][c] = total[i * 3 + c].value();
    return p;
}

}  // namespace shprobe
