#include <shprobe/reconstruct.h>

#include <shprobe/directions.h>
#include <shprobe/error.h>
#include <shprobe/latlong.h>

#include "parallel.h"
#include "testing.h"
#include "texel_sums.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <ostream>

namespace shprobe {

namespace {

constexpr double pi = std::numbers::pi;

double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// Canonical direction at longitude φ and latitude λ (DESIGN.md).
Vec3 direction_at(double phi, double lat) { return {std::sin(phi) * std::cos(lat), std::sin(lat), std::cos(phi) * std::cos(lat)}; }

}  // namespace

std::string to_string(MapPixelType t) { return t == MapPixelType::half ? "half" : "float"; }

Layout parse_map_layout(const std::string& name, const std::string& flag) {
    for (Layout l : {Layout::latlong, Layout::hcross, Layout::vcross, Layout::hstrip, Layout::vstrip, Layout::faces, Layout::exr_cube})
        if (name == to_string(l)) return l;
    throw_usage(flag + ": unknown layout " + quote(name) + " (layouts: latlong, hcross, vcross, hstrip, vstrip, faces, exr-cube)");
}

void parse_map_size(const std::string& text, const std::string& flag, MapSpec& spec) {
    auto number = [&](const std::string& s) {
        if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
            throw_usage(flag + ": expected N or WxH (whole numbers), got " + quote(text));
        return std::atoi(s.c_str());
    };
    const std::size_t x = text.find('x');
    if (spec.layout == Layout::latlong) {
        const int w = number(text.substr(0, x));
        const int h = x == std::string::npos ? w / 2 : number(text.substr(x + 1));
        if (w < 2 || w % 2 != 0 || h * 2 != w || w > max_map_width)
            throw_usage(flag + ": a lat-long map is W x W/2 with W even, 2 to " + std::to_string(max_map_width) + "; got " + quote(text));
        spec.width = w;
        spec.height = h;
        return;
    }
    if (x != std::string::npos)
        throw_usage(flag + ": a cube layout takes one number, the face size; got " + quote(text));
    const int f = number(text);
    const int min_face = spec.layout == Layout::exr_cube ? 2 : 1;
    if (f < min_face || f > max_map_face_size)
        throw_usage(flag + ": the face size must be " + std::to_string(min_face) + " to " + std::to_string(max_map_face_size) + ", got " + quote(text));
    spec.face_size = f;
}

MapPixelType parse_map_pixel_type(const std::string& name, const std::string& flag) {
    if (name == "float") return MapPixelType::float32;
    if (name == "half") return MapPixelType::half;
    throw_usage(flag + ": expected half or float, got " + quote(name));
}

MapGeometry::MapGeometry(const MapSpec& spec) : spec_(spec) {
    const int f = spec.face_size;
    switch (spec.layout) {
        case Layout::latlong: planes_.push_back({"", spec.width, spec.height}); return;
        case Layout::faces:
            for (int i = 0; i < 6; ++i) planes_.push_back({cube_face_names[static_cast<std::size_t>(i)], f, f});
            return;
        case Layout::hcross: planes_.push_back({"", 4 * f, 3 * f}); break;
        case Layout::vcross: planes_.push_back({"", 3 * f, 4 * f}); break;
        case Layout::hstrip: planes_.push_back({"", 6 * f, f}); break;
        case Layout::vstrip:
        case Layout::exr_cube: planes_.push_back({"", f, 6 * f}); break;
        default: throw Error(ExitCode::internal, "MapGeometry: not an output layout: " + to_string(spec.layout));
    }
    cube_ = cube_arrangement(spec.layout, planes_[0].width, planes_[0].height, "(output map)");
}

bool MapGeometry::direction(int plane, int x, int y, Vec3& out) const {
    switch (spec_.layout) {
        case Layout::latlong: out = latlong_direction((x + 0.5) / spec_.width, (y + 0.5) / spec_.height); return true;
        case Layout::faces: out = cube_texel_direction(standard_face_frame(plane), spec_.face_size, CubeGrid::cells, x, y); return true;
        default:
            for (const FaceRegion& r : cube_.faces)
                if (x >= r.x && x < r.x + cube_.face_size && y >= r.y && y < r.y + cube_.face_size) {
                    out = cube_texel_direction(r.frame, cube_.face_size, cube_.grid, x - r.x, y - r.y);
                    return true;
                }
            return false;
    }
}

std::vector<std::vector<RGB>> sample_map(const MapSpec& spec, const DirectionFunction& f, int threads, const std::function<bool()>& cancelled) {
    return sample_map_rows(
        spec,
        [&](std::span<const Vec3> d, std::span<RGB> out) {
            for (std::size_t i = 0; i < d.size(); ++i) out[i] = f(d[i]);
        },
        threads, cancelled);
}

std::vector<std::vector<RGB>> sample_map_rows(const MapSpec& spec, const DirectionRowFunction& f, int threads, const std::function<bool()>& cancelled) {
    const MapGeometry g(spec);
    std::vector<std::vector<RGB>> out(static_cast<std::size_t>(g.plane_count()));
    int rows = 0;
    for (int p = 0; p < g.plane_count(); ++p) {
        out[static_cast<std::size_t>(p)].assign(static_cast<std::size_t>(g.width(p)) * static_cast<std::size_t>(g.height(p)), RGB{0, 0, 0});
        rows += g.height(p);
    }
    detail::parallel_for(rows, detail::resolve_threads(threads), [&](int r) {
        if (cancelled && cancelled()) throw Error(ExitCode::interrupted, "maps: interrupted");
        int p = 0;
        while (r >= g.height(p)) r -= g.height(p++);
        std::vector<RGB>& plane = out[static_cast<std::size_t>(p)];
        std::vector<Vec3> directions;
        std::vector<int> columns;
        for (int x = 0; x < g.width(p); ++x) {
            Vec3 d;
            if (!g.direction(p, x, r, d)) continue;
            directions.push_back(d);
            columns.push_back(x);
        }
        std::vector<RGB> values(directions.size());
        f(directions, values);
        for (std::size_t i = 0; i < values.size(); ++i)
            plane[static_cast<std::size_t>(r) * static_cast<std::size_t>(g.width(p)) + static_cast<std::size_t>(columns[i])] = values[i];
    });
    return out;
}

EnvironmentMap to_map(const MapSpec& spec, const std::vector<std::vector<RGB>>& samples) {
    const MapGeometry g(spec);
    EnvironmentMap map;
    map.spec = spec;
    for (int p = 0; p < g.plane_count(); ++p) {
        MapPlane plane{g.face(p), g.width(p), g.height(p), {}};
        const std::vector<RGB>& s = samples.at(static_cast<std::size_t>(p));
        plane.rgb.reserve(s.size() * 3);
        for (const RGB& v : s)
            for (double c : v) plane.rgb.push_back(static_cast<float>(c));
        map.planes.push_back(std::move(plane));
    }
    return map;
}

EnvironmentMap irradiance_map(const SHCoefficients& irradiance, const Mat3& frame, const MapSpec& spec, int threads,
                              const std::function<bool()>& cancelled) {
    return to_map(spec, sample_map(spec, [&](const Vec3& d) { return evaluate(irradiance, frame * d); }, threads, cancelled));
}

// ---------------------------------------------------------------------------------------------
// The reference

std::pair<int, int> reference_grid_size(Layout layout, int width, int height, bool cells_latlong) {
    if (layout == Layout::latlong && cells_latlong && width < reference_grid_width && width == 2 * height) return {width, height};
    return {reference_grid_width, reference_grid_width / 2};
}

RadianceGridBuilder::RadianceGridBuilder(int width, int height)
    : width_(width),
      height_(height),
      weighted_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3, 0.0),
      weight_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0.0) {}

