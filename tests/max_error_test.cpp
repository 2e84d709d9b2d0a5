// --max-error: the bound of max_error.h against the actual error of coarse bakes on generated maps
// (smooth sky, a single-texel sun 1e6 times the sky at the pole, the equator, block corners and cube
// face edges and corners, random positive noise), and the choice bake makes with it.
#include "support.h"

#include <shprobe/bake.h>
#include <shprobe/cube.h>
#include <shprobe/directions.h>
#include <shprobe/error.h>
#include <shprobe/image_source.h>
#include <shprobe/max_error.h>
#include <shprobe/projection.h>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <random>

namespace shprobe {
namespace {

using test::Image;

constexpr int order = 2;
// Directions on which the actual error is measured (the Fibonacci lattice of directions.h).
constexpr int directions = 4096;

// max_n max_c |E(n) − E_full(n)| / Ē_full,c over the lattice (both in the same frame).
double actual_error(const SHCoefficients& estimate, const SHCoefficients& full) {
    static const std::vector<Vec3> dirs = fibonacci_directions(directions);
    const SHCoefficients e = irradiance_from_radiance(estimate.truncated(order)), f = irradiance_from_radiance(full.truncated(order));
    double worst = 0;
    for (const Vec3& d : dirs) {
        const RGB a = evaluate(e, d), b = evaluate(f, d);
        for (std::size_t c = 0; c < 3; ++c) {
            const double mean = f.values[0][c] * 0.5 / std::sqrt(std::numbers::pi);
            worst = std::max(worst, std::abs(a[c] - b[c]) / mean);
        }
    }
    return worst;
}

// ---- lat-long maps ---------------------------------------------------------------------------

constexpr int W = 128, H = 64;

Image smooth_sky() { return test::sky(W, H); }

Image sky_with_sun(int x, int y) {
    Image im = test::sky(W, H);
    for (int c = 0; c < 3; ++c) im.at(x, y, c) = 1e6f * (c == 2 ? 0.9f : 1.0f);
    return im;
}

Image noise(unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    Image im = test::constant_image(W, H, 0);
    for (float& v : im.texels) v = u(rng);
    return im;
}

SHCoefficients project(const Image& im) {
    LatLongProjector p(im.width, im.height, order, 0);
    p.project(test::whole_band(im));
    return p.result().coefficients;
}

Image box_downsample(const Image& im, int k) {
    Image out = test::constant_image(im.width / k, im.height / k, 0);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x)
            for (int c = 0; c < 3; ++c) {
                double s = 0;
                for (int j = 0; j < k; ++j)
                    for (int i = 0; i < k; ++i) s += im.at(x * k + i, y * k + j, c);
                out.at(x, y, c) = static_cast<float>(s / (k * k));
            }
    return out;
}

struct Case {
    std::string name;
    Image map;
};

std::vector<Case> latlong_cases() {
    return {{"smooth sky", smooth_sky()},
            {"sun at the north pole", sky_with_sun(40, 0)},
            {"sun beside the south pole", sky_with_sun(3, H - 2)},
            {"sun at the equator, block corner", sky_with_sun(63, 31)},
            {"sun at the equator, next texel", sky_with_sun(64, 32)},
            {"sun at mid latitude", sky_with_sun(10, 20)},
            {"random positive noise", noise(7)}};
}

struct Measured {
    double actual, data, a_priori;
};

Measured area_latlong(const Image& map, int k) {
    const CoarseGeometry g(CellGrid{false, W, H, 0}, k);
    LatLongProjector coarse(W / k, H / k, order, 0);
    AreaDownsampler ds(g, order, {}, [&](const RowBand& b) { coarse.project(b); }, nullptr);
    // Bands of 5 rows: blocks of k rows span bands.
    for (int y0 = 0; y0 < H; y0 += 5) {
        RowBand b = test::whole_band(map);
        b.first_row = y0;
        b.rows = std::min(5, H - y0);
        b.data = map.texels.data() + static_cast<std::size_t>(y0) * b.row_stride;
        ds.add_latlong_band(b);
    }
    ds.finish();
    return {actual_error(coarse.result().coefficients, project(map)), ds.relative(), a_priori_bound(g, CoarseFilter::area, order, float_rounding())};
}

Measured box_latlong(const Image& map, int k) {
    const CoarseGeometry g(CellGrid{false, W, H, 0}, k);
    const Image coarse = box_downsample(map, k);
    BoxLevelBound bound(g, order, float_rounding());
    bound.add_latlong_band(test::whole_band(coarse));
    return {actual_error(project(coarse), project(map)), bound.relative(), a_priori_bound(g, CoarseFilter::box, order, float_rounding())};
}

TEST(MaxError, AreaDownsampleBoundHoldsOnLatLongMaps) {
    for (const Case& c : latlong_cases())
        for (int k = 2; k <= 64; k *= 2) {
            const Measured m = area_latlong(c.map, k);
            SCOPED_TRACE(c.name + ", x" + std::to_string(k));
            EXPECT_GE(m.data, m.actual);
            EXPECT_GE(m.a_priori, m.actual);
            EXPECT_LE(m.data, m.a_priori * (1 + 1e-9));  // non-negative maps: the data bound is the sharper
            if (c.name == "smooth sky" || c.name.find("north pole") != std::string::npos)
                std::cout << "area x" << k << " " << c.name << ": actual " << m.actual << ", data bound " << m.data << " (ratio "
                          << m.data / m.actual << "), a priori " << m.a_priori << "\n";
        }
}

TEST(MaxError, DataBoundIsNotAbsurdlyLooseOnASmoothSky) {
    // The data bound sees the texels' spread inside each coarse texel: on a smooth sky it is second
    // order like the error itself, and the ratio stays put as k grows (about 17 … 12 for x2 … x32,
    // against 300 … 19 for the a priori bound). 40 leaves room and still fails a first-order bound.
    for (int k = 2; k <= 32; k *= 2) {
        const Measured m = area_latlong(smooth_sky(), k);
        EXPECT_LE(m.data, 40 * m.actual) << "x" << k;
        std::cout << "smooth sky x" << k << ": data bound / actual " << m.data / m.actual << ", a priori / actual " << m.a_priori / m.actual << "\n";
    }
    // A single bright texel is the case the a priori bound is made for: it is about 4 times the actual
    // error for a sun in the corner of an x8 coarse texel on the equator.
    const Measured sun = area_latlong(sky_with_sun(63, 31), 8);
    EXPECT_LE(sun.a_priori, 5 * sun.actual);
}

TEST(MaxError, BoxMipBoundHoldsOnLatLongMaps) {
    for (const Case& c : latlong_cases())
        for (int k = 2; k <= 64; k *= 2) {
            const Measured m = box_latlong(c.map, k);
            SCOPED_TRACE(c.name + ", x" + std::to_string(k));
            EXPECT_GE(m.data, m.actual);
            EXPECT_GE(m.a_priori, m.actual);
        }
}

TEST(MaxError, NegativeTexelsKeepTheAreaBoundHonest) {
    Image map = noise(11);
    for (std::size_t i = 0; i < map.texels.size(); i += 7) map.texels[i] = -map.texels[i];
    for (int k = 2; k <= 16; k *= 2) {
        const Measured m = area_latlong(map, k);
        EXPECT_GE(m.data, m.actual) << "x" << k;
    }
    // The box bound cannot be computed from a level with a negative texel: it says so.
    const CoarseGeometry geometry(CellGrid{false, W, H, 0}, 2);  // outlives the bound, which keeps a reference
    BoxLevelBound bound(geometry, order, float_rounding());
    Image coarse = box_downsample(map, 2);
    coarse.at(0, 0, 0) = -1;
    bound.add_latlong_band(test::whole_band(coarse));
    EXPECT_TRUE(bound.saw_negative());
    EXPECT_TRUE(std::isinf(bound.relative()));
}

// ---- cube faces ----------------------------------------------------------------------------

constexpr int F = 32;

using Faces = std::array<Image, 6>;

std::array<Mat3, 6> standard_frames() {
    std::array<Mat3, 6> f{};
    for (int i = 0; i < 6; ++i) f[static_cast<std::size_t>(i)] = standard_face_frame(i);
    return f;
}

Faces cube_sky() {
    Faces faces;
    const std::array<Mat3, 6> frames = standard_frames();
    for (int f = 0; f < 6; ++f) {
        faces[static_cast<std::size_t>(f)] = test::constant_image(F, F, 0);
        for (int b = 0; b < F; ++b)
            for (int a = 0; a < F; ++a) {
                const Vec3 d = cube_texel_direction(frames[static_cast<std::size_t>(f)], F, CubeGrid::cells, a, b);
                const float up = static_cast<float>(0.5 * (1 + d.y));
                faces[static_cast<std::size_t>(f)].at(a, b, 0) = 0.3f + 0.4f * up;
                faces[static_cast<std::size_t>(f)].at(a, b, 1) = 0.4f + 0.5f * up;
                faces[static_cast<std::size_t>(f)].at(a, b, 2) = 0.6f + 0.8f * up + static_cast<float>(0.2 * d.x * d.z);
            }
    }
    return faces;
}

Faces cube_sun(int face, int a, int b) {
    Faces faces = cube_sky();
    for (int c = 0; c < 3; ++c) faces[static_cast<std::size_t>(face)].at(a, b, c) = 1e6f;
    return faces;
}

SHCoefficients project_faces(const Faces& faces) {
    CubeProjector p(faces[0].width, order, standard_frames(), CubeGrid::cells);
    for (int f = 0; f < 6; ++f) p.add_face_rows(f, test::whole_band(faces[static_cast<std::size_t>(f)]));
    return p.result().coefficients;
}

std::vector<std::pair<std::string, Faces>> cube_cases() {
    return {{"smooth sky", cube_sky()},
            {"sun at the centre of +Z", cube_sun(4, F / 2, F / 2)},
            {"sun in a corner of +X", cube_sun(0, 0, 0)},
            {"sun on the edge of +Y", cube_sun(2, F - 1, F / 2 - 1)},
            {"sun in a corner of -Y", cube_sun(3, F - 1, F - 1)}};
}

TEST(MaxError, BoundsHoldOnCubeFaces) {
    for (const auto& [name, faces] : cube_cases()) {
        const SHCoefficients full = project_faces(faces);
        for (int k = 2; k <= F; k *= 2) {
            SCOPED_TRACE(name + ", x" + std::to_string(k));
            const CoarseGeometry g(CellGrid{true, 0, 0, F}, k);
            // Area-weighted, streamed row by row.
            CubeProjector coarse(F / k, order, standard_frames(), CubeGrid::cells);
            AreaDownsampler ds(g, order, {}, nullptr, [&](int f, const RowBand& b) { coarse.add_face_rows(f, b); });
            for (int f = 0; f < 6; ++f)
                for (int y = 0; y < F; ++y) {
                    RowBand b = test::whole_band(faces[static_cast<std::size_t>(f)]);
                    b.first_row = y;
                    b.rows = 1;
                    b.data += static_cast<std::size_t>(y) * b.row_stride;
                    ds.add_face_rows(f, b);
                }
            ds.finish();
            const double area_actual = actual_error(coarse.result().coefficients, full);
            EXPECT_GE(ds.relative(), area_actual);
            EXPECT_GE(a_priori_bound(g, CoarseFilter::area, order, float_rounding()), area_actual);
            // Box-filtered (a MIP level).
            Faces box;
            BoxLevelBound bound(g, order, float_rounding());
            for (int f = 0; f < 6; ++f) {
                box[static_cast<std::size_t>(f)] = box_downsample(faces[static_cast<std::size_t>(f)], k);
                bound.add_face_rows(f, test::whole_band(box[static_cast<std::size_t>(f)]));
            }
            const double box_actual = actual_error(project_faces(box), full);
            EXPECT_GE(bound.relative(), box_actual);
            EXPECT_GE(a_priori_bound(g, CoarseFilter::box, order, float_rounding()), box_actual);
        }
    }
}

TEST(MaxError, GradientConstantsMatchTheirDefinitions) {
    // G_l² = l(l+1)(2l+1)/(8π): check against the derivative of the basis along a great circle, summed
    // over m, at a few points and tangents (it does not depend on them).
    std::vector<double> deriv(static_cast<std::size_t>(coefficient_count(4)));
    for (const auto& [d, t] : std::vector<std::pair<Vec3, Vec3>>{{{0, 0, 1}, {1, 0, 0}}, {normalized({1, 2, 3}), normalized({2, -1, 0})}}) {
        eval_basis_derivative(4, d, t, deriv.data());
        for (int l = 0; l <= 4; ++l) {
            double s = 0;
            for (int m = -l; m <= l; ++m) s += deriv[static_cast<std::size_t>(sh_index(l, m))] * deriv[static_cast<std::size_t>(sh_index(l, m))];
            EXPECT_NEAR(std::sqrt(s), band_gradient_bound(l), 1e-12) << "l = " << l;
        }
    }
    EXPECT_NEAR(irradiance_gradient_constant(2), 0.5 + std::numbers::pi / 4 * std::sqrt(5 / (4 * std::numbers::pi)) * std::sqrt(30 / (8 * std::numbers::pi)), 1e-12);
}

// ---- bake --max-error ---------------------------------------------------------------------------

// The next MIP level: each texel the mean of the (up to) 2x2 texels above it.
Image halve(const Image& im) {
    Image out = test::constant_image(std::max(1, im.width / 2), std::max(1, im.height / 2), 0);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x)
            for (int c = 0; c < 3; ++c) {
                double s = 0;
                int n = 0;
                for (int j = 2 * y; j < std::min(2 * y + 2, im.height); ++j)
                    for (int i = 2 * x; i < std::min(2 * x + 2, im.width); ++i, ++n) s += im.at(i, j, c);
                out.at(x, y, c) = static_cast<float>(s / n);
            }
    return out;
}

