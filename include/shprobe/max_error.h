// shprobe — `bake --max-error E`: project a coarser map (an area-weighted downsample, or a MIP level
// of the file) when a rigorous bound says its irradiance is within E of the full-resolution bake.
//
// The metric. For the order-N irradiance E(n) = Σ_l Â_l Σ_m c_lm Y_lm(n) (sh.h), the error of a coarse
// bake is   max over directions n and channels of |E_coarse(n) − E_full(n)| / Ē_full,
// where E_full is shprobe's exact per-texel integration of the full-resolution map (its texels are
// constant over their exact solid angles: that is what the map means) and Ē_full = Â_0 Y_00 c_00 its
// mean over the sphere.
//
// The bound. A coarse texel C covers the fine texels i ∈ C exactly (the grids nest: lat-long cells,
// cube faces with the cells grid), with solid angles ω_i, Ω_C = Σ ω_i, and a_i, a_C the mean over t_i,
// over C of the band-l vector Y_l = (Y_l,−l … Y_l,l). Two facts about Y_l carry everything:
//     |Y_l(ω)|  = y_l = √((2l+1)/(4π))                      (addition theorem),
//     |d/ds Y_l| ≤ G_l = √(l(l+1)(2l+1)/(8π))  along any great circle
// (Σ_m |∇Y_lm|² = l(l+1)(2l+1)/(4π) is rotation invariant, so each of the two tangent directions
// carries half of it). So |a_i − a_C| ≤ G_l · diam(C), the geodesic diameter of C.
//   * Area-weighted mean (shprobe's own downsample), L̄_C = Σ ω_i L_i / Ω_C: the error of band l is
//         Δc_l = Σ_C Σ_{i∈C} L_i ω_i (a_C − a_i) = Σ_C Σ_i (L_i − λ_C) ω_i (a_C − a_i)   for any λ_C
//     (Σ_i ω_i (a_C − a_i) = 0), so  |Δc_l| ≤ G_l Σ_C diam(C) · min(Σ_i |L_i| ω_i, Σ_i |L_i − L̄_C| ω_i),
//     whatever the signs of the texels; Δc_0 = 0 (the flux is kept exactly).
//   * Box mean (a MIP level, maketx's default filter), L̄_C = (1/n) Σ L_i over the n = k² fine texels:
//         Δc_l = Σ_C Σ_i L_i ((ω̄_C − ω_i) a_C + ω_i (a_C − a_i)),  ω̄_C = Ω_C / n,
//     so for L ≥ 0:  |Δc_l| ≤ Σ_C n L̄_C (y_l P_C + G_l Q_C),  P_C = max_i |ω̄_C − ω_i|,
//     Q_C = diam(C) · max_i ω_i — computed from the coarse texels alone. l = 0 is not exact here.
// Then |ΔE(n)| ≤ Σ_l Â_l |Δc_l| |Y_l(n)| = Σ_l Â_l y_l |Δc_l|, divided by a lower bound of Ē_full.
// A priori, for L ≥ 0 and before reading a texel: Σ_i L_i ω_i = Φ (the flux) and Ē_full = Φ/4, so the
// relative bound is 4 Σ_l Â_l y_l max_C [what multiplies L_i ω_i]: 4 κ_N max_C diam(C) for the area
// mean (κ_N = Σ_{l≥1} Â_l y_l G_l, 1.04 at order 2), tight for one very bright texel (a sun) in the
// widest coarse texel. Rounding of the coarse texels (float for shprobe's downsample, the file's half
// or float for a MIP level) adds ε Σ_C Ω_C |L̄_C| · max|K|, K the order-N irradiance kernel.
//
// Diameters: a lat-long cell [θ0, θ1] × Δφ by the path along a meridian and then a parallel,
// diam ≤ min(Δθ + max sin θ · min(Δφ, π), 2θ1, 2(π − θ0), π); a cube-face cell is geodesically convex
// (four great circles), and its diameter is the largest vertex-to-vertex angle when that is below
// 90° (then every vertex lies in the convex cone of that half-angle about any point of the cell),
// else at most twice the largest centre-to-vertex angle.
#pragma once