// Cell edges as in DESIGN.md: φ = atan2(x, z) ∈ [−π, π] from the left, latitude from the top.
double RadianceGridBuilder::column_position(const Vec3& d) const { return (std::atan2(d.x, d.z) / (2 * pi) + 0.5) * width_; }

int RadianceGridBuilder::column_of(double position) const { return std::clamp(static_cast<int>(std::floor(position)), 0, width_ - 1); }

int RadianceGridBuilder::row_of(const Vec3& d) const {
    const double lat = std::asin(std::clamp(d.y, -1.0, 1.0));
    return std::clamp(static_cast<int>(std::floor((0.5 - lat / pi) * height_)), 0, height_ - 1);
}

void RadianceGridBuilder::add_to_cell(int i, int j, double solid_angle, const RGB& radiance) {
    const std::size_t cell = static_cast<std::size_t>(j) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(i);
    weight_[cell] += solid_angle;
    for (std::size_t c = 0; c < 3; ++c) weighted_[cell * 3 + c] += radiance[c] * solid_angle;
}

void RadianceGridBuilder::add(const Vec3& d, double solid_angle, const RGB& radiance) {
    if (!(solid_angle > 0)) return;
    add_to_cell(column_of(column_position(d)), row_of(d), solid_angle, radiance);
}