// A tiled OpenEXR file with every MIP level down to 1x1, each the box mean of the one above (in float).
void write_mipmapped(const std::string& path, const Image& level0) {
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out && out->supports("mipmap"));
    Image level = level0;
    bool first = true;
    for (;;) {
        OIIO::ImageSpec spec(level.width, level.height, 3, OIIO::TypeDesc::FLOAT);
        spec.tile_width = spec.tile_height = 16;
        spec.attribute("textureformat", "Plain Texture");
        spec.attribute("openexr:levelmode", 1);  // Imf::MIPMAP_LEVELS
        ASSERT_TRUE(out->open(path, spec, first ? OIIO::ImageOutput::Create : OIIO::ImageOutput::AppendMIPLevel)) << out->geterror();
        ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, level.texels.data())) << out->geterror();
        first = false;
        if (level.width == 1 && level.height == 1) break;
        level = halve(level);
    }
    ASSERT_TRUE(out->close());
}

BakeResult bake_file(const std::string& path, std::optional<double> max_error) {
    BakeOptions o;
    o.inputs = {path};
    o.order = order;
    o.threads = 1;
    o.max_error = max_error;
    return bake(o);
}

TEST(MaxError, BakePicksTheCoarsestDownsampleWithinTheBound) {
    test::TempDir dir;
    const std::string path = dir.file("sun.exr");
    Image map = test::sky(1024, 512);
    for (int c = 0; c < 3; ++c) map.at(400, 160, c) = 2e6f;
    test::write_image(path, map);
    const BakeResult full = bake_file(path, std::nullopt);
    EXPECT_FALSE(full.max_error);
    // A priori about 26 k / 512: full, x2, x8, x16.
    for (double e : {0.05, 0.15, 0.5, 1.0}) {
        SCOPED_TRACE("--max-error " + std::to_string(e));
        const BakeResult r = bake_file(path, e);
        ASSERT_TRUE(r.max_error);
        const MaxErrorReport& m = *r.max_error;
        const CellGrid grid{false, 1024, 512, 0};
        // The coarsest factor whose a priori bound meets E: the next one up does not.
        if (m.factor > 1) {
            EXPECT_EQ(m.strategy, "downsample");
            EXPECT_LE(*m.a_priori_bound, e);
            EXPECT_EQ(m.projected_width, 1024 / m.factor);
            EXPECT_EQ(m.projected_height, 512 / m.factor);
        }
        if (m.factor < 64 && coarsening_nests(grid, 2 * m.factor)) {
            EXPECT_GT(a_priori_bound(CoarseGeometry(grid, 2 * m.factor), CoarseFilter::area, order, float_rounding()), e);
        }
        EXPECT_LE(m.bound, e);
        // The truth: within the bound of the full-resolution bake.
        EXPECT_LE(actual_error(r.radiance, full.radiance), m.bound);
        EXPECT_EQ(r.census.texels, full.census.texels);
    }
    // Any thread count gives the same numbers.
    BakeOptions two;
    two.inputs = {path};
    two.order = order;
    two.threads = 2;
    two.max_error = 0.5;
    EXPECT_EQ(bake(two).radiance, bake_file(path, 0.5).radiance);
    EXPECT_EQ(bake_file(path, 0.05).max_error->factor, 1);
    EXPECT_EQ(bake_file(path, 0.5).max_error->factor, 8);
}