#include <shprobe/image_source.h>
#include <shprobe/projection.h>
#include <shprobe/sh.h>

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace shprobe {

// A fine grid the bound covers: a W×H lat-long map with cells (W = 2H), or cube faces F×F with the
// cells grid (every face alike in its own frame).
struct CellGrid {
    bool cube = false;
    int width = 0, height = 0;  // lat-long
    int face_size = 0;          // cube
};

// Whether a k-fold coarsening of the grid nests (k divides the rows, and the face size).
bool coarsening_nests(const CellGrid& fine, int k);
CellGrid coarsened(const CellGrid& fine, int k);

enum class CoarseFilter {
    area,  // Σ ω_i L_i / Ω_C: shprobe's own downsample
    box,   // (1/n) Σ L_i: a MIP level as maketx (--filter box, its default) makes it
};

// G_l and y_l above; κ_N; max|K| = Σ_l Â_l (2l+1)/(4π).
double band_gradient_bound(int l);
double band_norm(int l);
double irradiance_gradient_constant(int order);
double irradiance_kernel_max(int order);

// The per-coarse-texel geometry of a k-fold coarsening. Coarse texels are indexed by coarse row for
// a lat-long map (every column of a row alike) and by a + b·F' within a face for cube faces.
class CoarseGeometry {
public:
    CoarseGeometry(const CellGrid& fine, int k);
    const CellGrid& fine() const { return fine_; }
    const CellGrid& coarse() const { return coarse_; }
    int factor() const { return k_; }
    int texel_count() const { return static_cast<int>(diameter_.size()); }
    double diameter(int t) const { return diameter_[static_cast<std::size_t>(t)]; }
    double solid_angle(int t) const { return solid_angle_[static_cast<std::size_t>(t)]; }  // Ω_C
    double spread(int t) const { return spread_[static_cast<std::size_t>(t)]; }            // P_C
    double largest_fine(int t) const { return largest_[static_cast<std::size_t>(t)]; }     // max_i ω_i
    double smallest_fine(int t) const { return smallest_[static_cast<std::size_t>(t)]; }   // min_i ω_i

private:
    CellGrid fine_, coarse_;
    int k_;
    std::vector<double> diameter_, solid_angle_, spread_, largest_, smallest_;
};

// Rounding of the coarse texels: |stored − exact| ≤ relative·|exact| + absolute.
struct StorageRounding {
    double relative = 0, absolute = 0;
};
StorageRounding float_rounding();
StorageRounding half_rounding();  // normal halves: the a priori bound assumes no subnormal texels

// The a priori relative bound (L ≥ 0, data-independent) for a k-fold coarsening with that filter.
double a_priori_bound(const CoarseGeometry& g, CoarseFilter filter, int order, const StorageRounding& rounding);

// The data bound of a box-filtered coarse map (a MIP level), from its own texels (working space).
// Valid when the full-resolution map is non-negative; a negative coarse texel proves it is not, and
// makes relative() infinite.
class BoxLevelBound {
public:
    // Keeps a reference to g, which must outlive the bound (a temporary is refused).
    BoxLevelBound(const CoarseGeometry& g, int order, StorageRounding rounding);
    BoxLevelBound(CoarseGeometry&&, int, StorageRounding) = delete;
    // Rows of the coarse lat-long map / rows of one coarse face (face-local, as CubeProjector takes).
    void add_latlong_band(const RowBand& band);
    void add_face_rows(int face, const RowBand& band);
    bool saw_negative() const { return negative_; }
    double relative() const;  // max over channels; +inf when it cannot be bounded

private:
    void add_texel(int t, const float* v, int channels);
    const CoarseGeometry& g_;
    int order_;
    StorageRounding rounding_;
    bool negative_ = false;
    RGB spread_sum_{}, width_sum_{}, stored_sum_{}, flux_{};
};

// shprobe's streamed area-weighted downsample: takes fine rows in order (any band height), applies
// the non-finite policy and counts the census on the fine texels, and hands each finished coarse row
// (one RowBand of one coarse row, RGB floats) to `sink`; accumulates the data bound, which holds for
// texels of any sign.
class AreaDownsampler {
public:
    using LatLongSink = std::function<void(const RowBand&)>;
    using FaceSink = std::function<void(int face, const RowBand&)>;
    // Keeps a reference to g, which must outlive the downsampler (a temporary is refused).
    AreaDownsampler(const CoarseGeometry& g, int order, NonFiniteOptions nonfinite, LatLongSink latlong_sink, FaceSink face_sink);
    AreaDownsampler(CoarseGeometry&&, int, NonFiniteOptions, LatLongSink, FaceSink) = delete;
    ~AreaDownsampler();
    AreaDownsampler(const AreaDownsampler&) = delete;
    AreaDownsampler& operator=(const AreaDownsampler&) = delete;

    void add_latlong_band(const RowBand& band);
    void add_face_rows(int face, const RowBand& band);  // face-local rows, columns 0 … F−1
    // Flushes the last blocks; call once, after the last band.
    void finish();

    const TexelCensus& census() const { return census_; }  // of the fine texels (lat-long coordinates)
    const TexelCensus& face_census(int face) const { return face_census_[static_cast<std::size_t>(face)]; }
    double relative() const;  // max over channels; +inf when the mean irradiance is not positive

private:
    struct Block {
        int block_row = -1;           // coarse row being gathered (−1: none)
        std::vector<float> rows;      // k fine rows, RGB
    };
    void add_rows(Block& b, int face, const RowBand& band, int fine_width, TexelCensus& census);
    void flush(Block& b, int face);
    const CoarseGeometry& g_;
    int order_;
    NonFiniteOptions nonfinite_;
    LatLongSink latlong_sink_;
    FaceSink face_sink_;
    Block latlong_;
    std::array<Block, 6> faces_;
    std::vector<float> out_;
    std::vector<double> omega_;  // the solid angles of the block being flushed
    TexelCensus census_;
    std::array<TexelCensus, 6> face_census_{};
    RGB width_sum_{}, stored_sum_{}, flux_{};
};

// What --max-error chose, for the result document.
struct MaxErrorAttempt {
    int mip_level = 0;
    int factor = 1;
    double data_bound = 0;  // +inf: not bounded (negative texels)
    bool accepted = false;
};

struct MaxErrorReport {
    double requested = 0;
    std::string strategy = "full";  // "full", "downsample", "mip"
    int factor = 1;                 // linear factor against the full resolution
    int mip_level = 0;
    std::string filter;             // "area-weighted mean", "box mean (MIP level)", "" for full
    int projected_width = 0, projected_height = 0;  // the map (lat-long) or face (cube) projected
    std::optional<double> a_priori_bound;  // of the chosen factor
    std::optional<double> data_bound;
    double bound = 0;                      // the bound that holds for the result
    std::vector<MaxErrorAttempt> levels_tried;  // MIP levels read, coarsest first
    std::vector<std::string> notes;
};

// The largest k ∈ {1, 2, 4, … 64} whose a priori bound (area mean) is ≤ max_error and that nests.
int choose_downsample_factor(const CellGrid& fine, int order, double max_error);

// ---------------------------------------------------------------------------------------------
// The strategy of `bake --max-error E`: plan what to project, project it, accept or try again.
//
//   1. A layout the bound does not cover (no CellGrid): the full resolution.
//   2. A mip-mapped half or float file whose levels nest: its levels from the coarsest down to the
//      one whose a priori bound is ≤ E, each read and accepted when its data bound is ≤ E (the
//      a priori level always is); a negative texel in a level means the map has some, and no level's
//      bound holds: the full resolution. No level accepted: the full resolution.
//   3. Otherwise the coarsest downsample factor whose a priori bound is ≤ E, downsampled while the
//      map streams; its data bound (which holds for texels of any sign) must be ≤ E too, else the
//      map is projected again at full resolution.

// How one pass over the map projects it.
struct Coarsening {
    enum class Kind { full, downsample, mip };
    Kind kind = Kind::full;
    int factor = 1;                          // linear, against the full resolution
    int mip_level = 0;                       // mip: the file's level read
    std::optional<CoarseGeometry> geometry;  // downsample, mip
    StorageRounding rounding;                // mip: of the level's stored texels
};

// What the strategy knows of a map before any pass.
struct MaxErrorMap {
    std::string path;              // for messages
    std::optional<CellGrid> grid;  // the fine grid the bound covers; none: the layout has no bound
    std::string layout;            // named in the note when there is no bound, e.g. "angular"
    int width = 0, height = 0;     // what a full-resolution pass projects: the map, or one cube face
    int image_width = 0, image_height = 0;  // of the file (its MIP levels are fractions of it)
    int mip_levels = 1;            // in the file (1 for face files)
    std::string pixel_type;        // of the file's texels: "half", "float", …
};

// A pass's data bound: a MIP level's box bound (saw_negative: a coarse texel was negative or not
// finite, the bound is +inf), a downsample's area bound, 0 at full resolution.
struct PassBound {
    double data_bound = 0;
    bool saw_negative = false;
};

// The passes the bake runs for the strategy.
class MaxErrorPasses {
public:
    virtual ~MaxErrorPasses() = default;
    // The header of MIP level `level` (a pass at that level may follow).
    virtual ImageInfo level(int level) = 0;
    // Projects the whole map once with `coarsening`.
    virtual PassBound project(const Coarsening& coarsening) = 0;
};

// Runs the strategy above for `limit` and returns what it chose; the last pass it ran is the one the
// report describes. `warning` hears what the user should (a bound that failed, one line each).
MaxErrorReport project_within_error(double limit, int order, const MaxErrorMap& map, MaxErrorPasses& passes,
                                    const std::function<void(const std::string&)>& warning);

// One line: what was projected and the bound, e.g. "downsample x4, 256x128 projected, bound 0.0123 <= 0.02".
std::string summary(const MaxErrorReport& report);

}  // namespace shprobe