RadianceGrid RadianceGridBuilder::finish() const {
    RadianceGrid g{width_, height_, std::vector<double>(weighted_.size(), 0.0)};
    std::vector<char> filled(weight_.size(), 0);
    for (std::size_t cell = 0; cell < weight_.size(); ++cell)
        if (weight_[cell] > 0) {
            filled[cell] = 1;
            for (std::size_t c = 0; c < 3; ++c) g.rgb[cell * 3 + c] = weighted_[cell * 3 + c] / weight_[cell];
        }
    auto row_has = [&](int j) {
        for (int i = 0; i < width_; ++i)
            if (filled[static_cast<std::size_t>(j * width_ + i)]) return true;
        return false;
    };
    // Rows from the equator outward, so that an empty row copies one already complete.
    std::vector<int> order;
    for (int k = 0; k < height_; ++k) order.push_back(k);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return std::abs(2 * a + 1 - height_) < std::abs(2 * b + 1 - height_); });
    std::vector<char> complete(static_cast<std::size_t>(height_), 0);
    for (int j : order) {
        const std::size_t base = static_cast<std::size_t>(j) * static_cast<std::size_t>(width_);
        if (!row_has(j)) {
            const int toward = 2 * j + 1 < height_ ? j + 1 : j - 1;
            if (toward >= 0 && toward < height_ && complete[static_cast<std::size_t>(toward)]) {
                const std::size_t from = static_cast<std::size_t>(toward) * static_cast<std::size_t>(width_);
                std::copy(g.rgb.begin() + static_cast<std::ptrdiff_t>(from * 3), g.rgb.begin() + static_cast<std::ptrdiff_t>((from + width_) * 3),
                          g.rgb.begin() + static_cast<std::ptrdiff_t>(base * 3));
            }
            complete[static_cast<std::size_t>(j)] = 1;
            continue;
        }
        for (int i = 0; i < width_; ++i) {
            if (filled[base + static_cast<std::size_t>(i)]) continue;
            for (int dist = 1; dist <= width_ / 2; ++dist) {
                const int a = ((i - dist) % width_ + width_) % width_, b = (i + dist) % width_;
                const bool fa = filled[base + static_cast<std::size_t>(a)] != 0, fb = filled[base + static_cast<std::size_t>(b)] != 0;
                if (!fa && !fb) continue;
                for (std::size_t c = 0; c < 3; ++c) {
                    const double va = g.rgb[(base + static_cast<std::size_t>(a)) * 3 + c], vb = g.rgb[(base + static_cast<std::size_t>(b)) * 3 + c];
                    g.rgb[(base + static_cast<std::size_t>(i)) * 3 + c] = fa && fb ? 0.5 * (va + vb) : fa ? va : vb;
                }
                break;
            }
        }
        // Only texel-filled cells were read above, so the fill does not depend on the scan order.
        complete[static_cast<std::size_t>(j)] = 1;
    }
    return g;
}

namespace {

// A texel of a band as the projector sees it (see add_latlong_band).
RGB band_texel(const RowBand& band, int x, int y, const NonFiniteOptions& o) {
    if (x < band.first_column || x >= band.end_column) return {0, 0, 0};
    const float* p = band.data + static_cast<std::size_t>(y - band.first_row) * band.row_stride +
                     static_cast<std::size_t>(x - band.first_column) * static_cast<std::size_t>(band.channels);
    auto value = [&](float v) -> double { return std::isfinite(v) ? v : detail::nonfinite_replacement(v, o); };
    if (band.channels == 1) {
        const double g = value(p[0]);
        return {g, g, g};
    }
    return {value(p[0]), value(p[1]), value(p[2])};
}

}  // namespace