TEST(MaxError, MipMappedFileIsReadAtTheCoarsestLevelWithinTheBound) {
    test::TempDir dir;
    const std::string path = dir.file("mip.exr");
    Image map = test::sky(1024, 512);
    write_mipmapped(path, map);

    // The reader serves a level: its size, and its texels (the 2x2 box means written above).
    ReadOptions ro;
    ro.mip_level = 2;
    std::unique_ptr<ImageSource> level2 = ImageSource::open(path, ro);
    EXPECT_EQ(level2->info().width, 256);
    EXPECT_EQ(level2->info().height, 128);
    EXPECT_EQ(level2->info().mip_levels, 11);
    std::vector<float> buffer;
    const RowBand band = level2->read_band(0, buffer);
    const Image expect = box_downsample(box_downsample(map, 2), 2);
    EXPECT_EQ(band.data[0], expect.at(0, 0, 0));
    ro.mip_level = 40;
    EXPECT_THROW(ImageSource::open(path, ro), Error);

    const BakeResult full = bake_file(path, std::nullopt);
    for (double e : {0.3, 1.0}) {
        SCOPED_TRACE("--max-error " + std::to_string(e));
        const BakeResult r = bake_file(path, e);
        const MaxErrorReport& m = *r.max_error;
        for (const MaxErrorAttempt& a : m.levels_tried) std::cout << "E " << e << ": level " << a.mip_level << " data bound " << a.data_bound << "\n";
        std::cout << "E " << e << ": full-bake actual error at the chosen level " << actual_error(r.radiance, full.radiance) << "\n";
        ASSERT_EQ(m.strategy, "mip");
        EXPECT_EQ(m.factor, 1 << m.mip_level);
        EXPECT_EQ(m.projected_width, 1024 >> m.mip_level);
        EXPECT_LE(m.bound, e);
        EXPECT_LE(actual_error(r.radiance, full.radiance), m.bound);
        // Coarsest first: every level tried before the chosen one failed its bound.
        ASSERT_FALSE(m.levels_tried.empty());
        EXPECT_TRUE(m.levels_tried.back().accepted);
        EXPECT_EQ(m.levels_tried.back().mip_level, m.mip_level);
        for (std::size_t i = 0; i + 1 < m.levels_tried.size(); ++i) {
            EXPECT_GT(m.levels_tried[i].data_bound, e);
            EXPECT_EQ(m.levels_tried[i].mip_level, m.levels_tried[i + 1].mip_level + 1);
        }
        EXPECT_EQ(r.census.texels, static_cast<std::uint64_t>(m.projected_width) * m.projected_height);
        // The source still describes the file.
        EXPECT_EQ(r.source.files.front().image.width, 1024);
    }
}

