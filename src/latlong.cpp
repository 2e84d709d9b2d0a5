#include <shprobe/latlong.h>

#include <shprobe/error.h>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace shprobe {

namespace {

// π·p/q reduced to π·r/q with r ∈ [0, q/2] and the signs that cos and sin take on the way.
struct FoldedAngle {
    long long r;
    double sign_c, sign_s;
};

FoldedAngle fold_pi_ratio(long long p, long long q) {
    // Reduce p/q to [0, 2), then fold by symmetry onto [0, ½] so the argument handed to the libm
    // functions is small and sin π, cos π/2 come out exactly 0.
    long long r = p % (2 * q);
    if (r < 0) r += 2 * q;
    double sign_c = 1, sign_s = 1;
    if (r >= q) {  // θ + π
        r -= q;
        sign_c = -1;
        sign_s = -1;
    }
    if (2 * r > q) {  // π − θ
        r = q - r;
        sign_c = -sign_c;
    }
    return {r, sign_c, sign_s};
}

// cos and sin of π·r/q for a folded r (no signs applied).
std::pair<double, double> cos_sin_folded(long long r, long long q) {
    if (r == 0) return {1.0, 0.0};
    if (2 * r == q) return {0.0, 1.0};
    const double angle = std::numbers::pi * static_cast<double>(r) / static_cast<double>(q);
    return {std::cos(angle), std::sin(angle)};
}

// The folded values with their signs; an exact zero stays +0 (a sign times 0 would give −0).
std::pair<double, double> apply_signs(const FoldedAngle& f, std::pair<double, double> cs) {
    return {cs.first == 0 ? 0.0 : f.sign_c * cs.first, cs.second == 0 ? 0.0 : f.sign_s * cs.second};
}

// cos_sin_pi_ratio(p, q) for many p and one q: the folded angles r = 0 … q/2 evaluated once, so that
// the column factors of every m cost W/2 calls to cos and sin in all, with the same bits.
class CosSinPiTable {
public:
    explicit CosSinPiTable(long long q) : q_(q), cs_(static_cast<std::size_t>(q / 2 + 1)) {
        for (long long r = 0; r <= q / 2; ++r) cs_[static_cast<std::size_t>(r)] = cos_sin_folded(r, q);
    }
    std::pair<double, double> operator()(long long p) const {
        const FoldedAngle f = fold_pi_ratio(p, q_);
        return apply_signs(f, cs_[static_cast<std::size_t>(f.r)]);
    }

private:
    long long q_;
    std::vector<std::pair<double, double>> cs_;
};

}  // namespace

std::pair<double, double> cos_sin_pi_ratio(long long p, long long q) {
    const FoldedAngle f = fold_pi_ratio(p, q);
    return apply_signs(f, cos_sin_folded(f.r, q));
}

Vec3 latlong_direction(double u, double v) {
    const double phi = 2 * std::numbers::pi * (u - 0.5);
    const double theta = std::numbers::pi * v;
    return {std::sin(phi) * std::sin(theta), std::cos(theta), std::cos(phi) * std::sin(theta)};
}

Vec3 latlong_texel_direction(LatLongConvention convention, int width, int height, int x, int y) {
    if (convention == LatLongConvention::cells) return latlong_direction((x + 0.5) / width, (y + 0.5) / height);
    // Imf::LatLongMap: centres on a grid through the seam and the poles, longitude falling with x.
    const double phi = std::numbers::pi * (1 - 2.0 * x / (width - 1)), lat = std::numbers::pi * (0.5 - static_cast<double>(y) / (height - 1));
    return {std::sin(phi) * std::cos(lat), std::sin(lat), std::cos(phi) * std::cos(lat)};
}

double latlong_texel_solid_angle(int width, int height, int row) {
    const double c0 = cos_sin_pi_ratio(row, height).first;
    const double c1 = cos_sin_pi_ratio(row + 1LL, height).first;
    return 2 * std::numbers::pi / width * (c0 - c1);
}

Mat3 latlong_pole_from_canonical() { return Mat3{{{0, 0, 1}, {1, 0, 0}, {0, 1, 0}}}; }