void add_latlong_band(RadianceGridBuilder& grid, const RowBand& band, const LatLongGeometry& g, const NonFiniteOptions& o) {
    if (band.rows <= 0) return;
    const int w = g.width(), h = g.height();
    const double y00_inverse = 2 * std::sqrt(pi);  // Ω = ∫_texel 1 = ∫_texel Y00 / Y00
    // Each texel goes where add() puts its centre direction d, found cheaply. d.y depends on the row
    // alone, so the grid row is found once a row. φ = atan2(d.x, d.z) depends on the row only through
    // the rounding of d.x and d.z (a few ulp of φ), so a column whose position lies farther than
    // `margin` from a cell edge falls in the same grid column on every row; the few others are
    // placed texel by texel, as add() places them.
    constexpr double margin = 1e-9;
    std::vector<int> column(static_cast<std::size_t>(w), -1);
    for (int x = 0; x < w; ++x) {
        const double p = grid.column_position(latlong_texel_direction(g.convention(), w, h, x, band.first_row));
        if (std::isfinite(p) && std::abs(p - std::round(p)) > margin) column[static_cast<std::size_t>(x)] = grid.column_of(p);
    }
    for (int y = band.first_row; y < band.first_row + band.rows; ++y) {
        const int row = grid.row_of(latlong_texel_direction(g.convention(), w, h, 0, y));
        for (int x = 0; x < w; ++x) {
            const double omega = g.texel_integral(x, y, 0, 0) * y00_inverse;
            if (!(omega > 0)) continue;
            const int i = column[static_cast<std::size_t>(x)];
            grid.add_to_cell(i >= 0 ? i : grid.column_of(grid.column_position(latlong_texel_direction(g.convention(), w, h, x, y))), row, omega,
                             band_texel(band, x, y, o));
        }
    }
}

void add_disc_band(RadianceGridBuilder& grid, const RowBand& band, int size, DiscMapping mapping, const NonFiniteOptions& o) {
    for (int j = band.first_row; j < band.first_row + band.rows; ++j)
        for (int i = 0; i < size; ++i) {
            const double omega = disc_texel_solid_angle(mapping, size, i, j);
            if (omega <= 0) continue;
            const double u = -1 + (2.0 * i + 1) / size, v = 1 - (2.0 * j + 1) / size;
            grid.add(disc_direction(mapping, u, v), omega, band_texel(band, i, j, o));
        }
}

void add_face_band(RadianceGridBuilder& grid, const RowBand& band, const Mat3& frame, CubeGrid kind, const std::vector<double>& lines,
                   const NonFiniteOptions& o) {
    const int size = static_cast<int>(lines.size()) - 1;
    auto corner = [](double u, double v) { return std::atan2(u * v, std::sqrt(1 + u * u + v * v)); };
    for (int row = band.first_row; row < band.first_row + band.rows; ++row) {
        const double v0 = lines[static_cast<std::size_t>(row)], v1 = lines[static_cast<std::size_t>(row) + 1];
        for (int a = 0; a < size; ++a) {
            const double u0 = lines[static_cast<std::size_t>(a)], u1 = lines[static_cast<std::size_t>(a) + 1];
            const double omega = corner(u1, v1) - corner(u0, v1) - corner(u1, v0) + corner(u0, v0);
            grid.add(cube_texel_direction(frame, size, kind, a, row), omega, band_texel(band, a, row, o));
        }
    }
}

namespace {

// ∫cos²λ dλ and ∫sinλ cosλ dλ over [λ0, λ1].
double lat_r(double l0, double l1) { return (l1 - l0) / 2 + (std::sin(2 * l1) - std::sin(2 * l0)) / 4; }
double lat_s(double l0, double l1) { return (std::sin(l1) * std::sin(l1) - std::sin(l0) * std::sin(l0)) / 2; }

double column_edge(int e, int n) { return 2 * pi * (static_cast<double>(e) / n - 0.5); }
double row_edge(int e, int n) { return pi / 2 - pi * static_cast<double>(e) / n; }  // latitude of the top edge of row e

}  // namespace