TEST(MaxError, CliRecordsTheChoiceAndRefusesBadValues) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr"), out = dir.file("r.json");
    test::write_image(map, test::sky(256, 128));
    // A priori about 26 k / 128: x2 is the coarsest within 0.5.
    const test::ProcessResult ok = test::run_shprobe({"bake", map, "-o", out, "--max-error", "0.5"});
    ASSERT_EQ(ok.exit_code, 0) << ok.err;
    const nlohmann::json doc = test::read_json_file(out);
    EXPECT_EQ(doc.at("options").at("max_error").get<double>(), 0.5);
    const nlohmann::json& m = doc.at("max_error");
    EXPECT_EQ(m.at("requested").get<double>(), 0.5);
    EXPECT_EQ(m.at("strategy").get<std::string>(), "downsample");
    EXPECT_EQ(m.at("factor").get<int>(), 2);
    EXPECT_LE(m.at("bound").get<double>(), 0.5);
    EXPECT_LE(m.at("data_bound").get<double>(), m.at("a_priori_bound").get<double>());
    EXPECT_EQ(m.at("projected").at("width").get<int>() * m.at("factor").get<int>(), 256);
    for (const std::string bad : {"0", "-1", "nan", "abc"}) {
        const test::ProcessResult r = test::run_shprobe({"bake", map, "-o", dir.file("bad.json"), "--max-error", bad});
        EXPECT_EQ(r.exit_code, 2) << bad;
        EXPECT_NE(r.err.find("--max-error"), std::string::npos) << r.err;
        EXPECT_FALSE(std::filesystem::exists(dir.file("bad.json")));
    }
    // Without the flag: no max_error anywhere.
    ASSERT_EQ(test::run_shprobe({"bake", map, "-o", out}).exit_code, 0);
    const nlohmann::json plain = test::read_json_file(out);
    EXPECT_FALSE(plain.contains("max_error"));
    EXPECT_FALSE(plain.at("options").contains("max_error"));
}

