#include <shprobe/projection.h>

#include <shprobe/error.h>

#include "band_projector.h"
#include "texel_sums.h"
#include "testing.h"

#include <algorithm>

#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <ostream>
#include <sstream>
#include <vector>

namespace shprobe {

std::string to_string(const NonFiniteOptions& o) {
    switch (o.policy) {
        case NonFinitePolicy::error: return "error";
        case NonFinitePolicy::zero: return "zero";
        case NonFinitePolicy::clamp: {
            std::ostringstream s;
            s.precision(17);
            s << "clamp=" << o.clamp_value;
            return s.str();
        }
    }
    return "error";
}

std::ostream& operator<<(std::ostream& os, const TexelCensus& c) {
    os << "TexelCensus{texels " << c.texels << ", nonfinite " << c.nonfinite << ", negative " << c.negative;
    if (c.first_nonfinite) os << ", first (" << c.first_nonfinite->x << ", " << c.first_nonfinite->y << ", " << c.first_nonfinite->channel << ")";
    return os << "}";
}

namespace {

constexpr int block = 256;  // columns converted to double at a time: 3 planes × 2 KiB stay in L1
constexpr int lanes = 4;
// Texels ahead that the AVX2 path prefetches into L1 while it converts a block: the next block. The
// kernel alternates between reading a block and summing it from L1, and the hardware prefetcher alone
// does not run far enough ahead during the sums: without this, converting the next block of a map in
// main memory would wait on its loads.
constexpr int prefetch_ahead = block;
constexpr int m_chunk = 3;  // m values summed per pass: 9 accumulators + 4 operands fit 16 registers

// The two stages of a row's sum, in two implementations that do the same arithmetic in the same
// order — lane k of every accumulator sums the texels i ≡ k (mod 4) in increasing i, each product
// rounded, then added (no fused multiply-add) — so the AVX2 path and the portable path give
// identical bits, and so does every machine.
//
//   deinterleave: n texels (1 or 3 channels of float) → planes of doubles, zero-padded to a multiple
//                 of 4; returns the smallest value seen (meaningless for rows with NaN, which are
//                 rescanned texel by texel anyway).
//   accumulate:   acc[(m·3 + c)·4 + k] += plane_c[i] · phi_m[i] over the block, for m < nm and the
//                 `planes` channels present (1 for grey).

float deinterleave_portable(const float* src, int n, int channels, double* r, double* g, double* b) {
    float lowest = 0.0f;
    for (int i = 0; i < n; ++i) {
        if (channels == 3) {
            const float vr = src[3 * i], vg = src[3 * i + 1], vb = src[3 * i + 2];
            r[i] = vr;
            g[i] = vg;
            b[i] = vb;
            lowest = std::min(lowest, std::min(vr, std::min(vg, vb)));
        } else {
            r[i] = src[i];
            lowest = std::min(lowest, src[i]);
        }
    }
    const int padded = (n + lanes - 1) / lanes * lanes;
    for (int i = n; i < padded; ++i) r[i] = g[i] = b[i] = 0.0;
    return lowest;
}

void accumulate_portable(const double* const* planes, int nplanes, int n, const double* phi, std::size_t phi_stride, int nm,
                         double* acc) {
    for (int m = 0; m < nm; ++m) {
        const double* p = phi + static_cast<std::size_t>(m) * phi_stride;
        for (int c = 0; c < nplanes; ++c) {
            double* a = acc + (static_cast<std::size_t>(m) * 3 + static_cast<std::size_t>(c)) * lanes;
            const double* v = planes[c];
            for (int i = 0; i < n; i += lanes)
                for (int k = 0; k < lanes; ++k) a[k] = a[k] + v[i + k] * p[i + k];
        }
    }
}

#if defined(__x86_64__)
// The address `floats` floats past p, for a prefetch: it may lie past the end of the row's memory
// (a prefetch never faults), so it is computed as an integer, not by pointer arithmetic.
const char* ahead(const float* p, int floats) {
    return reinterpret_cast<const char*>(reinterpret_cast<std::uintptr_t>(p) + static_cast<std::uintptr_t>(floats) * sizeof(float));
}

__attribute__((target("avx2"))) float deinterleave_avx2(const float* src, int n, int channels, double* r, double* g, double* b) {
    __m256d low = _mm256_setzero_pd();
    int i = 0;
    if (channels == 3) {
        for (; i + 4 <= n; i += 4) {
            _mm_prefetch(ahead(src, 3 * (i + prefetch_ahead)), _MM_HINT_T0);
            // a = r0 g0 b0 r1 | b = g1 b1 r2 g2 | c = b2 r3 g3 b3
            const __m256d a = _mm256_cvtps_pd(_mm_loadu_ps(src + 3 * i));
            const __m256d bb = _mm256_cvtps_pd(_mm_loadu_ps(src + 3 * i + 4));
            const __m256d c = _mm256_cvtps_pd(_mm_loadu_ps(src + 3 * i + 8));
            const __m256d vr = _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(a, bb, 0b0100), c, 0b0010), 0b01101100);
            const __m256d vg = _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(a, bb, 0b1001), c, 0b0100), 0b10110001);
            const __m256d vb = _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(a, bb, 0b0010), c, 0b1001), 0b11000110);
            _mm256_storeu_pd(r + i, vr);
            _mm256_storeu_pd(g + i, vg);
            _mm256_storeu_pd(b + i, vb);
            low = _mm256_min_pd(low, _mm256_min_pd(vr, _mm256_min_pd(vg, vb)));
        }
    } else {
        for (; i + 4 <= n; i += 4) {
            _mm_prefetch(ahead(src, i + prefetch_ahead), _MM_HINT_T0);
            const __m256d v = _mm256_cvtps_pd(_mm_loadu_ps(src + i));
            _mm256_storeu_pd(r + i, v);
            low = _mm256_min_pd(low, v);
        }
    }
    alignas(32) double l4[4];
    _mm256_store_pd(l4, low);
    float lowest = static_cast<float>(std::min(std::min(l4[0], l4[1]), std::min(l4[2], l4[3])));
    const float tail = deinterleave_portable(src + static_cast<std::size_t>(i) * channels, n - i, channels, r + i, g + i, b + i);
    return std::min(lowest, tail);
}