ReferenceIrradiance::ReferenceIrradiance(RadianceGrid grid) : grid_(std::move(grid)) {
    const int w = grid_.width, h = grid_.height, k = reference_subdivision;
    if (w < 1 || h < 1 || grid_.rgb.size() != static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3)
        throw Error(ExitCode::internal, "ReferenceIrradiance: a grid of the wrong size");
    for (int s = 0; s < w * k; ++s) {
        const double p0 = column_edge(s, w * k), p1 = column_edge(s + 1, w * k);
        sub_cx_.push_back(std::cos(p0) - std::cos(p1));
        sub_cz_.push_back(std::sin(p1) - std::sin(p0));
        sub_dphi_.push_back(p1 - p0);
    }
    for (int s = 0; s < h * k; ++s) {
        const double l1 = row_edge(s, h * k), l0 = row_edge(s + 1, h * k);
        sub_r_.push_back(lat_r(l0, l1));
        sub_s_.push_back(lat_s(l0, l1));
    }
    cells_.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
    for (int j = 0; j < h; ++j) {
        const double l1 = row_edge(j, h), l0 = row_edge(j + 1, h);
        for (int i = 0; i < w; ++i) {
            const double p0 = column_edge(i, w), p1 = column_edge(i + 1, w);
            Cell& c = cells_[static_cast<std::size_t>(j * w + i)];
            const double r = lat_r(l0, l1);
            c.moment = {(std::cos(p0) - std::cos(p1)) * r, (p1 - p0) * lat_s(l0, l1), (std::sin(p1) - std::sin(p0)) * r};
            c.centre = direction_at(0.5 * (p0 + p1), 0.5 * (l0 + l1));
            // The angular radius about the centre, from dense samples of the boundary; the margin
            // covers what lies between samples (the distance is smooth along each edge).
            double min_cos = 1;
            constexpr int samples = 16;
            for (int s = 0; s <= samples; ++s) {
                const double t = static_cast<double>(s) / samples;
                for (const Vec3& b : {direction_at(p0 + t * (p1 - p0), l0), direction_at(p0 + t * (p1 - p0), l1), direction_at(p0, l0 + t * (l1 - l0)),
                                      direction_at(p1, l0 + t * (l1 - l0))})
                    min_cos = std::min(min_cos, dot(b, c.centre));
            }
            const double radius = std::acos(std::clamp(min_cos, -1.0, 1.0)) * 1.02 + 1e-9;
            c.horizon = std::sin(std::min(radius, pi / 2));
        }
    }
    for (int j = 0; j < h; ++j) {
        double reach = 0, horizon = 0;
        for (int i = 0; i < w; ++i) {
            const Cell& c = cells_[static_cast<std::size_t>(j * w + i)];
            reach = std::max(reach, std::sqrt(c.centre.x * c.centre.x + c.centre.z * c.centre.z));
            horizon = std::max(horizon, c.horizon);
        }
        row_y_.push_back(cells_[static_cast<std::size_t>(j * w)].centre.y);
        row_reach_.push_back(reach);
        row_horizon_.push_back(horizon);
    }
}

// The lanes of ReferenceIrradiance::evaluate: four normals, each lane the operations of operator()
// for its normal in the same order (IEEE double, no contraction: the build has -ffp-contract=off).
// A cell below a lane's horizon adds an exact +0 to it where operator() adds nothing, and the sums
// start at +0 and never become −0, so every lane's bits are operator()'s.
// The vector types never cross a call boundary (every helper is inlined), so GCC's note on their ABI
// does not apply (it is given at the end of the file, hence not popped).
#pragma GCC diagnostic ignored "-Wpsabi"
struct ReferenceLanes {
    using Lanes = double __attribute__((vector_size(32)));
    using Mask = long long __attribute__((vector_size(32)));
    struct Loose {  // four lanes stored at double alignment (a std::vector of Lanes is not 32-byte aligned)
        double v[4];
    };
    __attribute__((always_inline)) static inline Lanes load(const Loose& q) { return Lanes{q.v[0], q.v[1], q.v[2], q.v[3]}; }
    __attribute__((always_inline)) static inline Loose store(Lanes x) { return Loose{{x[0], x[1], x[2], x[3]}}; }
    static constexpr int count = 4;

