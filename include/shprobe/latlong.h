// shprobe — the lat-long (equirectangular) layout: texel → direction, exact solid angle, and the
// exact integral of every SH basis function over every texel.
//
// Texel (i, j) of a W×H map (i from the left, j from the top) is the cell
//     φ ∈ [2π(i/W − ½), 2π((i+1)/W − ½)],   colatitude θ ∈ [π j/H, π (j+1)/H]
// with direction(φ, θ) = (sin φ sin θ, cos θ, cos φ sin θ): u = 0.5 looks along +Z, u = 0.75 along +X,
// the top row is +Y. Texels are cells, not points.
//
// Exact integration. Write the map's directions in its *pole frame*, whose polar axis is the map's
// up: (x_p, y_p, z_p) = (d_z, d_x, d_y) = (cos φ sin θ, sin φ sin θ, cos θ). There every basis
// function separates, Y_lm = Q_l^|m|(cos θ) · t_m(φ), with t_m = √2 cos mφ, 1, √2 sin |m|φ, and its
// integral over a texel is a product of one row factor and one column factor:
//
//     ∫∫_texel Y_lm dω = [ ∫_{θ_j}^{θ_j+1} Q_l^|m|(cos θ) sin θ dθ ] · [ ∫_{φ_i}^{φ_i+1} t_m(φ) dφ ].
//
//   column factor: closed form, (√2/m)(sin mφ1 − sin mφ0) and the like.
//   row factor:    Q_l^m(cos θ) sin θ is a trigonometric polynomial of degree l+1 in θ — a pure sine
//                  series for even m, a pure cosine series for odd m — so its Fourier coefficients
//                  follow exactly from l+3 samples (discrete orthogonality of cos kθ_s, sin kθ_s at
//                  θ_s = π(s+½)/M), and its antiderivative is closed form. Row factors are differences
//                  of that antiderivative at the row edges, so the rows telescope over the sphere.
//
// Angles are taken as π·p/q with integers p, q, reduced exactly, so sin π and cos π/2 are exactly 0 and
// the furnace (a constant map) sums to L00 = 2√π with every other coefficient 0 to rounding.
// The coefficients of the pole frame become those of the output frame by an exact SHRotation.
#pragma once

#include <shprobe/sh.h>

#include <cstddef>
#include <vector>

namespace shprobe {

// cos(π·p/q) and sin(π·p/q), with the argument reduced exactly in integers.
std::pair<double, double> cos_sin_pi_ratio(long long p, long long q);

// The canonical direction through texel coordinates (u, v) ∈ [0, 1]² of a lat-long map
// (u from the left, v from the top; (i + ½)/W, (j + ½)/H is the centre of texel (i, j)).
Vec3 latlong_direction(double u, double v);

// The exact solid angle of texel row j of an H-row map (every texel of a row has the same):
//     Ω_j = (2π/W) (cos θ_j − cos θ_j+1).
double latlong_texel_solid_angle(int width, int height, int row);

// The pole frame's axes in terms of the canonical frame: pole = P · canonical, canonical = Pᵀ · pole.
Mat3 latlong_pole_from_canonical();

// Where a lat-long map's texel edges lie.
enum class LatLongConvention {
    // DESIGN.md: texels are cells; column i spans φ ∈ 2π[i/W − ½, (i+1)/W − ½], row j spans
    // θ ∈ π[j/H, (j+1)/H].
    cells,
    // OpenEXR's Imf::LatLongMap (an `envmap` = latlong file): pixel *centres* lie on a grid that
    // includes the seam and the poles — longitude = −2π(x/(W−1) − ½), latitude = −π(y/(H−1) − ½) —
    // so +X lies to the left of +Z, and the first and last columns and rows are half cells. Each
    // texel is the cell around its centre, clipped to the sphere. Needs W, H ≥ 2.
    openexr,
};

// The canonical direction through the centre of texel (x, y) of a W×H map: latlong_direction at
// ((x + ½)/W, (y + ½)/H) for cells; for OpenEXR's grid, longitude π(1 − 2x/(W−1)) and latitude
// π(½ − y/(H−1)).
Vec3 latlong_texel_direction(LatLongConvention convention, int width, int height, int x, int y);

// When a LatLongGeometry computes its row factors: in the constructor, or row by row when asked
// (fill_rows), so that a projector computes each band's rows on the threads that project them.
enum class RowFactors { now, on_demand };

// The separable factors of the exact texel integrals, for one map size and order (0 … max_order).
class LatLongGeometry {
public:
    LatLongGeometry(int width, int height, int order, LatLongConvention convention = LatLongConvention::cells,
                    RowFactors rows = RowFactors::now);

    int width() const { return width_; }
    int height() const { return height_; }
    int order() const { return order_; }
    LatLongConvention convention() const { return convention_; }

    // ∫ t_m over column i, for m = −order … order: column_factors(m) points at W values (then zeros
    // up to column_stride(), so that vector loads past the last column read zeros).
    const double* column_factors(int m) const {
        return columns_.data() + static_cast<std::size_t>(m + order_) * column_stride_;
    }
    std::size_t column_stride() const { return column_stride_; }

    // Computes the row factors of rows [first, end) (RowFactors::on_demand). Each row's factors depend
    // on the row alone, with the bits the constructor gives them; calls on disjoint ranges may run
    // at once on different threads.
    void fill_rows(int first, int end);

    // ∫ Q_l^m(cos θ) sin θ dθ over row j, m ≥ 0 (after fill_rows for RowFactors::on_demand).
    double row_factor(int row, int l, int m) const {
        return rows_[static_cast<std::size_t>(row) * zonal_count_ + static_cast<std::size_t>(l * (l + 1) / 2 + m)];
    }

    // The exact integral of pole-frame Y_lm over texel (i, j).
    double texel_integral(int i, int j, int l, int m) const {
        return row_factor(j, l, m < 0 ? -m : m) * column_factors(m)[i];
    }

private:
    void edge_antiderivative(int edge, double* out) const;

    int width_, height_, order_;
    LatLongConvention convention_;
    std::size_t column_stride_;
    std::size_t zonal_count_;
    std::vector<double> columns_;
    std::vector<double> rows_;
    std::vector<double> fourier_;  // of Q_l^m(cos θ) sin θ, per zonal index
    bool gauss_rows_ = false;      // m ≥ 1 integrated by Gauss–Legendre on each row
    std::vector<double> gauss_nodes_, gauss_weights_;
};

}  // namespace shprobe