// One pass over C consecutive m values and NP planes, with every accumulator in a register
// (C·NP ≤ 9, plus NP plane operands and one factor operand, fit the 16 ymm registers). C and NP are
// template parameters so that the compiler keeps the arrays below in registers, never memory: with a
// run-time count it would keep them on the stack and copy them in and out with memcpy on every block.
template <int NP, int C>
__attribute__((target("avx2"))) inline void accumulate_chunk_avx2(const double* const* planes, int n, const double* p0,
                                                                 std::size_t phi_stride, double* acc) {
    __m256d a[C][NP];
    const double* p[C];
    #pragma GCC unroll 4
    for (int j = 0; j < C; ++j) {
        p[j] = p0 + static_cast<std::size_t>(j) * phi_stride;
        #pragma GCC unroll 4
        for (int c = 0; c < NP; ++c) a[j][c] = _mm256_loadu_pd(acc + (static_cast<std::size_t>(j) * 3 + c) * lanes);
    }
    for (int i = 0; i < n; i += lanes) {
        __m256d v[NP];
        #pragma GCC unroll 4
        for (int c = 0; c < NP; ++c) v[c] = _mm256_loadu_pd(planes[c] + i);
        #pragma GCC unroll 4
        for (int j = 0; j < C; ++j) {
            const __m256d f = _mm256_loadu_pd(p[j] + i);
            #pragma GCC unroll 4
            for (int c = 0; c < NP; ++c) a[j][c] = _mm256_add_pd(a[j][c], _mm256_mul_pd(v[c], f));
        }
    }
    #pragma GCC unroll 4
    for (int j = 0; j < C; ++j)
        #pragma GCC unroll 4
        for (int c = 0; c < NP; ++c) _mm256_storeu_pd(acc + (static_cast<std::size_t>(j) * 3 + c) * lanes, a[j][c]);
}

template <int NP>
__attribute__((target("avx2"))) void accumulate_planes_avx2(const double* const* planes, int n, const double* phi,
                                                           std::size_t phi_stride, int nm, double* acc) {
    for (int m0 = 0; m0 < nm; m0 += m_chunk) {
        const double* p0 = phi + static_cast<std::size_t>(m0) * phi_stride;
        double* a0 = acc + static_cast<std::size_t>(m0) * 3 * lanes;
        switch (std::min(m_chunk, nm - m0)) {
            case 3: accumulate_chunk_avx2<NP, 3>(planes, n, p0, phi_stride, a0); break;
            case 2: accumulate_chunk_avx2<NP, 2>(planes, n, p0, phi_stride, a0); break;
            default: accumulate_chunk_avx2<NP, 1>(planes, n, p0, phi_stride, a0); break;
        }
    }
}