TEST(MaxError, LayoutsWithoutABoundStayAtFullResolution) {
    test::TempDir dir;
    const std::string path = dir.file("probe.exr");
    test::write_image(path, test::constant_image(64, 64, 1));
    BakeOptions o;
    o.inputs = {path};
    o.layout = Layout::angular;
    o.max_error = 0.5;
    const BakeResult r = bake(o);
    ASSERT_TRUE(r.max_error);
    EXPECT_EQ(r.max_error->strategy, "full");
    EXPECT_EQ(r.max_error->bound, 0);
    EXPECT_EQ(r.max_error->projected_width, 64);
    ASSERT_FALSE(r.max_error->notes.empty());
}

}  // namespace
}  // namespace shprobe

namespace shprobe {
namespace {

// A horizontal cross (4F x 3F): +Y above +Z; -X, +Z, +X, -Z; -Y below +Z (layout.h), each face filled
// from the direction through its texels' centres, with a single very bright texel at a face corner.
Image cross_with_sun(int f) {
    Image im = test::constant_image(4 * f, 3 * f, 0);
    const std::array<std::pair<int, int>, 6> at = {{{2, 1}, {0, 1}, {1, 0}, {1, 2}, {1, 1}, {3, 1}}};  // +X -X +Y -Y +Z -Z
    for (int face = 0; face < 6; ++face)
        for (int b = 0; b < f; ++b)
            for (int a = 0; a < f; ++a) {
                const Vec3 d = test::gl_direction(face, (2 * a + 1.0) / f - 1, (2 * b + 1.0) / f - 1);
                const int x = at[static_cast<std::size_t>(face)].first * f + a, y = at[static_cast<std::size_t>(face)].second * f + b;
                im.at(x, y, 0) = static_cast<float>(0.4 + 0.3 * d.y);
                im.at(x, y, 1) = static_cast<float>(0.5 + 0.3 * d.y);
                im.at(x, y, 2) = static_cast<float>(0.8 + 0.4 * d.y + 0.1 * d.x);
            }
    for (int c = 0; c < 3; ++c) im.at(2 * f, f, c) = 1e6f;  // the top-left corner of +X
    return im;
}

TEST(MaxError, CrossIsDownsampledFacePerFaceWithinTheBound) {
    test::TempDir dir;
    const std::string path = dir.file("cross.exr");
    constexpr int face = 64;
    test::write_image(path, cross_with_sun(face));
    const BakeResult full = bake_file(path, std::nullopt);
    ASSERT_EQ(full.source.layout, Layout::hcross);
    const CellGrid grid{true, 0, 0, face};
    // A priori about 0.37 k on 64² faces: x2 and x4.
    for (double e : {0.5, 1.0}) {
        SCOPED_TRACE("--max-error " + std::to_string(e));
        const BakeResult r = bake_file(path, e);
        const MaxErrorReport& m = *r.max_error;
        ASSERT_EQ(m.strategy, "downsample");
        EXPECT_EQ(m.factor, choose_downsample_factor(grid, order, e));
        EXPECT_EQ(m.projected_width, face / m.factor);
        EXPECT_EQ(r.source.face_size, face);
        EXPECT_LE(m.bound, e);
        EXPECT_LE(actual_error(r.radiance, full.radiance), m.bound);
        EXPECT_EQ(r.census.texels, full.census.texels);
    }
}


TEST(MaxError, FaceFilesAreDownsampledWithinTheBound) {
    test::TempDir dir;
    constexpr int face = 32;
    const Image cross = cross_with_sun(face);
    const std::array<std::pair<int, int>, 6> at = {{{2, 1}, {0, 1}, {1, 0}, {1, 2}, {1, 1}, {3, 1}}};
    const std::array<const char*, 6> names = {"px", "nx", "py", "ny", "pz", "nz"};
    for (int f = 0; f < 6; ++f) {
        Image im = test::constant_image(face, face, 0);
        for (int b = 0; b < face; ++b)
            for (int a = 0; a < face; ++a)
                for (int c = 0; c < 3; ++c)
                    im.at(a, b, c) = cross.at(at[static_cast<std::size_t>(f)].first * face + a, at[static_cast<std::size_t>(f)].second * face + b, c);
        test::write_image(dir.file(std::string("sky_") + names[static_cast<std::size_t>(f)] + ".exr"), im);
    }
    const std::string pattern = dir.file("sky_{face}.exr");
    const BakeResult full = bake_file(pattern, std::nullopt);
    const BakeResult r = bake_file(pattern, 1.0);
    const MaxErrorReport& m = *r.max_error;
    ASSERT_EQ(m.strategy, "downsample");
    EXPECT_EQ(m.factor, choose_downsample_factor(CellGrid{true, 0, 0, face}, order, 1.0));
    EXPECT_LE(actual_error(r.radiance, full.radiance), m.bound);
    EXPECT_EQ(r.source.files.size(), 6u);
}


TEST(MaxError, NegativeTexelsThatBreakTheBoundFallBackToFullResolution) {
    test::TempDir dir;
    const std::string path = dir.file("signed.exr");
    Image map = test::sky(256, 128);
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-1.5f, 1.0f);
    for (float& v : map.texels) v = u(rng);  // mean irradiance near zero: no useful relative bound
    test::write_image(path, map);
    BakeOptions o;
    o.inputs = {path};
    o.threads = 1;
    o.max_error = 0.5;
    std::vector<std::string> warnings;
    o.warning = [&](const std::string& w) { warnings.push_back(w); };
    const BakeResult r = bake(o);
    ASSERT_TRUE(r.max_error);
    EXPECT_EQ(r.max_error->strategy, "full");
    EXPECT_EQ(r.max_error->bound, 0);
    ASSERT_FALSE(r.max_error->notes.empty());
    EXPECT_NE(r.max_error->notes.back().find("negative texels"), std::string::npos);
    ASSERT_FALSE(warnings.empty());
    BakeOptions plain = o;
    plain.max_error.reset();
    EXPECT_EQ(r.radiance, bake(plain).radiance);
}

}  // namespace
}  // namespace shprobe
