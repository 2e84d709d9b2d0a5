#include <shprobe/bake.h>

#include <shprobe/cube.h>
#include <shprobe/disc.h>
#include <shprobe/error.h>
#include <shprobe/sha256.h>

#include "row_pool.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <future>
#include <limits>
#include <memory>
#include <numbers>
#include <thread>

namespace shprobe {

void validate(const BakeOptions& o) {
    if (o.order < 0 || o.order > max_bake_order)
        throw_usage("--order: " + std::to_string(o.order) + " is outside 0.." + std::to_string(max_bake_order));
    if (o.threads < 0 || o.threads > max_threads)
        throw_usage("--threads: " + std::to_string(o.threads) + " is outside 1.." + std::to_string(max_threads) + " (or 0 for every core)");
    if (!std::isfinite(o.frame.yaw_degrees)) throw_usage("--yaw: must be a finite number of degrees");
    if (o.nonfinite.policy == NonFinitePolicy::clamp &&
        !(std::isfinite(o.nonfinite.clamp_value) && o.nonfinite.clamp_value >= 0 && o.nonfinite.clamp_value <= std::numeric_limits<float>::max()))
        throw_usage("--nonfinite: clamp=V needs 0 <= V <= 3.4028235e38 (texels are 32-bit floats)");
    if (o.inputs.empty() && !o.lights) throw_usage("MAP: no input given (and no --lights for a lights-only bake)");
    if (o.keep < 0) throw_usage("--keep: must be 0 or more");
    if (!(std::isfinite(o.importance_c1) && std::isfinite(o.importance_c2) && o.importance_c1 >= 0 && o.importance_c2 >= 0))
        throw_usage("--importance-weights: expected two finite numbers >= 0");
    if (!std::isfinite(o.colour.exposure) || std::abs(o.colour.exposure) > 64) throw_usage("--exposure: must be a finite number of stops within -64..64");
    if (!(std::isfinite(o.colour.scale) && o.colour.scale > 0)) throw_usage("--scale: must be a finite number > 0");
    if (o.inputs.size() == 6 && o.layout != Layout::faces)
        throw_usage("six inputs are six cube faces only with --layout faces (in +X, -X, +Y, -Y, +Z, -Z order)");
    if (o.inputs.size() != 1 && o.inputs.size() != 6 && !o.inputs.empty())
        throw_usage("MAP: give one map, one path with a {face} placeholder, or six face files; got " + std::to_string(o.inputs.size()));
    if (o.layout == Layout::faces && o.inputs.size() == 1 && !has_face_placeholder(o.inputs[0]))
        throw_usage("--layout faces: give six face files, or one path with a {face} placeholder");
    if (o.inputs.empty() && o.layout != Layout::automatic) throw_usage("--layout: a lights-only bake reads no map");
    if (o.inputs.size() == 1 && has_face_placeholder(o.inputs[0]) && o.layout != Layout::automatic && o.layout != Layout::faces)
        throw_usage("--layout " + to_string(o.layout) + ": the input has a {face} placeholder, which names six face files");
    if (o.face_names && !(o.inputs.size() == 1 && has_face_placeholder(o.inputs[0])))
        throw_usage("--face-names: only with a path that has a {face} placeholder");
    bool transformed = false;
    for (const FaceTransform& t : o.face_transforms) {
        if (t.rotate_cw != 0 && t.rotate_cw != 90 && t.rotate_cw != 180 && t.rotate_cw != 270)
            throw_usage("--face-rotate: the angle must be 0, 90, 180 or 270");
        transformed = transformed || !t.is_identity();
    }
    if (o.measure_error && o.lights)
        throw_usage("--reference/--error-map/--measure-error: not with --lights (the reference integrates the map alone, not the analytical lights)");
    if (transformed && o.layout != Layout::automatic && !is_cube_layout(o.layout))
        throw_usage("--face-rotate/--face-flip: only for cube layouts, not --layout " + to_string(o.layout));
    if (o.max_error && !(std::isfinite(*o.max_error) && *o.max_error > 0))
        throw_usage("--max-error: must be a finite number > 0 (the irradiance error relative to the mean irradiance)");
    validate(o.window);
}

SHCoefficients canonical_to_output_frame(const SHCoefficients& canonical, const FrameOptions& frame) {
    return SHRotation(canonical.order, frame_matrix(frame)).apply(canonical);
}

SHCoefficients to_output_frame(const SHCoefficients& pole_frame, const FrameOptions& frame) {
    // canonical = Pᵀ · pole, output = M · canonical.
    const Mat3 t = frame_matrix(frame) * transpose(latlong_pole_from_canonical());
    return SHRotation(pole_frame.order, t).apply(pole_frame);
}

SHCoefficients project_latlong(const float* rgb, int width, int height, int order, int threads, const FrameOptions& frame,
                               LatLongConvention convention) {
    LatLongProjector projector(width, height, order, std::max(0, threads - 1), {NonFinitePolicy::error, 0}, convention);
    RowBand band;
    band.first_row = 0;
    band.rows = height;
    band.first_column = 0;
    band.end_column = width;
    band.channels = 3;
    band.row_stride = static_cast<std::size_t>(width) * 3;
    band.data = rgb;
    projector.project(band);
    return to_output_frame(projector.result().coefficients, frame);
}

namespace {

std::string format_number(double x) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", x);
    return b;
}

int resolve_threads(int requested) {
    if (requested > 0) return requested;
    return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

std::string texel_name(const TexelPosition& p, const std::vector<std::string>& channels) {
    const std::string ch = p.channel < static_cast<int>(channels.size()) ? channels[static_cast<std::size_t>(p.channel)] : std::to_string(p.channel);
    return "(" + std::to_string(p.x) + ", " + std::to_string(p.y) + ", " + ch + ")";
}

bool all_finite(const SHCoefficients& c) {
    for (const RGB& v : c.values)
        for (double x : v)
            if (!std::isfinite(x)) return false;
    return true;
}

const std::string overflow_message =
    "the SH coefficients (radiance, or irradiance = A_l * radiance) overflow a double; an intensity or colour is too large, or a "
    "light too close to the probe";

// One job in flight on a background thread (or none: run on the caller).
class Pipeline {
public:
    explicit Pipeline(bool background) : background_(background) {}
    ~Pipeline() {
        if (inflight_.valid()) inflight_.wait();
    }
    template <typename F>
    void submit(F&& job) {
        wait();
        if (background_)
            inflight_ = std::async(std::launch::async, std::forward<F>(job));
        else
            job();
    }
    void wait() {
        if (inflight_.valid()) inflight_.get();
    }

private:
    bool background_;
    std::future<void> inflight_;
};

struct Context {
    const BakeOptions& options;
    int threads;
    int internal_order;
    ReadOptions read;
    ColourConfig colour_config;
    std::string working_space;
    // Set with options.measure_error: each layout's bake creates the grid and adds every texel to it.
    std::optional<RadianceGridBuilder>* grid = nullptr;
    // Set with options.max_error: how the projection is coarsened, and the report.
    struct Coarsening* coarsening = nullptr;
    MaxErrorReport* max_error = nullptr;
};

// --max-error's state for one projection: a downsample of the streamed rows by `factor` (shprobe's
// area-weighted mean), or the data bound of the MIP level being read (`box`).
struct Coarsening {
    int factor = 1;
    std::optional<CoarseGeometry> geometry;
    std::optional<BoxLevelBound> box;
    double area_bound = 0;  // the downsampler's data bound, set when the projection ends
};

// A lat-long projection as stream_bands drives it: the projector itself, the projector behind a
// downsampler, or the projector with a MIP level's bound watching the rows.
class LatLongRows {
public:
    LatLongRows(const Context& ctx, int width, int height, LatLongConvention convention) : coarsening_(ctx.coarsening) {
        if (coarsening_ && coarsening_->factor > 1) {
            const int k = coarsening_->factor;
            coarse_.emplace(width / k, height / k, ctx.internal_order, 0, ctx.options.nonfinite, convention);
            downsampler_.emplace(*coarsening_->geometry, ctx.options.order, ctx.options.nonfinite, [this](const RowBand& b) { coarse_->project(b); },
                                 nullptr);
        } else {
            full_.emplace(width, height, ctx.internal_order, ctx.threads - 1, ctx.options.nonfinite, convention);
        }
    }
    void submit(const RowBand& band) {
        if (downsampler_) {
            downsampler_->add_latlong_band(band);
            return;
        }
        if (coarsening_ && coarsening_->box) coarsening_->box->add_latlong_band(band);
        full_->submit(band);
    }
    Projection result() {
        if (!downsampler_) return full_->result();
        downsampler_->finish();
        Projection p = coarse_->result();
        p.census = downsampler_->census();
        coarsening_->area_bound = downsampler_->relative();
        return p;
    }

private:
    Coarsening* coarsening_;
    std::optional<LatLongProjector> full_, coarse_;
    std::optional<AreaDownsampler> downsampler_;
};

// The same for cube faces.
class CubeRows {
public:
    CubeRows(const Context& ctx, int face_size, const std::array<Mat3, 6>& frames, CubeGrid grid) : coarsening_(ctx.coarsening) {
        if (coarsening_ && coarsening_->factor > 1) {
            coarse_.emplace(face_size / coarsening_->factor, ctx.internal_order, frames, grid, ctx.options.nonfinite);
            downsampler_.emplace(*coarsening_->geometry, ctx.options.order, ctx.options.nonfinite, nullptr,
                                 [this](int face, const RowBand& b) { coarse_->add_face_rows(face, b); });
        } else {
            full_.emplace(face_size, ctx.internal_order, frames, grid, ctx.options.nonfinite);
        }
    }
    void add_face_rows(int face, const RowBand& band) {
        if (downsampler_) {
            downsampler_->add_face_rows(face, band);
            return;
        }
        if (coarsening_ && coarsening_->box) coarsening_->box->add_face_rows(face, band);
        full_->add_face_rows(face, band);
    }
    const TexelCensus& face_census(int face) const { return downsampler_ ? downsampler_->face_census(face) : full_->face_census(face); }
    Projection result() {
        if (!downsampler_) return full_->result();
        downsampler_->finish();
        Projection p = coarse_->result();
        p.census = {};  // counts only, as CubeProjector::result() gives them
        for (int f = 0; f < 6; ++f) detail::add_census_counts(p.census, downsampler_->face_census(f));
        coarsening_->area_bound = downsampler_->relative();
        return p;
    }

private:
    Coarsening* coarsening_;
    std::optional<CubeProjector> full_, coarse_;
    std::optional<AreaDownsampler> downsampler_;
};

// The reference grid's view of a texel: the radiance the projector sees (non-finite values replaced as
// the policy says; under the error policy the bake fails anyway), grey as R = G = B, 0 outside the
// band's columns.
float finite_or_policy(float v, const NonFiniteOptions& o) {
    if (std::isfinite(v)) return v;
    if (o.policy != NonFinitePolicy::clamp || std::isnan(v)) return 0.0f;
    return static_cast<float>(v > 0 ? o.clamp_value : -o.clamp_value);
}

RGB band_texel(const RowBand& band, int x, int y, const NonFiniteOptions& o) {
    if (x < band.first_column || x >= band.end_column) return {0, 0, 0};
    const float* p = band.data + static_cast<std::size_t>(y - band.first_row) * band.row_stride +
                     static_cast<std::size_t>(x - band.first_column) * static_cast<std::size_t>(band.channels);
    if (band.channels == 1) {
        const double g = finite_or_policy(p[0], o);
        return {g, g, g};
    }
    return {finite_or_policy(p[0], o), finite_or_policy(p[1], o), finite_or_policy(p[2], o)};
}

// Adds the rows of a lat-long band to the grid, each texel at its centre with its exact solid angle.
void grid_latlong_band(RadianceGridBuilder& grid, const RowBand& band, const LatLongGeometry& g, const NonFiniteOptions& o) {
    const int w = g.width(), h = g.height();
    const double y00_inverse = 2 * std::sqrt(std::numbers::pi);  // Ω = ∫_texel 1 = ∫_texel Y00 / Y00
    for (int y = band.first_row; y < band.first_row + band.rows; ++y)
        for (int x = 0; x < w; ++x) {
            Vec3 d;
            if (g.convention() == LatLongConvention::cells) {
                d = latlong_direction((x + 0.5) / w, (y + 0.5) / h);
            } else {
                // Imf::LatLongMap: centres on a grid through the seam and the poles, longitude falling with x.
                const double phi = std::numbers::pi * (1 - 2.0 * x / (w - 1)), lat = std::numbers::pi * (0.5 - static_cast<double>(y) / (h - 1));
                d = {std::sin(phi) * std::cos(lat), std::sin(lat), std::cos(phi) * std::cos(lat)};
            }
            grid.add(d, g.texel_integral(x, y, 0, 0) * y00_inverse, band_texel(band, x, y, o));
        }
}

void grid_disc_band(RadianceGridBuilder& grid, const RowBand& band, int size, DiscMapping mapping, const NonFiniteOptions& o) {
    for (int j = band.first_row; j < band.first_row + band.rows; ++j)
        for (int i = 0; i < size; ++i) {
            const double omega = disc_texel_solid_angle(mapping, size, i, j);
            if (omega <= 0) continue;
            const double u = -1 + (2.0 * i + 1) / size, v = 1 - (2.0 * j + 1) / size;
            grid.add(disc_direction(mapping, u, v), omega, band_texel(band, i, j, o));
        }
}

// One face row (face-local, columns 0 … F−1) into the grid.
struct CubeGridRows {
    int size;
    CubeGrid grid_kind;
    std::vector<double> lines;
    CubeGridRows(int f, CubeGrid g) : size(f), grid_kind(g), lines(cube_grid_lines(f, g)) {}
    static double corner(double u, double v) { return std::atan2(u * v, std::sqrt(1 + u * u + v * v)); }
    void add(RadianceGridBuilder& grid, const Mat3& frame, const RowBand& face_band, int row, const NonFiniteOptions& o) const {
        const double v0 = lines[static_cast<std::size_t>(row)], v1 = lines[static_cast<std::size_t>(row) + 1];
        for (int a = 0; a < size; ++a) {
            const double u0 = lines[static_cast<std::size_t>(a)], u1 = lines[static_cast<std::size_t>(a) + 1];
            const double omega = corner(u1, v1) - corner(u0, v1) - corner(u1, v0) + corner(u0, v0);
            grid.add(cube_texel_direction(frame, size, grid_kind, a, row), omega, band_texel(face_band, a, row, o));
        }
    }
};

// Two bands in flight (one decoded while the other is projected), each with the file's floats and,
// for a grey file that needs converting, its RGB expansion.
using BandBuffers = std::array<std::vector<float>, 4>;

// The colour space of a file and the transform to the working space (told to the user when assumed).
struct FileColour {
    InputColour input;
    std::optional<ColourConversion> conversion;  // empty: the texels are left as read
};

FileColour file_colour(const Context& ctx, const ImageInfo& info) {
    FileColour fc;
    fc.input = input_colour(ctx.colour_config, info, ctx.options.colour);
    if (!fc.input.warning.empty() && ctx.options.warning) ctx.options.warning(fc.input.warning);
    if (ctx.options.note) ctx.options.note("colour: " + quote(info.path) + " is " + fc.input.name + " (" + fc.input.origin + ")");
    ColourConversion c(ctx.colour_config, fc.input, ctx.working_space);
    if (!c.is_identity()) fc.conversion = std::move(c);
    return fc;
}

// Converts band k's texels to the working space in place (a grey band into an RGB copy, since the
// working space's R, G, B of a grey need not be equal) and returns the band to project.
RowBand to_working_space(const FileColour& fc, RowBand band, BandBuffers& buffers, int k) {
    if (!fc.conversion || band.rows == 0) return band;
    const int width = band.end_column - band.first_column;
    std::vector<float>& raw = buffers[static_cast<std::size_t>(k % 2)];
    if (band.channels == 3) {
        float* data = raw.data() + (band.data - raw.data());
        fc.conversion->apply(data, width, band.rows, band.row_stride);
        return band;
    }
    std::vector<float>& rgb = buffers[static_cast<std::size_t>(2 + k % 2)];
    const std::size_t stride = static_cast<std::size_t>(width) * 3;
    rgb.resize(stride * static_cast<std::size_t>(band.rows));
    for (int y = 0; y < band.rows; ++y) {
        const float* src = band.data + static_cast<std::size_t>(y) * band.row_stride;
        float* dst = rgb.data() + static_cast<std::size_t>(y) * stride;
        for (int x = 0; x < width; ++x) dst[3 * x] = dst[3 * x + 1] = dst[3 * x + 2] = src[x];
    }
    fc.conversion->apply(rgb.data(), width, band.rows, stride);
    band.channels = 3;
    band.row_stride = stride;
    band.data = rgb.data();
    return band;
}

void check_cancelled(const Context& ctx, const std::string& path) {
    if (ctx.options.cancelled && ctx.options.cancelled()) throw Error(ExitCode::interrupted, "bake: " + quote(path) + ": interrupted");
}

// Tells (-v) what the reader decoded: the channels used of those in the file and the bytes of float
// texels handed out, counted band by band (other channels are never converted; an OpenEXR codec
// still inflates every channel of a compressed chunk, a cost shprobe cannot skip).
void note_decoded(const Context& ctx, const ImageInfo& info, std::uint64_t floats) {
    if (!ctx.options.note) return;
    std::string used;
    for (const std::string& c : info.channels_used) used += (used.empty() ? "" : ", ") + c;
    char mib[32];
    std::snprintf(mib, sizeof mib, "%.1f", static_cast<double>(floats) * sizeof(float) / 1048576.0);
    ctx.options.note("read: " + quote(info.path) + ": channels " + used + " of the file's " + std::to_string(info.file_channels.size()) + ": " +
                     mib + " MiB of float texels decoded");
}

void fail_nonfinite(const std::string& path, std::uint64_t count, const std::string& where) {
    throw_bad_input("read: " + quote(path) + ": " + std::to_string(count) + " non-finite texel value(s) (NaN or infinity), the first at texel " +
                    where + "; use --nonfinite zero or --nonfinite clamp=V to bake anyway");
}

// Streams every band of `source` through a row projector (LatLongProjector, DiscProjector), decoding
// band k+1 while band k is projected, and fails on non-finite texels under the error policy.
// `to_grid(band)`, when given, adds each band to the reference grid before it is projected.
template <typename Projector>
Projection stream_bands(const Context& ctx, ImageSource& source, const FileColour& fc, Projector& projector, BandBuffers& buffers,
                        const std::function<void(const RowBand&)>& to_grid = nullptr) {
    const ImageInfo& info = source.info();
    const int bands = source.band_count();
    std::uint64_t decoded = 0;
    for (int k = 0; k < bands; ++k) {
        check_cancelled(ctx, info.path);
        const RowBand band = to_working_space(fc, source.read_band(k, buffers[static_cast<std::size_t>(k % 2)]), buffers, k);
        decoded += buffers[static_cast<std::size_t>(k % 2)].size();
        if (to_grid) to_grid(band);
        projector.submit(band);
        if (ctx.options.progress) ctx.options.progress(static_cast<double>(k + 1) / bands);
    }
    Projection p = projector.result();
    note_decoded(ctx, info, decoded);
    if (p.census.nonfinite > 0 && ctx.options.nonfinite.policy == NonFinitePolicy::error)
        fail_nonfinite(info.path, p.census.nonfinite, texel_name(*p.census.first_nonfinite, info.channels_used));
    return p;
}

// The lat-long path: one file, streamed through the lat-long projector.
Projection bake_latlong(const Context& ctx, ImageSource& source, const FileColour& fc, SourceDescription& desc) {
    const ImageInfo& info = source.info();
    const std::string& path = info.path;
    desc.convention = info.envmap == "latlong" ? LatLongConvention::openexr : LatLongConvention::cells;
    if (info.width != 2 * info.height)
        throw_bad_input("read: " + quote(path) + ": " + std::to_string(info.width) + "x" + std::to_string(info.height) +
                        " is not a 2:1 lat-long map (width must be twice the height)");
    if (desc.convention == LatLongConvention::openexr && info.height < 2)
        throw_bad_input("read: " + quote(path) + ": an OpenEXR lat-long map needs at least 4x2 texels");
    if (desc.convention == LatLongConvention::openexr && ctx.options.note)
        ctx.options.note("layout: OpenEXR envmap attribute is latlong: using Imf::LatLongMap's mapping (+X left of +Z)");
    BandBuffers buffers;  // before the projector: it may still read them while unwinding
    LatLongRows projector(ctx, info.width, info.height, desc.convention);
    std::function<void(const RowBand&)> to_grid;
    std::optional<LatLongGeometry> solid_angles;
    if (ctx.grid) {
        const auto [gw, gh] = reference_grid_size(Layout::latlong, info.width, info.height, desc.convention == LatLongConvention::cells);
        ctx.grid->emplace(gw, gh);
        solid_angles.emplace(info.width, info.height, 0, desc.convention);
        to_grid = [&](const RowBand& band) { grid_latlong_band(**ctx.grid, band, *solid_angles, ctx.options.nonfinite); };
    }
    Projection p = stream_bands(ctx, source, fc, projector, buffers, to_grid);
    p.coefficients = to_output_frame(p.coefficients, ctx.options.frame);
    return p;
}

// Cube layouts stored in one image: bands of the image split into rows of the faces they cross.
Projection bake_cube_image(const Context& ctx, ImageSource& source, const FileColour& fc, SourceDescription& desc) {
    const ImageInfo& info = source.info();
    const CubeArrangement arr = cube_arrangement(desc.layout, info.width, info.height, info.path, ctx.options.face_transforms);
    if (info.data_x != 0 || info.data_y != 0 || info.data_width != info.width || info.data_height != info.height)
        throw_bad_input("read: " + quote(info.path) + ": a cube layout needs the data window to cover the whole image");
    desc.face_size = arr.face_size;
    desc.grid = arr.grid;
    std::array<Mat3, 6> frames{};
    for (const FaceRegion& r : arr.faces) frames[static_cast<std::size_t>(r.face)] = r.frame;
    desc.face_frames = frames;
    for (const BlankRegion& b : arr.blanks) desc.blanks.push_back({b.name, 0});

    BandBuffers buffers;  // before the pipeline, which drains on destruction
    CubeRows projector(ctx, arr.face_size, frames, arr.grid);
    std::optional<CubeGridRows> grid_rows;
    if (ctx.grid) {
        const auto [gw, gh] = reference_grid_size(desc.layout, info.width, info.height, false);
        ctx.grid->emplace(gw, gh);
        grid_rows.emplace(arr.face_size, arr.grid);
    }
    Pipeline pipeline(ctx.threads > 1);
    const int bands = source.band_count();
    std::uint64_t decoded = 0;
    for (int k = 0; k < bands; ++k) {
        check_cancelled(ctx, info.path);
        const RowBand band = to_working_space(fc, source.read_band(k, buffers[static_cast<std::size_t>(k % 2)]), buffers, k);
        decoded += buffers[static_cast<std::size_t>(k % 2)].size();
        if (grid_rows)
            for (int y = band.first_row; y < band.first_row + band.rows; ++y)
                for (const FaceRegion& r : arr.faces) {
                    if (y < r.y || y >= r.y + arr.face_size) continue;
                    RowBand fb = band;
                    fb.first_row = y - r.y;
                    fb.rows = 1;
                    fb.first_column = 0;
                    fb.end_column = arr.face_size;
                    fb.data = band.data + static_cast<std::size_t>(y - band.first_row) * band.row_stride + static_cast<std::size_t>(r.x) * band.channels;
                    grid_rows->add(**ctx.grid, r.frame, fb, y - r.y, ctx.options.nonfinite);
                }
        pipeline.submit([&, band] {
            // Row by row across the faces side by side, so that they share each row's geometry.
            for (int y = band.first_row; y < band.first_row + band.rows; ++y)
                for (const FaceRegion& r : arr.faces) {
                    if (y < r.y || y >= r.y + arr.face_size) continue;
                    RowBand fb;
                    fb.first_row = y - r.y;
                    fb.rows = 1;
                    fb.first_column = 0;
                    fb.end_column = arr.face_size;
                    fb.channels = band.channels;
                    fb.row_stride = band.row_stride;
                    fb.data = band.data + static_cast<std::size_t>(y - band.first_row) * band.row_stride + static_cast<std::size_t>(r.x) * band.channels;
                    projector.add_face_rows(r.face, fb);
                }
            for (std::size_t b = 0; b < arr.blanks.size(); ++b) {
                const BlankRegion& br = arr.blanks[b];
                const int r0 = std::max(band.first_row, br.y), r1 = std::min(band.first_row + band.rows, br.y + br.height);
                for (int y = r0; y < r1; ++y) {
                    const float* row = band.data + static_cast<std::size_t>(y - band.first_row) * band.row_stride + static_cast<std::size_t>(br.x) * band.channels;
                    for (int i = 0; i < br.width * band.channels; i += band.channels) {
                        bool nonzero = false;
                        for (int c = 0; c < band.channels; ++c) nonzero = nonzero || row[i + c] != 0.0f;
                        desc.blanks[b].nonzero_texels += nonzero ? 1 : 0;
                    }
                }
            }
        });
        if (ctx.options.progress) ctx.options.progress(static_cast<double>(k + 1) / bands);
    }
    pipeline.wait();
    note_decoded(ctx, info, decoded);
    Projection p = projector.result();
    if (p.census.nonfinite > 0 && ctx.options.nonfinite.policy == NonFinitePolicy::error) {
        std::optional<TexelPosition> first;
        for (const FaceRegion& r : arr.faces) {
            const auto& f = projector.face_census(r.face).first_nonfinite;
            if (!f) continue;
            const TexelPosition at{r.x + f->x, r.y + f->y, f->channel};
            if (!first || std::pair(at.y, at.x) < std::pair(first->y, first->x)) first = at;
        }
        fail_nonfinite(info.path, p.census.nonfinite, texel_name(*first, info.channels_used));
    }
    for (const BlankReport& b : desc.blanks)
        if (b.nonzero_texels > 0 && ctx.options.warning)
            ctx.options.warning(quote(info.path) + ": the " + b.region + " of the " + to_string(desc.layout) + " holds " +
                             std::to_string(b.nonzero_texels) + " non-zero texel(s); they are not part of any face and were ignored");
    p.coefficients = canonical_to_output_frame(p.coefficients, ctx.options.frame);
    return p;
}

// Angular probes and mirror balls: square images streamed through the disc projector.
Projection bake_disc(const Context& ctx, ImageSource& source, const FileColour& fc, SourceDescription& desc) {
    const ImageInfo& info = source.info();
    if (info.width != info.height)
        throw_bad_input("read: " + quote(info.path) + ": " + std::to_string(info.width) + "x" + std::to_string(info.height) + " is not square; an " +
                        to_string(desc.layout) + " image is N x N");
    const DiscMapping mapping = desc.layout == Layout::angular ? DiscMapping::angular : DiscMapping::mirrorball;
    BandBuffers buffers;  // before the projector: it may still read them while unwinding
    DiscProjector projector(info.width, ctx.internal_order, mapping, ctx.threads - 1, ctx.options.nonfinite);
    std::function<void(const RowBand&)> to_grid;
    if (ctx.grid) {
        const auto [gw, gh] = reference_grid_size(desc.layout, info.width, info.height, false);
        ctx.grid->emplace(gw, gh);
        to_grid = [&](const RowBand& band) { grid_disc_band(**ctx.grid, band, info.width, mapping, ctx.options.nonfinite); };
    }
    Projection p = stream_bands(ctx, source, fc, projector, buffers, to_grid);
    p.coefficients = canonical_to_output_frame(p.coefficients, ctx.options.frame);
    return p;
}

// --max-error on a plain (not mip-mapped) input: the largest downsample factor whose a priori bound
// is <= E (1: full resolution), recorded in the report.
std::optional<Coarsening> plan_downsample(const Context& ctx, const CellGrid& grid) {
    MaxErrorReport& rep = *ctx.max_error;
    const int k = choose_downsample_factor(grid, ctx.options.order, *ctx.options.max_error);
    if (k == 1) {
        rep.notes.push_back("no downsample factor (2 ... 64) has an a priori bound <= " + format_number(*ctx.options.max_error) +
                            " at this resolution: full resolution");
        return std::nullopt;
    }
    Coarsening c;
    c.factor = k;
    c.geometry.emplace(grid, k);
    rep.strategy = "downsample";
    rep.factor = k;
    rep.filter = "area-weighted mean";
    rep.a_priori_bound = a_priori_bound(*c.geometry, CoarseFilter::area, ctx.options.order, float_rounding());
    const CellGrid coarse = coarsened(grid, k);
    rep.projected_width = grid.cube ? coarse.face_size : coarse.width;
    rep.projected_height = grid.cube ? coarse.face_size : coarse.height;
    return c;
}

// After a downsampled projection: its data bound, which holds for any texels, is the bound. Above E
// (only possible with negative texels, which the a priori bound excludes) the caller bakes again at
// full resolution.
bool downsample_kept(const Context& ctx, const Coarsening& c) {
    MaxErrorReport& rep = *ctx.max_error;
    rep.data_bound = c.area_bound;
    if (c.area_bound <= *ctx.options.max_error) {
        rep.bound = c.area_bound;
        return true;
    }
    const std::string why = "the data bound of the x" + std::to_string(c.factor) + " downsample is " + format_number(c.area_bound) +
                            " > --max-error " + format_number(*ctx.options.max_error) +
                            " (negative texels: the a priori bound assumes none); baked again at full resolution";
    if (ctx.options.warning) ctx.options.warning(why);
    rep = MaxErrorReport{};
    rep.requested = *ctx.options.max_error;
    rep.notes.push_back(why);
    return false;
}

// --max-error by downsampling while streaming: `bake(context, first)` bakes with the plan's
// coarsening in `context` (or at full resolution without a plan), and again at full resolution when
// the downsample's data bound fails (first = false: the input has been read once already).
Projection bake_downsampled(const Context& ctx, const CellGrid& grid, SourceDescription& desc,
                            const std::function<Projection(const Context&, bool first)>& bake) {
    std::optional<Coarsening> plan = plan_downsample(ctx, grid);
    if (!plan) return bake(ctx, true);
    Context local = ctx;
    local.coarsening = &*plan;
    const SourceDescription before = desc;
    Projection p = bake(local, true);
    if (downsample_kept(ctx, *plan)) return p;
    desc = before;
    return bake(ctx, false);
}

// Six face files, one after the other.
Projection bake_face_files(const Context& ctx, const std::array<std::string, 6>& paths, SourceDescription& desc);

Projection bake_face_files_within_error(const Context& ctx, const std::array<std::string, 6>& paths, SourceDescription& desc) {
    // The face size, from the first face's header (bake_face_files checks the six agree).
    const int size = ImageSource::open(paths[0], ctx.read)->info().width;
    return bake_downsampled(ctx, CellGrid{true, 0, 0, size}, desc, [&](const Context& c, bool) { return bake_face_files(c, paths, desc); });
}

Projection bake_face_files(const Context& ctx, const std::array<std::string, 6>& paths, SourceDescription& desc) {
    std::array<std::unique_ptr<ImageSource>, 6> sources;
    int size = 0;
    for (int f = 0; f < 6; ++f) {
        sources[static_cast<std::size_t>(f)] = ImageSource::open(paths[static_cast<std::size_t>(f)], ctx.read);
        const ImageInfo& info = sources[static_cast<std::size_t>(f)]->info();
        if (info.width != info.height)
            throw_bad_input("read: " + quote(info.path) + ": face " + cube_face_names[static_cast<std::size_t>(f)] + " is " +
                            std::to_string(info.width) + "x" + std::to_string(info.height) + ", not square");
        if (f == 0) size = info.width;
        if (info.width != size)
            throw_bad_input("read: " + quote(info.path) + ": face " + cube_face_names[static_cast<std::size_t>(f)] + " is " +
                            std::to_string(info.width) + "x" + std::to_string(info.height) + " but face +X is " + std::to_string(size) +
                            "x" + std::to_string(size) + "; faces must all be the same size");
        if (info.data_x != 0 || info.data_y != 0 || info.data_width != info.width || info.data_height != info.height)
            throw_bad_input("read: " + quote(info.path) + ": a face needs its data window to cover the whole image");
    }
    std::array<FileColour, 6> colours;
    for (int f = 0; f < 6; ++f) colours[static_cast<std::size_t>(f)] = file_colour(ctx, sources[static_cast<std::size_t>(f)]->info());
    std::array<Mat3, 6> frames{};
    for (int f = 0; f < 6; ++f) {
        const FaceTransform& t = ctx.options.face_transforms[static_cast<std::size_t>(f)];
        frames[static_cast<std::size_t>(f)] = transformed_face_frame(standard_face_frame(f), t.rotate_cw, t.flip_x, t.flip_y);
    }
    desc.face_size = size;
    desc.face_frames = frames;
    BandBuffers buffers;
    CubeRows projector(ctx, size, frames, CubeGrid::cells);
    std::optional<CubeGridRows> grid_rows;
    if (ctx.grid) {
        const auto [gw, gh] = reference_grid_size(Layout::faces, size, size, false);
        ctx.grid->emplace(gw, gh);
        grid_rows.emplace(size, CubeGrid::cells);
    }
    Pipeline pipeline(ctx.threads > 1);
    int done = 0, total = 0;
    for (const auto& s : sources) total += s->band_count();
    for (int f = 0; f < 6; ++f) {
        ImageSource& src = *sources[static_cast<std::size_t>(f)];
        for (int k = 0; k < src.band_count(); ++k, ++done) {
            check_cancelled(ctx, src.info().path);
            const RowBand band = to_working_space(colours[static_cast<std::size_t>(f)], src.read_band(k, buffers[static_cast<std::size_t>(done % 2)]), buffers, done);
            if (grid_rows)
                for (int y = band.first_row; y < band.first_row + band.rows; ++y)
                    grid_rows->add(**ctx.grid, frames[static_cast<std::size_t>(f)], band, y, ctx.options.nonfinite);
            pipeline.submit([&projector, f, band] { projector.add_face_rows(f, band); });
            if (ctx.options.progress) ctx.options.progress(static_cast<double>(done + 1) / total);
        }
    }
    pipeline.wait();
    for (int f = 0; f < 6; ++f) {
        SourceFile sf;
        sf.path = paths[static_cast<std::size_t>(f)];
        sf.image = sources[static_cast<std::size_t>(f)]->info();
        sf.face = cube_face_names[static_cast<std::size_t>(f)];
        sf.colour = colours[static_cast<std::size_t>(f)].input;
        if (colours[static_cast<std::size_t>(f)].conversion) sf.conversion = colours[static_cast<std::size_t>(f)].conversion->description();
        desc.files.push_back(sf);
    }
    Projection p = projector.result();
    if (p.census.nonfinite > 0 && ctx.options.nonfinite.policy == NonFinitePolicy::error)
        for (int f = 0; f < 6; ++f)
            if (const auto& first = projector.face_census(f).first_nonfinite)
                fail_nonfinite(paths[static_cast<std::size_t>(f)], p.census.nonfinite,
                               texel_name(*first, sources[static_cast<std::size_t>(f)]->info().channels_used));
    p.coefficients = canonical_to_output_frame(p.coefficients, ctx.options.frame);
    return p;
}

// The layouts the bound covers: lat-long cells (not OpenEXR's Imf::LatLongMap grid, whose coarser
// levels do not nest) and cube faces with the cells grid (not OpenEXR's own cube).
std::optional<CellGrid> bounded_grid(const Context& ctx, const ImageInfo& info, const SourceDescription& desc) {
    if (desc.layout == Layout::latlong && info.envmap != "latlong" && info.width == 2 * info.height) return CellGrid{false, info.width, info.height, 0};
    if (is_cube_layout(desc.layout) && desc.layout != Layout::exr_cube) {
        const CubeArrangement arr = cube_arrangement(desc.layout, info.width, info.height, info.path, ctx.options.face_transforms);
        if (arr.grid == CubeGrid::cells) return CellGrid{true, 0, 0, arr.face_size};
    }
    return std::nullopt;
}

Projection bake_at_full_resolution(const Context& ctx, ImageSource& source, const FileColour& fc, SourceDescription& desc) {
    if (desc.layout == Layout::latlong) return bake_latlong(ctx, source, fc, desc);
    if (is_cube_layout(desc.layout)) return bake_cube_image(ctx, source, fc, desc);
    return bake_disc(ctx, source, fc, desc);
}

// The MIP levels that may be exact 2^l-fold box coarsenings of level 0 in the bound's sense: half or
// float data, and the coarsening nests (face size divisible). Each level's size is checked when it is
// opened (each must be exactly 2^-l of level 0, with a whole data window).
int candidate_mip_levels(const ImageInfo& info, const CellGrid& grid) {
    if (info.mip_levels < 2 || (info.pixel_type != "half" && info.pixel_type != "float")) return 0;
    int levels = 0;
    while (levels + 1 < info.mip_levels && levels + 1 <= 30 && coarsening_nests(grid, 1 << (levels + 1))) ++levels;
    return levels;
}

bool exact_level(const ImageInfo& level, const ImageInfo& full, int k) {
    return level.width * k == full.width && level.height * k == full.height && level.data_x == 0 && level.data_y == 0 &&
           level.data_width == level.width && level.data_height == level.height;
}

// --max-error for one image file (see max_error.h and the man page, MAX ERROR).
Projection bake_within_error(const Context& ctx, ImageSource& source, const FileColour& fc, SourceDescription& desc) {
    MaxErrorReport& rep = *ctx.max_error;
    const double limit = *ctx.options.max_error;
    const ImageInfo& info = source.info();
    const int order = ctx.options.order;
    const std::optional<CellGrid> grid = bounded_grid(ctx, info, desc);
    if (!grid) {
        rep.notes.push_back("no error bound for the " + to_string(desc.layout) +
                            (info.envmap.empty() ? std::string() : " (OpenEXR envmap " + info.envmap + ")") + " layout: full resolution");
        return bake_at_full_resolution(ctx, source, fc, desc);
    }
    const int levels = candidate_mip_levels(info, *grid);
    if (levels > 0) {
        const StorageRounding rounding = info.pixel_type == "half" ? half_rounding() : float_rounding();
        int a_priori_level = 0;
        std::vector<double> a_priori(static_cast<std::size_t>(levels) + 1, 0.0);
        for (int level = 1; level <= levels; ++level) {
            a_priori[static_cast<std::size_t>(level)] = a_priori_bound(CoarseGeometry(*grid, 1 << level), CoarseFilter::box, order, rounding);
            if (a_priori[static_cast<std::size_t>(level)] <= limit) a_priori_level = level;
        }
        for (int level = levels; level >= std::max(a_priori_level, 1); --level) {
            Coarsening c;
            c.geometry.emplace(*grid, 1 << level);
            c.box.emplace(*c.geometry, order, rounding);
            Context local = ctx;
            local.coarsening = &c;
            ReadOptions ro = ctx.read;
            ro.mip_level = level;
            std::unique_ptr<ImageSource> level_source = ImageSource::open(info.path, ro);
            if (!exact_level(level_source->info(), info, 1 << level)) {
                rep.notes.push_back("MIP level " + std::to_string(level) + " is " + std::to_string(level_source->info().width) + "x" +
                                    std::to_string(level_source->info().height) + ", not an exact 1/" + std::to_string(1 << level) +
                                    " of the map: not used");
                continue;
            }
            SourceDescription attempt = desc;
            Projection p = bake_at_full_resolution(local, *level_source, fc, attempt);
            MaxErrorAttempt tried{level, 1 << level, c.box->relative(), false};
            if (c.box->saw_negative()) {
                rep.levels_tried.push_back(tried);
                const std::string why = "MIP level " + std::to_string(level) +
                                        " has negative (or non-finite) texels, so the map has some: no bound from its levels; full resolution";
                if (ctx.options.warning) ctx.options.warning(quote(info.path) + ": " + why);
                rep.notes.push_back(why);
                return bake_at_full_resolution(ctx, source, fc, desc);
            }
            const bool accept = tried.data_bound <= limit || level == a_priori_level;
            tried.accepted = accept;
            rep.levels_tried.push_back(tried);
            if (!accept) continue;
            rep.strategy = "mip";
            rep.mip_level = level;
            rep.factor = 1 << level;
            rep.filter = "box mean (the file's MIP level)";
            rep.projected_width = grid->cube ? grid->face_size >> level : level_source->info().width;
            rep.projected_height = grid->cube ? grid->face_size >> level : level_source->info().height;
            rep.a_priori_bound = a_priori[static_cast<std::size_t>(level)];
            rep.data_bound = tried.data_bound;
            rep.bound = std::min(tried.data_bound, *rep.a_priori_bound);
            desc = attempt;
            if (grid->cube) desc.face_size = grid->face_size;
            return p;
        }
        rep.notes.push_back("no MIP level has a bound <= " + format_number(limit) + ": full resolution (level 0)");
        return bake_at_full_resolution(ctx, source, fc, desc);
    }
    if (info.mip_levels > 1)
        rep.notes.push_back("the file's MIP levels are not exact halvings of a float or half map: downsampled while streaming instead");
    return bake_downsampled(ctx, *grid, desc, [&](const Context& c, bool first) {
        if (first) return bake_at_full_resolution(c, source, fc, desc);
        std::unique_ptr<ImageSource> again = ImageSource::open(info.path, ctx.read);  // the source was read to its end
        return bake_at_full_resolution(c, *again, fc, desc);
    });
}

// The content hash, computed beside the decoding: stopped as soon as `stop` is set (the bake failed),
// so that a failure early in a huge or sparse file is reported at once, not after hashing it to the end.
std::string sha256_file_unless(const std::string& path, const std::atomic<bool>& stop) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
    if (!f) throw_bad_input("read: " + quote(path) + ": " + std::strerror(errno));
    Sha256 h;
    std::vector<unsigned char> buf(1 << 20);
    while (!stop.load()) {
        const std::size_t n = std::fread(buf.data(), 1, buf.size(), f.get());
        if (n > 0) h.update(buf.data(), n);
        if (n < buf.size()) {
            if (std::ferror(f.get())) throw_bad_input("read: " + quote(path) + ": " + std::strerror(errno));
            return Sha256::hex(h.finish());
        }
    }
    return "";
}

// Runs `work` while the hashes are computed beside it; when it throws, stops them and rethrows.
template <typename Work, typename Hashes>
auto beside_hashes(Work&& work, std::future<Hashes>& hashes, std::atomic<bool>& stop) {
    try {
        return work();
    } catch (...) {
        stop.store(true);
        try {
            hashes.wait();
        } catch (...) {
        }
        throw;
    }
}

// Replaces the stored coefficients by their windowed form, keeping the un-windowed ones in the
// report. `projected` is the un-windowed projection up to the internal order (lights folded in).
void apply_bake_window(BakeResult& result, const SHCoefficients& projected, const std::function<void(const std::string&)>& note) {
    const WindowOptions& options = result.options.window;
    const int order = result.radiance.order;
    WindowReport w;
    w.kind = options.kind;
    w.radiance = result.radiance;
    w.irradiance = result.irradiance;
    w.minimum = result.minimum;
    if (options.kind == WindowKind::sloan) {
        w.sloan = choose_sloan_window(result.radiance);
        w.parameter = w.sloan->lambda;
        note("window: sloan: " + w.sloan->note + " (" + std::to_string(w.sloan->evaluations) + " minimisations)");
    } else {
        w.parameter = resolved_window_parameter(options, order);
    }
    w.factors = window_factors(options.kind, w.parameter, order);
    w.change = window_change(projected, w.factors);
    result.radiance = apply_window(result.radiance, w.factors);
    result.irradiance = irradiance_from_radiance(result.radiance);
    result.minimum = minimum_irradiance(result.irradiance);
    result.window = std::move(w);
}

}  // namespace