    __attribute__((always_inline)) static inline Lanes splat(double x) { return Lanes{x, x, x, x}; }
    // Lane reductions by two swaps, which compile to two shuffles (not four extractions).
    __attribute__((always_inline)) static inline bool any(Mask m) {
        const Mask pairs = m | __builtin_shufflevector(m, m, 2, 3, 0, 1);
        return (pairs | __builtin_shufflevector(pairs, pairs, 1, 0, 3, 2))[0] != 0;
    }
    __attribute__((always_inline)) static inline bool all(Mask m) {
        const Mask pairs = m & __builtin_shufflevector(m, m, 2, 3, 0, 1);
        return (pairs & __builtin_shufflevector(pairs, pairs, 1, 0, 3, 2))[0] != 0;
    }

    // A row whose every centre is farther below every lane's horizon than any cell's radius: each
    // normal alone skips each of its cells (t ≤ −horizon), so the row is skipped. The margin covers
    // the rounding of t (a few ulp of 1) many times over.
    __attribute__((always_inline)) static inline bool row_below(const ReferenceIrradiance& r, int j, const Lanes& ny, const double* across) {
        constexpr double margin = 1e-9;
        const std::size_t row = static_cast<std::size_t>(j);
        for (int l = 0; l < count; ++l)
            if (!(ny[l] * r.row_y_[row] + across[l] * r.row_reach_[row] * (1 + margin) + margin < -r.row_horizon_[row])) return false;
        return true;
    }

    __attribute__((always_inline)) static inline void run(const ReferenceIrradiance& r, const Vec3* n, RGB* out) {
        const int w = r.grid_.width, h = r.grid_.height, k = reference_subdivision;
        Lanes nx, ny, nz;
        for (int l = 0; l < count; ++l) nx[l] = n[l].x, ny[l] = n[l].y, nz[l] = n[l].z;
        double across[count];
        for (int l = 0; l < count; ++l) across[l] = std::sqrt(nx[l] * nx[l] + nz[l] * nz[l]);
        const Lanes zero = splat(0);
        // n_x·cx, n_y·Δφ and n_z·cz of every sub-column: the first products of each sub-cell's term.
        const std::size_t sub_columns = r.sub_cx_.size();
        thread_local std::vector<Loose> products;
        products.resize(3 * sub_columns);
        for (std::size_t a = 0; a < sub_columns; ++a) {
            products[3 * a] = store(nx * splat(r.sub_cx_[a]));
            products[3 * a + 1] = store(ny * splat(r.sub_dphi_[a]));
            products[3 * a + 2] = store(nz * splat(r.sub_cz_[a]));
        }
        Lanes e0 = zero, e1 = zero, e2 = zero;
        for (int j = 0; j < h; ++j) {
            if (row_below(r, j, ny, across)) continue;
            for (int i = 0; i < w; ++i) {
                const std::size_t idx = static_cast<std::size_t>(j * w + i);
                const ReferenceIrradiance::Cell& c = r.cells_[idx];
                const Lanes t = nx * splat(c.centre.x) + ny * splat(c.centre.y) + nz * splat(c.centre.z);
                const Mask below = t <= splat(-c.horizon);
                if (all(below)) continue;
                const Mask above = t >= splat(c.horizon);
                const Lanes whole = nx * splat(c.moment.x) + ny * splat(c.moment.y) + nz * splat(c.moment.z);
                Lanes weight = above ? whole : zero;
                const Mask cut = ~(above | below);
                if (any(cut)) {
                    Lanes part = zero;
                    for (int b = j * k; b < (j + 1) * k; ++b) {
                        const Lanes rr = splat(r.sub_r_[static_cast<std::size_t>(b)]), s = splat(r.sub_s_[static_cast<std::size_t>(b)]);
                        for (int a = i * k; a < (i + 1) * k; ++a) {
                            const Loose* p = &products[3 * static_cast<std::size_t>(a)];
                            const Lanes v = load(p[0]) * rr + load(p[1]) * s + load(p[2]) * rr;
                            part += v > zero ? v : zero;
                        }
                    }
                    weight = cut ? part : weight;
                }
                const double* rgb = &r.grid_.rgb[idx * 3];
                e0 += below ? zero : splat(rgb[0]) * weight;
                e1 += below ? zero : splat(rgb[1]) * weight;
                e2 += below ? zero : splat(rgb[2]) * weight;
            }
        }
        for (int l = 0; l < count; ++l) out[l] = {e0[l], e1[l], e2[l]};
    }
};