namespace {

// Edge e of the columns as φ_e = π·p/q: returns p, with q from column_denominator.
long long column_numerator(LatLongConvention c, int width, int e) {
    if (c == LatLongConvention::cells) return 2LL * e - width;
    if (e == 0) return -(width - 1LL);
    if (e == width) return width - 1LL;
    return 2LL * e - width;
}
long long column_denominator(LatLongConvention c, int width) { return c == LatLongConvention::cells ? width : width - 1LL; }

// Edge e of the rows as colatitude θ_e = π·p/q.
long long row_numerator(LatLongConvention c, int height, int e) {
    if (c == LatLongConvention::cells) return e;
    if (e == 0) return 0;
    if (e == height) return 2LL * (height - 1);
    return 2LL * e - 1;
}
long long row_denominator(LatLongConvention c, int height) { return c == LatLongConvention::cells ? height : 2LL * (height - 1); }

}  // namespace

LatLongGeometry::LatLongGeometry(int width, int height, int order, LatLongConvention convention, RowFactors rows)
    : width_(width),
      height_(height),
      order_(order),
      convention_(convention),
      column_stride_(static_cast<std::size_t>(width) + 8),
      zonal_count_(static_cast<std::size_t>((order + 1) * (order + 2) / 2)) {
    const int min_size = convention == LatLongConvention::cells ? 1 : 2;
    if (width < min_size || height < min_size || order < 0 || order > max_order)
        throw Error(ExitCode::internal, "LatLongGeometry: bad size or order");
    const long long cq = column_denominator(convention, width);

    // Column factors. For OpenEXR's convention the longitude falls as x grows: column i is the cell
    // numbered W−1−i in increasing φ.
    columns_.assign(static_cast<std::size_t>(2 * order + 1) * column_stride_, 0.0);
    {
        std::vector<double> c(static_cast<std::size_t>(width) + 1), s(c.size());
        const CosSinPiTable cos_sin(order >= 1 ? cq : 1);  // m = 0 needs none
        for (int m = 0; m <= order; ++m) {
            for (int e = 0; e <= width; ++e) {
                const auto [ce, se] = cos_sin(m * column_numerator(convention, width, e));
                c[static_cast<std::size_t>(e)] = ce;
                s[static_cast<std::size_t>(e)] = se;
            }
            double* plus = columns_.data() + static_cast<std::size_t>(order + m) * column_stride_;
            double* minus = columns_.data() + static_cast<std::size_t>(order - m) * column_stride_;
            for (int cell = 0; cell < width; ++cell) {
                const std::size_t a = static_cast<std::size_t>(cell), b = a + 1;
                const int i = convention == LatLongConvention::cells ? cell : width - 1 - cell;
                if (m == 0) {
                    const double span = static_cast<double>(column_numerator(convention, width, cell + 1) -
                                                            column_numerator(convention, width, cell));
                    plus[i] = std::numbers::pi * span / static_cast<double>(cq);
                } else {
                    plus[i] = std::numbers::sqrt2 * (s[b] - s[a]) / m;
                    minus[i] = std::numbers::sqrt2 * (c[a] - c[b]) / m;
                }
            }
        }
    }

    // Fourier series of g_lm(θ) = Q_l^m(cos θ) sin θ, degree ≤ order + 1.
    const int kmax = order + 1;
    // Band l uses its own M = l + 3 samples, so its bits do not depend on the order asked for.
    fourier_.assign(zonal_count_ * static_cast<std::size_t>(kmax + 1), 0.0);
    {
        std::vector<double> q(zonal_count_);
        for (int l = 0; l <= order; ++l) {
            const int samples = l + 3;
            for (int sidx = 0; sidx < samples; ++sidx) {
                const long long p = 2LL * sidx + 1, den = 2LL * samples;  // θ_s = π (s + ½)/M
                const auto [ct, st] = cos_sin_pi_ratio(p, den);
                legendre_polynomials(l, ct, q.data());
                for (int m = 0; m <= l; ++m) {
                    const std::size_t z = static_cast<std::size_t>(l * (l + 1) / 2 + m);
                    const double g = q[z] * std::pow(st, m) * st;
                    double* a = fourier_.data() + z * static_cast<std::size_t>(kmax + 1);
                    for (int k = 0; k <= l + 1; ++k) {
                        const auto [ck, sk] = cos_sin_pi_ratio(k * p, den);
                        if (m % 2 == 0) {
                            a[k] += (k == 0 ? 0.0 : 2.0 / samples) * g * sk;
                        } else {
                            a[k] += (k == 0 ? 1.0 / samples : 2.0 / samples) * g * ck;
                        }
                    }
                }
            }
        }
    }
    gauss_rows_ = order >= 1 && height >= 4 * (order + 1);
    if (gauss_rows_) {
        const GaussLegendre gl = gauss_legendre(12);
        gauss_nodes_ = gl.nodes;
        gauss_weights_ = gl.weights;
    }
    rows_.assign(static_cast<std::size_t>(height) * zonal_count_, 0.0);
    if (rows == RowFactors::now) fill_rows(0, height);
}