std::vector<std::string> input_files(const BakeOptions& options) {
    std::vector<std::string> files;
    if (options.inputs.size() == 1 && has_face_placeholder(options.inputs[0])) {
        const FaceFiles ff = resolve_face_pattern(options.inputs[0], options.face_names);
        files.assign(ff.paths.begin(), ff.paths.end());
    } else {
        files = options.inputs;
    }
    if (options.lights) files.push_back(*options.lights);
    return files;
}

BakeResult bake(const BakeOptions& options) {
    validate(options);
    BakeResult result;
    result.options = options;
    result.options.progress = nullptr;
    result.options.cancelled = nullptr;
    result.options.note = nullptr;
    result.options.warning = nullptr;
    const int threads = resolve_threads(options.threads);
    // The colour configuration and the names first: a bad flag or config fails before anything is read.
    const ColourConfig colour_config = ColourConfig::load(options.colour.config_path, options.colour.config_origin.empty() ? "--ocio-config" : options.colour.config_origin);
    const std::string working = resolve_working_space(colour_config, options.colour.working_space);
    if (!options.colour.input_space.empty()) colour_config.resolve(options.colour.input_space, "--input-colorspace");
    ColourReport& colour = result.colour;
    colour.working = working;
    colour.working_origin = options.colour.working_space.empty() ? "default" : "--colorspace";
    colour.config = colour_config.is_builtin() ? std::string(builtin_config_name) : colour_config.path();
    colour.config_origin = colour_config.is_builtin() ? "built-in" : options.colour.config_origin.empty() ? "--ocio-config" : options.colour.config_origin;
    colour.config_sha256 = colour_config.sha256();
    colour.exposure = options.colour.exposure;
    colour.scale = options.colour.scale;
    colour.factor = options.colour.factor();
    Context ctx{options, threads, options.estimate_truncation ? std::min(max_order, std::max(options.order + 2, 8)) : options.order,
                options.read, colour_config, working};
    ctx.read.threads = threads;
    std::optional<RadianceGridBuilder> grid;
    if (options.measure_error || options.collect_radiance_grid) ctx.grid = &grid;
    if (options.max_error && !options.inputs.empty()) {
        result.max_error.emplace();
        result.max_error->requested = *options.max_error;
        ctx.max_error = &*result.max_error;
    }
    SourceDescription& desc = result.source;
    auto note = [&](const std::string& s) {
        if (options.note) options.note(s);
    };

    // The lights file is read first: a bad one fails before any image is decoded.
    std::optional<LightScene> scene;
    if (options.lights) scene = read_lights(*options.lights);

    Projection projection;
    std::vector<std::string> hashed;
    if (options.inputs.empty()) {
        desc.layout = Layout::none;
        desc.layout_reason = "no map: lights only";
        projection.coefficients = SHCoefficients(ctx.internal_order);
    } else if (options.inputs.size() == 6 || has_face_placeholder(options.inputs[0])) {
        desc.layout = Layout::faces;
        std::array<std::string, 6> paths;
        if (options.inputs.size() == 6) {
            std::copy(options.inputs.begin(), options.inputs.end(), paths.begin());
            desc.layout_reason = "--layout faces";
        } else {
            const FaceFiles ff = resolve_face_pattern(options.inputs[0], options.face_names);
            paths = ff.paths;
            desc.face_spelling = ff.spelling;
            desc.layout_reason = "{face} placeholder";
            note("layout: faces from " + quote(options.inputs[0]) + ", spelled " + ff.spelling);
        }
        hashed.assign(paths.begin(), paths.end());
        std::atomic<bool> stop{false};
        auto hashes = std::async(std::launch::async, [hashed, &stop] {
            std::vector<std::string> h;
            for (const std::string& p : hashed) h.push_back(sha256_file_unless(p, stop));
            return h;
        });
        projection = beside_hashes([&] { return ctx.max_error ? bake_face_files_within_error(ctx, paths, desc) : bake_face_files(ctx, paths, desc); },
                                   hashes, stop);
        const std::vector<std::string> h = hashes.get();
        for (std::size_t i = 0; i < desc.files.size(); ++i) desc.files[i].sha256 = h[i];
    } else {
        const std::string& path = options.inputs[0];
        std::unique_ptr<ImageSource> source = ImageSource::open(path, ctx.read);
        const ImageInfo& info = source->info();
        std::atomic<bool> stop{false};
        std::future<std::string> hash = std::async(std::launch::async, [path, &stop] { return sha256_file_unless(path, stop); });
        FileColour fc;
        projection = beside_hashes(
            [&] {
                if (options.layout == Layout::automatic) {
                    std::tie(desc.layout, desc.layout_reason) = detect_layout(info.width, info.height, info.envmap, path);
                } else {
                    desc.layout = options.layout;
                    desc.layout_reason = "--layout";
                    const bool contradicts = (info.envmap == "latlong" && desc.layout != Layout::latlong) ||
                                             (info.envmap == "cube" && desc.layout != Layout::exr_cube);
                    if (contradicts && !options.force_layout)
                        throw_bad_input("layout: " + quote(path) + ": --layout " + to_string(desc.layout) + " contradicts the file's OpenEXR envmap attribute (" +
                                        info.envmap + "); add --force-layout to override it");
                    if (desc.layout == Layout::exr_cube && info.envmap != "cube" && !options.force_layout)
                        throw_bad_input("layout: " + quote(path) + ": --layout exr-cube needs an OpenEXR file whose envmap attribute is cube; add --force-layout to read it so anyway");
                }
                note("layout: " + to_string(desc.layout) + " (" + desc.layout_reason + ")");
                fc = file_colour(ctx, info);
                if (ctx.max_error) return bake_within_error(ctx, *source, fc, desc);
                return bake_at_full_resolution(ctx, *source, fc, desc);
            },
            hash, stop);
        desc.files.push_back({path, hash.get(), info, "", fc.input, fc.conversion ? fc.conversion->description() : ""});
    }

    if (result.max_error && result.max_error->strategy == "full") {
        MaxErrorReport& rep = *result.max_error;
        const bool cube = is_cube_layout(desc.layout);
        rep.projected_width = cube ? desc.face_size : desc.files.front().image.width;
        rep.projected_height = cube ? desc.face_size : desc.files.front().image.height;
    }
    if (result.max_error) {
        const MaxErrorReport& rep = *result.max_error;
        note("max-error: " + rep.strategy + (rep.strategy == "mip" ? " level " + std::to_string(rep.mip_level) : "") +
             (rep.factor > 1 ? " x" + std::to_string(rep.factor) : "") + ", " + std::to_string(rep.projected_width) + "x" +
             std::to_string(rep.projected_height) + " projected, bound " + format_number(rep.bound) + " <= " + format_number(rep.requested));
        for (const std::string& n : rep.notes) note("max-error: " + n);
    }

    // Exposure and scale: the projection is linear, so scaling the map's coefficients (before the
    // lights are added) is scaling every texel, and exact in double.
    if (colour.factor != 1)
        for (RGB& v : projection.coefficients.values)
            for (double& x : v) x *= colour.factor;
    result.census = projection.census;
    result.frame_matrix = frame_matrix(options.frame);
    SHCoefficients& full = projection.coefficients;
    if (scene) {
        LightsReport report;
        FoldedLights folded = fold_lights(*scene, std::move(full), options.importance_c1, options.importance_c2, options.keep);
        full = std::move(folded.coefficients);
        report.ranking = std::move(folded.ranking);
        report.mean_irradiance = std::move(folded.mean_irradiance);
        report.scene = std::move(*scene);
        result.lights = std::move(report);
    }
    result.radiance = full.truncated(options.order);
    result.irradiance = irradiance_from_radiance(result.radiance);
    if (result.lights && !(all_finite(result.radiance) && all_finite(result.irradiance)))
        throw_bad_input("lights: " + quote(result.lights->scene.path) + ": the lights together: " + overflow_message);
    result.minimum = minimum_irradiance(result.irradiance);
    if (options.estimate_truncation) result.truncation = truncation_estimate(full, options.order);
    if (options.window.kind != WindowKind::none) apply_bake_window(result, full, note);
    if (grid) {
        result.radiance_grid = grid->finish();
        // The grid saw the texels before exposure and scale, as the projection did.
        if (colour.factor != 1)
            for (double& x : result.radiance_grid->rgb) x *= colour.factor;
        if (options.measure_error)
            result.reconstruction_error = measure_reconstruction_error(result.irradiance, result.frame_matrix, ReferenceIrradiance(*result.radiance_grid), threads);
    }
    return result;
}

}  // namespace shprobe