namespace {

__attribute__((target("avx2"))) void reference_lanes_avx2(const ReferenceIrradiance& r, const Vec3* n, RGB* out) { ReferenceLanes::run(r, n, out); }
void reference_lanes_portable(const ReferenceIrradiance& r, const Vec3* n, RGB* out) { ReferenceLanes::run(r, n, out); }

// The widest lanes the CPU runs: 1 AVX2, 0 portable.
int widest_reference_lanes() {
#if defined(__x86_64__) || defined(__i386__)
    return __builtin_cpu_supports("avx2") ? 1 : 0;
#else
    return 0;
#endif
}

std::atomic<int> reference_lanes{widest_reference_lanes()};

}  // namespace

int detail::set_reference_lanes(int widest) {
    reference_lanes = std::clamp(widest, 0, widest_reference_lanes());
    return reference_lanes;
}

void ReferenceIrradiance::evaluate(std::span<const Vec3> normals, std::span<RGB> out) const {
    if (out.size() != normals.size()) throw Error(ExitCode::internal, "ReferenceIrradiance::evaluate: as many outputs as normals");
    const int lanes = reference_lanes;
    for (std::size_t i = 0; i < normals.size(); i += ReferenceLanes::count) {
        const std::size_t n = std::min<std::size_t>(ReferenceLanes::count, normals.size() - i);
        Vec3 group[ReferenceLanes::count];
        RGB result[ReferenceLanes::count];
        for (std::size_t l = 0; l < ReferenceLanes::count; ++l) group[l] = normals[i + std::min(l, n - 1)];  // a short group repeats its last
        if (lanes == 1)
            reference_lanes_avx2(*this, group, result);
        else
            reference_lanes_portable(*this, group, result);
        std::copy_n(result, n, out.begin() + static_cast<std::ptrdiff_t>(i));
    }
}

RGB ReferenceIrradiance::operator()(const Vec3& n) const {
    const int w = grid_.width, h = grid_.height, k = reference_subdivision;
    double e[3] = {0, 0, 0};
    for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) {
            const std::size_t idx = static_cast<std::size_t>(j * w + i);
            const Cell& c = cells_[idx];
            const double t = dot(n, c.centre);
            double weight;
            if (t >= c.horizon) {
                weight = dot(n, c.moment);
            } else if (t <= -c.horizon) {
                continue;
            } else {
                weight = 0;
                for (int b = j * k; b < (j + 1) * k; ++b) {
                    const double r = sub_r_[static_cast<std::size_t>(b)], s = sub_s_[static_cast<std::size_t>(b)];
                    for (int a = i * k; a < (i + 1) * k; ++a) {
                        const std::size_t ai = static_cast<std::size_t>(a);
                        const double v = n.x * sub_cx_[ai] * r + n.y * sub_dphi_[ai] * s + n.z * sub_cz_[ai] * r;
                        if (v > 0) weight += v;
                    }
                }
            }
            for (std::size_t ch = 0; ch < 3; ++ch) e[ch] += grid_.rgb[idx * 3 + ch] * weight;
        }
    return {e[0], e[1], e[2]};
}

RGB relative_error(const RGB& sh, const RGB& reference, const RGB& floor) {
    RGB r{};
    for (std::size_t c = 0; c < 3; ++c) r[c] = (sh[c] - reference[c]) / std::max(reference[c], floor[c]);
    return r;
}

