// shprobe — cube-map layouts: six square faces, each integrated exactly in its own texels.
//
// Face-local frame. Every face is handled in the frame of its pixels *as stored*: u grows to the
// right along a pixel row, v grows down the rows, n points out of the face; a texel's direction is
// (u, v, 1)/√(1+u²+v²) in that frame, and a per-face orthogonal matrix R_f (det ±1) takes it to the
// canonical frame. Standard faces follow the OpenGL / KTX cube-map table (major axis, sc, tc; s and t
// from 0 at the face's left and top edges); a cross that stores a face rotated, OpenEXR's own cube
// orientation and the user's per-face overrides only change R_f.
//
// Exact texel integrals. A texel is a spherical quadrilateral bounded by four great-circle arcs (the
// grid lines u = const and v = const lie in planes through the centre). For l ≥ 1, Green's identity
// on the sphere with Δ Y_lm = −l(l+1) Y_lm turns the texel integral into one along its boundary:
//
//     ∫_texel Y_lm dω = −1/(l(l+1)) ∮ ∂Y_lm/∂ν ds,
//
// and along a great circle parametrised by its arc angle α, ∂Y_lm/∂ν is a trigonometric polynomial of
// degree l−1 in α — its Fourier coefficients follow exactly from 2K samples, and its antiderivative
// G(α) is closed form. Summing c_ij times the texel integrals over a face and reordering (summation by
// parts) leaves, for every grid vertex (i, j), the mixed difference of the four texels around it,
//     w_ij = c_{i−1,j−1} − c_{i,j−1} − c_{i−1,j} + c_{i,j}        (texels outside the face are 0),
// times G of the vertical and of the horizontal line through the vertex. So a face costs, per vertex,
// moments Σ_j w_ij (α, cos kα, sin kα) accumulated per grid line, and per grid line one contraction
// with its Fourier coefficients. l = 0 uses the exact solid angle (the corner function
// atan(uv/√(1+u²+v²))). Interior terms telescope exactly: a constant face reduces to its boundary,
// and the boundaries of neighbouring faces cancel, so the white furnace gives L00 = 2√π and zero
// elsewhere to rounding, at any face size, 1×1 included.
#pragma once

#include <shprobe/projection.h>
#include <shprobe/sh.h>

#include <array>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace shprobe {

// Face order everywhere: +X, −X, +Y, −Y, +Z, −Z.
inline constexpr int cube_face_count = 6;
extern const std::array<const char*, 6> cube_face_names;  // "+X", "-X", ...

// Where the texel edges of a face lie along u (and v).
enum class CubeGrid {
    cells,   // F cells of width 2/F (DESIGN.md)
    points,  // OpenEXR's Imf::CubeMap: pixel centres at −1 + 2a/(F−1), the edge texels half cells
};

// R_f for a face stored in the OpenGL / KTX orientation.
Mat3 standard_face_frame(int face);

// A square-symmetry applied to a stored face: the face as stored is the standard face turned
// `rotate_cw` degrees clockwise (0, 90, 180, 270), then mirrored left-right (flip_x) and/or top-bottom
// (flip_y). Returns R_f of the stored face.
Mat3 transformed_face_frame(const Mat3& standard, int rotate_cw, bool flip_x, bool flip_y);

// The canonical direction through the centre of texel (a, b) (column, row as stored) of a face.
Vec3 cube_texel_direction(const Mat3& frame, int size, CubeGrid grid, double a, double b);

// The exact solid angle of texel (a, b) of an F×F face.
double cube_texel_solid_angle(int size, CubeGrid grid, int a, int b);

// Grid-line coordinates u_0 = −1 < … < u_F = 1 of a face.
std::vector<double> cube_grid_lines(int size, CubeGrid grid);

// Projects the six faces. Rows of each face arrive in order (any band height, faces interleaved in
// any way); the result is the same bits for any arrival pattern and any number of workers. Not
// thread-safe: one caller at a time.
// The geometry of the face grid's vertices and texels (arc angles, 1/√(1+u²+v²), texel solid angles)
// is the same on every face, and the grid's mirror symmetries (u → −u, v → −v) give it all from the
// quarter with u, v ≤ 0: the projector computes that quarter once for all six faces and keeps it, at
// most 32 (⌊F/2⌋+1)² bytes for faces of F texels, when that is at most cube_geometry_table_bytes
// (faces up to 2287 texels); larger faces compute it again for each face and vertex row. Either way
// the result has the same bits.
inline constexpr std::size_t cube_geometry_table_bytes = std::size_t{40} << 20;
class CubeProjector {
public:
    // `workers` background threads project beside the caller (0: the caller alone).
    CubeProjector(int face_size, int order, const std::array<Mat3, 6>& frames, CubeGrid grid, NonFiniteOptions nonfinite = {},
                  int workers = 0);
    ~CubeProjector();
    CubeProjector(const CubeProjector&) = delete;
    CubeProjector& operator=(const CubeProjector&) = delete;

    // Rows [band.first_row, band.first_row + band.rows) of face `face`, in face-local coordinates:
    // band.first_column == 0 and band.end_column == face_size. TexelPosition in the census is
    // face-local; callers translate it. Projected before it returns (submit() and wait()).
    void add_face_rows(int face, const RowBand& band);

    // Rows of several faces at once (each face's rows in order), projected on the workers and the
    // caller: submit() starts them (after waiting for the ones in flight) and returns; their memory
    // must stay valid until the next submit(), wait() or result() returns.
    struct FaceRows {
        int face = 0;
        RowBand rows;
    };
    void submit(std::span<const FaceRows> bands);
    void wait();

    // Waits, then returns the sum. Every face must be complete. Coefficients are in the canonical frame.
    Projection result();

    // The census of each face so far, up to the last wait() (first non-finite texel in face-local
    // coordinates).
    const TexelCensus& face_census(int face) const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace shprobe
