// shprobe — the two disc layouts of a square N×N image: Debevec's angular light probe and the
// photographed mirror ball. Texel → direction, exact solid angle, and the integral of every SH basis
// function over every texel, accurate to rounding.
//
// Texel-space coordinates. u, v ∈ [−1, 1], u from the left edge of the image to the right, v UP
// (v = +1 at the top row). Texel (i, j) (column i from the left, row j from the top) is the cell
//     u ∈ [−1 + 2i/N, −1 + 2(i+1)/N],   v ∈ [1 − 2(j+1)/N, 1 − 2j/N].
// Only the unit disc r = √(u² + v²) ≤ 1 carries radiance. Texels outside it contribute nothing (and are
// not counted in the census); texels straddling the rim are weighted by the part of them inside.
// Directions are in the canonical frame of DESIGN.md (+X right, +Y up, +Z the centre of the image).
//
// DiscMapping::angular — Debevec's light-probe format, the input of Ramamoorthi & Hanrahan's prefilter.c:
//     θ = π r,  φ = atan2(v, u),  d = (sin θ cos φ, sin θ sin φ, cos θ);
// the centre is +Z, the rim −Z. Solid angle per unit image area: dω = π sin(π r)/r du dv
// (dω = sin θ dθ dφ, dθ = π dr, du dv = r dr dφ). It is π² at the centre and falls to 0 at the rim.
//
// DiscMapping::mirrorball — a chrome ball photographed from far away along +Z (an orthographic view from
// the viewer at +Z looking toward −Z). The point (u, v) of the ball's image has surface normal
// n = (u, v, √(1 − r²)); the view ray (0, 0, −1) reflects to
//     d = 2 (n·z) n − z = (2u√(1 − r²), 2v√(1 − r²), 1 − 2r²):
// the centre reflects back toward the viewer (+Z), the rim is −Z (the point straight behind the ball).
// In polar form θ = 2 arcsin r. Solid angle: with z = cos θ = 1 − 2r², dz = −4r dr, so
//     dω = |dz| dφ = 4 r dr dφ = 4 du dv:
// the orthographic mirror ball is an equal-area map (Lambert's azimuthal projection, scaled); the density
// is the constant 4 and integrates to 4·π = 4π over the disc. It is not singular at the rim — but the
// direction is: d_x, d_y carry √(1 − r²), so every Y_lm with odd m has a square-root branch along the
// rim, which the integration below treats explicitly.
//
// Texel integrals (DiscProjector, disc_texel_integrals). The image is piecewise constant, so every texel
// is weighted by ∫_texel Y_lm dω, integrated (not sampled) for every l ≤ order. A texel is one square
// cell, or k×k equal cells for maps under 8×8 (no cell is wider than 1/8 of the image), and each cell is
// integrated one of two ways:
//   * Inside the disc: tensor Gauss–Legendre in (u, v), n_u × n_v nodes per cell from an error model
//     (smooth part: the map size and the order; mirror ball: also the distance to the rim's branch line
//     along each axis), aiming at 1e-17 of the cell's integral. 1 − r² at a node comes from exact
//     integers (D² − U² − V² for the cell centre) so it keeps its digits next to the rim; angular cells
//     past r = ½ take sin πr, cos πr from 1 − r.
//   * Straddling the rim — and mirror-ball cells so close to it that Gauss–Legendre would need more than
//     12 nodes an axis: Green's theorem in the image plane. With F_lm(θ) = ∫_0^θ Q_l^|m|(cos t) sin t dt
//     (Y_lm = Q_l^|m|(cos θ) t_m(φ)), Y_lm dω = d[(F_lm(θ(r)) − F_lm(π)) t_m(φ) dφ], a form that vanishes
//     on the rim (and is smooth on every such cell: they never reach the centre), so the integral over
//     the clipped cell is a sum of line integrals along its clipped edges; the rim arcs contribute 0.
//     F_lm − F_lm(π) is closed form: the Fourier series of Q_l^|m|(cos t) sin t summed about the −Z pole
//     in small-angle forms (sin²(kψ/2), kψ − sin kψ). Each edge piece is integrated by Gauss–Legendre in
//     σ, its distance to where its line meets the rim — for the mirror ball in √σ, which removes that
//     branch point. Clipping is decided in exact integer arithmetic; 1 − r² = σ(2√(1 − c²) − σ) on the
//     line u (or v) = c keeps its digits at the rim.
// Accuracy, checked against an independent long-double quadrature: ≤ 4e-15 of a texel's scale
// (2/N)² ρ_max |Y|_max inside the disc, ≤ 1e-14 on the worst mirror-ball rim cells; solid angles to
// ~1e-15 of their own value. A constant map of 1 gives L00 = 2√π and every other coefficient 0 to
// ≲ 1e-15 relative, at any size and order.
// The right half of every row is the mirror image of the left (Y_lm(−x, y, z) = ±Y_lm(x, y, z)), so only
// the left half is integrated.
#pragma once