__attribute__((target("avx2"))) void accumulate_avx2(const double* const* planes, int nplanes, int n, const double* phi,
                                                    std::size_t phi_stride, int nm, double* acc) {
    if (nplanes == 3)
        accumulate_planes_avx2<3>(planes, n, phi, phi_stride, nm, acc);
    else
        accumulate_planes_avx2<1>(planes, n, phi, phi_stride, nm, acc);
}

std::atomic<bool> use_avx2{__builtin_cpu_supports("avx2") != 0};
#else
std::atomic<bool> use_avx2{false};
#endif

float deinterleave(const float* src, int n, int channels, double* r, double* g, double* b) {
#if defined(__x86_64__)
    if (use_avx2) return deinterleave_avx2(src, n, channels, r, g, b);
#endif
    return deinterleave_portable(src, n, channels, r, g, b);
}

void accumulate_block(const double* const* planes, int nplanes, int n, const double* phi, std::size_t phi_stride, int nm,
                      double* acc) {
#if defined(__x86_64__)
    if (use_avx2) return accumulate_avx2(planes, nplanes, n, phi, phi_stride, nm, acc);
#endif
    accumulate_portable(planes, nplanes, n, phi, phi_stride, nm, acc);
}

}  // namespace

bool detail::set_portable_kernel(bool portable) {
#if defined(__x86_64__)
    use_avx2 = !portable && __builtin_cpu_supports("avx2");
#else
    (void)portable;
#endif
    return use_avx2;
}

// A kernel's working memory, in one block of whole cache lines of its own: the planes and the
// accumulators are written on every block of every row, and kernels on other threads must not share
// a line with them (their heap neighbours would if each were a vector of its own).
struct alignas(64) RowScratch {
    struct alignas(64) Plane {
        double v[block + lanes];
        double* data() { return v; }
    };
    Plane r, g, b;
    struct alignas(64) Accumulators {
        double v[(2 * max_order + 1) * 3 * lanes];
        double* data() { return v; }
    } acc;
    std::size_t acc_size = 0;
    std::vector<float> cleaned;
};

RowKernel::RowKernel(const LatLongGeometry& g) : geometry_(&g), scratch_(std::make_unique<RowScratch>()) {
    scratch_->acc_size = static_cast<std::size_t>(2 * g.order() + 1) * 3 * lanes;
}
RowKernel::~RowKernel() = default;
RowKernel::RowKernel(RowKernel&&) noexcept = default;