ReconstructionError measure_reconstruction_error(const SHCoefficients& irradiance, const Mat3& frame, const ReferenceIrradiance& reference,
                                                 int threads) {
    const std::vector<Vec3> dirs = fibonacci_directions(measurement_direction_count);
    const Mat3 inverse = transpose(frame);
    std::vector<RGB> ref(dirs.size()), sh(dirs.size());
    // The reference evaluates neighbouring normals together fastest (they share the cells their
    // horizons cut): the canonical normals in bands of latitude, by longitude within a band. Each
    // value is computed alone, so neither this order nor the partition changes it.
    std::vector<Vec3> canonical(dirs.size());
    std::vector<std::size_t> order(dirs.size());
    for (std::size_t d = 0; d < dirs.size(); ++d) {
        canonical[d] = inverse * dirs[d];
        order[d] = d;
    }
    const auto band = [&](std::size_t d) { return std::pair(static_cast<int>(std::floor((canonical[d].y + 1) * 32)), std::atan2(canonical[d].x, canonical[d].z)); };
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return std::pair(band(a), a) < std::pair(band(b), b); });
    constexpr int block = 64;
    const int blocks = (static_cast<int>(dirs.size()) + block - 1) / block;
    detail::parallel_for(blocks, detail::resolve_threads(threads), [&](int b) {
        const std::size_t first = static_cast<std::size_t>(b) * block, end = std::min(dirs.size(), first + block);
        std::vector<Vec3> normals;
        for (std::size_t i = first; i < end; ++i) {
            normals.push_back(canonical[order[i]]);
            sh[order[i]] = evaluate(irradiance, dirs[order[i]]);
        }
        std::vector<RGB> values(normals.size());
        reference.evaluate(normals, values);
        for (std::size_t i = first; i < end; ++i) ref[order[i]] = values[i - first];
    });
    ReconstructionError out;
    out.order = irradiance.order;
    out.directions = static_cast<int>(dirs.size());
    out.grid_width = reference.grid().width;
    out.grid_height = reference.grid().height;
    for (std::size_t c = 0; c < 3; ++c) {
        double mean = 0;
        for (const RGB& v : ref) mean += v[c];
        mean /= static_cast<double>(dirs.size());
        out.floor[c] = std::max(1e-3 * mean, std::numeric_limits<double>::min());
    }
    for (std::size_t d = 0; d < dirs.size(); ++d) {
        const RGB r = relative_error(sh[d], ref[d], out.floor);
        for (std::size_t c = 0; c < 3; ++c) {
            ChannelError& e = out.per_channel[c];
            e.mean_abs += std::abs(r[c]);
            e.rms += r[c] * r[c];
            if (std::abs(r[c]) > e.max_abs || d == 0) {
                e.max_abs = std::abs(r[c]);
                e.worst = r[c];
                e.worst_direction = dirs[d];
            }
        }
    }
    for (ChannelError& e : out.per_channel) {
        e.mean_abs /= static_cast<double>(dirs.size());
        e.rms = std::sqrt(e.rms / static_cast<double>(dirs.size()));
    }
    return out;
}

std::vector<std::vector<RGB>> reference_samples(const ReferenceIrradiance& reference, const MapSpec& spec, int threads,
                                                const std::function<bool()>& cancelled) {
    return sample_map_rows(spec, [&](std::span<const Vec3> d, std::span<RGB> out) { reference.evaluate(d, out); }, threads, cancelled);
}

EnvironmentMap error_map(const SHCoefficients& irradiance, const Mat3& frame, const MapSpec& spec, const std::vector<std::vector<RGB>>& reference,
                         const RGB& floor) {
    const MapGeometry g(spec);
    std::vector<std::vector<RGB>> err(reference.size());
    for (int p = 0; p < g.plane_count(); ++p) {
        const std::vector<RGB>& ref = reference.at(static_cast<std::size_t>(p));
        std::vector<RGB>& out = err[static_cast<std::size_t>(p)];
        out.assign(ref.size(), RGB{0, 0, 0});
        for (int y = 0; y < g.height(p); ++y)
            for (int x = 0; x < g.width(p); ++x) {
                Vec3 d;
                if (!g.direction(p, x, y, d)) continue;
                const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(g.width(p)) + static_cast<std::size_t>(x);
                out[i] = relative_error(evaluate(irradiance, frame * d), ref[i], floor);
            }
    }
    return to_map(spec, err);
}

std::ostream& operator<<(std::ostream& os, const ReconstructionError& e) {
    os << "{order " << e.order << ", " << e.directions << " directions";
    for (const ChannelError& c : e.per_channel)
        os << ", {mean " << c.mean_abs << ", rms " << c.rms << ", max " << c.max_abs << " at (" << c.worst_direction.x << ", " << c.worst_direction.y
           << ", " << c.worst_direction.z << ")}";
    return os << "}";
}

}  // namespace shprobe