// Antiderivative G_lm at row edge θ_e = π e/H; row factors are its differences, so that the rows
// telescope over the sphere (each edge's value is a function of e alone: the row above and the row
// below see the same bits).
//   even m: g = Σ b_k sin kθ → G = −Σ b_k cos kθ / k
//   odd m:  g = a_0 + Σ a_k cos kθ → G = a_0 θ + Σ a_k sin kθ / k
void LatLongGeometry::edge_antiderivative(int e, double* g) const {
    const int kmax = order_ + 1;
    const long long rq = row_denominator(convention_, height_);
    double ck[max_order + 2], sk[max_order + 2];
    for (int k = 0; k <= kmax; ++k) {
        const auto [c, s] = cos_sin_pi_ratio(k * row_numerator(convention_, height_, e), rq);
        ck[static_cast<std::size_t>(k)] = c;
        sk[static_cast<std::size_t>(k)] = s;
    }
    const double theta = std::numbers::pi * static_cast<double>(row_numerator(convention_, height_, e)) / static_cast<double>(rq);
    for (int l = 0; l <= order_; ++l)
        for (int m = 0; m <= l; ++m) {
            const std::size_t z = static_cast<std::size_t>(l * (l + 1) / 2 + m);
            const double* a = fourier_.data() + z * static_cast<std::size_t>(kmax + 1);
            double sum = 0;
            if (m % 2 == 0) {
                for (int k = 1; k <= l + 1; ++k) sum -= a[k] * ck[static_cast<std::size_t>(k)] / k;
            } else {
                sum = a[0] * theta;
                for (int k = 1; k <= l + 1; ++k) sum += a[k] * sk[static_cast<std::size_t>(k)] / k;
            }
            g[z] = sum;
        }
}

void LatLongGeometry::fill_rows(int first, int end) {
    constexpr std::size_t most = zonal_index(max_order + 1, 0);  // zonal terms up to max_order
    double g_prev[most], g_next[most], q[most], sum[most];
    const long long rq = row_denominator(convention_, height_);
    for (int j = std::max(first, 0); j < std::min(end, height_); ++j) {
        double* row = rows_.data() + static_cast<std::size_t>(j) * zonal_count_;
        edge_antiderivative(j, g_prev);
        edge_antiderivative(j + 1, g_next);
        for (std::size_t z = 0; z < zonal_count_; ++z) row[z] = g_next[z] - g_prev[z];
        if (!gauss_rows_) continue;
        // Near the poles Q_l^m sin θ ~ sin^(m+1) θ is far smaller than the antiderivative it is the
        // difference of, and the difference loses relative precision (1 % for l = m = 2 in the top row
        // of an 8192-row map). For m ≥ 1 on narrow rows, integrate directly instead: the integrand is a
        // trigonometric polynomial of degree ≤ K+1 on a row of width ≤ π/(4(K+1)), where 12
        // Gauss–Legendre nodes leave an error below 1e-30 of its size, and every node is evaluated
        // without cancellation. (m = 0 keeps the telescoping rows that make the furnace exact; for
        // m ≥ 1 the column factors sum to exactly zero around the circle, so the furnace is exact
        // either way.)
        const double t0 = std::numbers::pi * static_cast<double>(row_numerator(convention_, height_, j)) / static_cast<double>(rq);
        const double t1 = std::numbers::pi * static_cast<double>(row_numerator(convention_, height_, j + 1)) / static_cast<double>(rq);
        std::fill(sum, sum + zonal_count_, 0.0);
        for (std::size_t n = 0; n < gauss_nodes_.size(); ++n) {
            const double theta = t0 + (t1 - t0) * 0.5 * (gauss_nodes_[n] + 1);
            const double w = gauss_weights_[n] * 0.5 * (t1 - t0);
            const double st = std::sin(theta);
            legendre_polynomials(order_, std::cos(theta), q);
            double sm = 1.0;  // sin^m θ
            for (int m = 1; m <= order_; ++m) {
                sm *= st;
                for (int l = m; l <= order_; ++l) sum[zonal_index(l, m)] += w * q[zonal_index(l, m)] * sm * st;
            }
        }
        for (int m = 1; m <= order_; ++m)
            for (int l = m; l <= order_; ++l) row[zonal_index(l, m)] = sum[zonal_index(l, m)];
    }
}

}  // namespace shprobe