TexelCensus RowKernel::project_row(const RowBand& band, int row, const NonFiniteOptions& nonfinite, double* out) {
    const LatLongGeometry& geo = *geometry_;
    const int order = geo.order();
    const int nm = 2 * order + 1;
    const int ncols = band.end_column - band.first_column;
    RowScratch& s = *scratch_;
    const float* texels = band.data + static_cast<std::size_t>(row - band.first_row) * band.row_stride;

    TexelCensus census;
    census.texels = static_cast<std::uint64_t>(std::max(ncols, 0));
    bool lowest_negative = false;
    auto sum_row = [&](const float* src) {
        std::fill_n(s.acc.data(), s.acc_size, 0.0);
        const double* phi = geo.column_factors(-order) + band.first_column;
        for (int x = 0; x < ncols; x += block) {
            const int n = std::min(block, ncols - x);
            const float lowest = deinterleave(src + static_cast<std::size_t>(x) * band.channels, n, band.channels, s.r.data(),
                                              s.g.data(), s.b.data());
            lowest_negative = lowest_negative || lowest < 0.0f;
            const double* planes[3] = {s.r.data(), s.g.data(), s.b.data()};
            accumulate_block(planes, band.channels, (n + lanes - 1) / lanes * lanes, phi + x, geo.column_stride(), nm, s.acc.data());
        }
        if (band.channels == 1)  // grey: one plane was summed; the three channels are equal
            for (int mi = 0; mi < nm; ++mi)
                for (int c = 1; c < 3; ++c)
                    std::copy_n(s.acc.data() + static_cast<std::size_t>(mi) * 3 * lanes, lanes,
                                s.acc.data() + (static_cast<std::size_t>(mi) * 3 + static_cast<std::size_t>(c)) * lanes);
    };
    sum_row(texels);

    // S_m,c = Σ_i texel_c · ∫ t_m over column i. m = 0 has a positive factor in every column, so a
    // NaN or infinity anywhere in the row shows in S_0: only such rows are scanned texel by texel.
    auto lane_sum = [&](int mi, int c) {
        const double* a = s.acc.data() + (static_cast<std::size_t>(mi) * 3 + static_cast<std::size_t>(c)) * lanes;
        return (a[0] + a[1]) + (a[2] + a[3]);
    };
    const bool row_nonfinite = !std::isfinite(lane_sum(order, 0)) || !std::isfinite(lane_sum(order, 1)) ||
                               !std::isfinite(lane_sum(order, 2));
    if (row_nonfinite || lowest_negative) {
        const std::size_t n = static_cast<std::size_t>(std::max(ncols, 0)) * static_cast<std::size_t>(band.channels);
        s.cleaned.assign(texels, texels + n);
        for (std::size_t i = 0; i < n; ++i) {
            const float v = texels[i];
            if (!std::isfinite(v)) {
                if (!census.first_nonfinite)
                    census.first_nonfinite = TexelPosition{band.first_column + static_cast<int>(i / band.channels), row,
                                                           static_cast<int>(i % band.channels)};
                ++census.nonfinite;
                s.cleaned[i] = detail::nonfinite_replacement(v, nonfinite);
            } else if (v < 0.0f) {
                ++census.negative;
            }
        }
        if (census.nonfinite > 0 && nonfinite.policy != NonFinitePolicy::error) sum_row(s.cleaned.data());
    }

    for (int l = 0; l <= order; ++l)
        for (int m = -l; m <= l; ++m) {
            const double zf = geo.row_factor(row, l, m < 0 ? -m : m);
            double* o = out + static_cast<std::size_t>(sh_index(l, m)) * 3;
            for (int c = 0; c < 3; ++c) o[c] = zf * lane_sum(m + order, c);
        }
    return census;
}

// --- the projector: the band projector over the row kernel ---

namespace {

// The band projector's kernel: a row's factors are computed by the thread that projects the row, just
// before, so the geometry's set-up is spread over the threads like the projection (only the column
// factors are computed up front).
class LatLongRowProjection {
public:
    explicit LatLongRowProjection(LatLongGeometry& g) : geometry_(&g), kernel_(g) {}
    TexelCensus project_row(const RowBand& band, int row, const NonFiniteOptions& nonfinite, double* out) {
        geometry_->fill_rows(row, row + 1);
        return kernel_.project_row(band, row, nonfinite, out);
    }

private:
    LatLongGeometry* geometry_;
    RowKernel kernel_;
};

}  // namespace

struct LatLongProjector::Impl {
    LatLongGeometry geometry;
    detail::BandProjector<LatLongRowProjection> band;  // after the geometry its kernels use

    Impl(int w, int h, int order, int workers, NonFiniteOptions nf, LatLongConvention convention)
        : geometry(w, h, order, convention, RowFactors::on_demand),
          band(w, h, order, workers, nf, "LatLongProjector: band outside the map", [this] { return LatLongRowProjection(geometry); }) {}
};

LatLongProjector::LatLongProjector(int width, int height, int order, int workers, NonFiniteOptions nonfinite,
                                   LatLongConvention convention)
    : impl_(std::make_unique<Impl>(width, height, order, std::max(0, workers), nonfinite, convention)) {}
LatLongProjector::~LatLongProjector() = default;

void LatLongProjector::submit(const RowBand& band) { impl_->band.submit(band); }
void LatLongProjector::wait() { impl_->band.wait(); }
void LatLongProjector::project(const RowBand& band) {
    impl_->band.submit(band);
    impl_->band.wait();
}
const LatLongGeometry& LatLongProjector::geometry() const { return impl_->geometry; }

Projection LatLongProjector::result() { return impl_->band.result(CoefficientFrame::latlong_pole); }

}  // namespace shprobe