#include <shprobe/projection.h>
#include <shprobe/sh.h>

#include <memory>
#include <string>

namespace shprobe {

enum class DiscMapping { angular, mirrorball };
std::string to_string(DiscMapping mapping);  // "angular", "mirrorball"

// The canonical direction through texel-space point (u, v), v up. Points outside the disc (r > 1) are
// outside the layout; they are mapped as if r were clamped to 1 (−Z).
Vec3 disc_direction(DiscMapping mapping, double u, double v);

// dω / (du dv) at (u, v): π sin(π r)/r (angular), 4 (mirror ball); 0 outside the disc.
double disc_solid_angle_density(DiscMapping mapping, double u, double v);

// The solid angle of texel (i, j) of an N×N image: the part inside the disc, to ~1e-15 of its value (for
// rim slivers, of a thousandth of a full texel). Sums to 4π over the image.
double disc_texel_solid_angle(DiscMapping mapping, int size, int i, int j);

// ∫_texel Y_lm dω for every l ≤ order into out[0 .. (order+1)²), canonical frame — the numbers the
// projector multiplies the texel's radiance by (bit for bit). 0 ≤ order ≤ max_order.
void disc_texel_integrals(DiscMapping mapping, int size, int order, int i, int j, double* out);

// Projects a disc image streamed as bands of rows (RowBand, as for LatLongProjector: rows in order, at
// most one band in flight, columns outside [first_column, end_column) are zero). Each row is projected
// by one thread alone; rows are summed in row order with a compensated sum, so the result is
// bit-identical for any number of workers and any band height. The caller projects rows too while it
// waits for a band (as LatLongProjector); with 0 workers submit() projects on the caller before it
// returns. Per-row texel integrals are computed on the fly (one row's worth of memory
// per worker); no N²-sized table is built.
//
// Census: texels are counted when they intersect the disc (and lie in the band's data window). Texels
// outside the disc are ignored entirely, whatever they hold. Non-finite and negative channels of the
// counted texels are counted and handled as by RowKernel::project_row (NonFiniteOptions).
class DiscProjector {
public:
    DiscProjector(int size, int order, DiscMapping mapping, int workers, NonFiniteOptions nonfinite = {});
    ~DiscProjector();
    DiscProjector(const DiscProjector&) = delete;
    DiscProjector& operator=(const DiscProjector&) = delete;

    // Starts projecting a band; the band's memory must stay valid until the next wait() returns.
    void submit(const RowBand& band);
    // Waits for the band in flight (if any) and adds its rows to the sum.
    void wait();
    // Convenience: submit() and wait().
    void project(const RowBand& band);

    // Waits, then returns the sum so far, in the canonical frame.
    Projection result();

    int size() const;
    int order() const;
    DiscMapping mapping() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace shprobe
