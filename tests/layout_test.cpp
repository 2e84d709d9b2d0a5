// Every cube layout, generated here from the OpenGL / KTX cube-map table written out independently of
// the library, baked through the library, compared with each other and with the lat-long bake.
#include <shprobe/bake.h>
#include <shprobe/compare.h>
#include <shprobe/error.h>
#include <shprobe/layout.h>

#include <ImathBox.h>
#include <ImfEnvmap.h>
#include <OpenImageIO/imageio.h>

#include <gtest/gtest.h>

#include <chrono>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>

#include "support.h"

namespace shprobe {
namespace {

constexpr double pi = std::numbers::pi;
using Radiance = std::function<RGB(const Vec3&)>;

using test::gl_direction;

// Where each face sits (in face units) and whether it is stored turned 180°, per layout.
struct Cell {
    int col, row;
    bool turned;
};
std::array<Cell, 6> cells_of(Layout l) {
    switch (l) {
        case Layout::hcross: return {{{2, 1, false}, {0, 1, false}, {1, 0, false}, {1, 2, false}, {1, 1, false}, {3, 1, false}}};
        case Layout::vcross: return {{{2, 1, false}, {0, 1, false}, {1, 0, false}, {1, 2, false}, {1, 1, false}, {1, 3, true}}};
        case Layout::hstrip: return {{{0, 0, false}, {1, 0, false}, {2, 0, false}, {3, 0, false}, {4, 0, false}, {5, 0, false}}};
        default: return {{{0, 0, false}, {0, 1, false}, {0, 2, false}, {0, 3, false}, {0, 4, false}, {0, 5, false}}};
    }
}
std::pair<int, int> grid_of(Layout l) {
    switch (l) {
        case Layout::hcross: return {4, 3};
        case Layout::vcross: return {3, 4};
        case Layout::hstrip: return {6, 1};
        default: return {1, 6};
    }
}

test::Image face_image(int face, int f, const Radiance& rad, bool turned = false) {
    test::Image im = test::constant_image(f, f, 0.0f);
    for (int b = 0; b < f; ++b)
        for (int a = 0; a < f; ++a) {
            const int sa = turned ? f - 1 - a : a, sb = turned ? f - 1 - b : b;
            const RGB v = rad(gl_direction(face, (2.0 * sa + 1) / f - 1, (2.0 * sb + 1) / f - 1));
            for (int c = 0; c < 3; ++c) im.at(a, b, c) = static_cast<float>(v[c]);
        }
    return im;
}

test::Image cross_image(Layout l, int f, const Radiance& rad) {
    const auto [cols, rows] = grid_of(l);
    test::Image im = test::constant_image(cols * f, rows * f, 0.0f);
    const auto cells = cells_of(l);
    for (int face = 0; face < 6; ++face) {
        const test::Image fi = face_image(face, f, rad, cells[face].turned);
        for (int b = 0; b < f; ++b)
            for (int a = 0; a < f; ++a)
                for (int c = 0; c < 3; ++c) im.at(cells[face].col * f + a, cells[face].row * f + b, c) = fi.at(a, b, c);
    }
    return im;
}

// OpenEXR's cube through OpenEXR's own functions: every pixel's direction from Imf::CubeMap.
void write_exr_cube(const std::string& path, int f, const Radiance& rad) {
    test::Image im = test::constant_image(f, 6 * f, 0.0f);
    const Imath::Box2i dw({0, 0}, {f - 1, 6 * f - 1});
    for (int face = 0; face < 6; ++face)
        for (int py = 0; py < f; ++py)
            for (int px = 0; px < f; ++px) {
                const auto cf = static_cast<Imf::CubeMapFace>(face);
                const Imath::V2f pif{float(px), float(py)};
                const Imath::V2f pos = Imf::CubeMap::pixelPosition(cf, dw, pif);
                const Imath::V3f d = Imf::CubeMap::direction(cf, dw, pif);
                const RGB v = rad(normalized({d.x, d.y, d.z}));
                for (int c = 0; c < 3; ++c) im.at(int(std::lround(pos.x)), int(std::lround(pos.y)), c) = static_cast<float>(v[c]);
            }
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(f, 6 * f, 3, OIIO::TypeFloat);
    spec.full_width = f;
    spec.full_height = f;
    spec.attribute("textureformat", "CubeFace Environment");
    if (!out->open(path, spec) || !out->write_image(OIIO::TypeFloat, im.texels.data()) || !out->close()) throw std::runtime_error("exr cube");
}

// Angular probe and mirror ball, from DESIGN.md's formulas written out here: pixel centre (u, v), v up.
test::Image disc_image(Layout l, int n, const Radiance& rad, float outside = 0.0f) {
    test::Image im = test::constant_image(n, n, outside);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            double u = -1 + (2.0 * i + 1) / n, v = 1 - (2.0 * j + 1) / n, r = std::sqrt(u * u + v * v);
            const double half_diagonal = std::sqrt(2.0) / n;
            if (r - half_diagonal > 1) continue;  // wholly outside: left as junk, which must be ignored
            if (r > 1) {                          // straddles the rim: the rim's value
                u /= r;
                v /= r;
                r = 1;
            }
            Vec3 d;
            if (l == Layout::angular) {
                const double theta = pi * r, phi = std::atan2(v, u);
                d = {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
            } else {
                const double s = std::sqrt(1 - r * r);
                d = {2 * u * s, 2 * v * s, 1 - 2 * r * r};
            }
            const RGB val = rad(normalized(d));
            for (int c = 0; c < 3; ++c) im.at(i, j, c) = static_cast<float>(val[c]);
        }
    return im;
}

struct Baked {
    SHCoefficients radiance;
    BakeResult result;
};

BakeResult bake_files(const std::vector<std::string>& inputs, Layout layout = Layout::automatic, int order = 2,
                      const std::array<FaceTransform, 6>& transforms = {}) {
    BakeOptions o;
    o.inputs = inputs;
    o.layout = layout;
    o.order = order;
    o.threads = 2;
    o.face_transforms = transforms;
    return bake(o);
}

// Writes the environment in `layout` under dir and bakes it.
BakeResult bake_layout(const test::TempDir& dir, Layout layout, int f, const Radiance& rad, int order = 2) {
    const std::string stem = dir.file(to_string(layout) + std::to_string(f));
    if (layout == Layout::faces) {
        const char* names[6] = {"px", "nx", "py", "ny", "pz", "nz"};
        for (int face = 0; face < 6; ++face) test::write_image(stem + "_" + names[face] + ".exr", face_image(face, f, rad));
        return bake_files({stem + "_{face}.exr"}, Layout::automatic, order);
    }
    if (layout == Layout::exr_cube) {
        write_exr_cube(stem + ".exr", f, rad);
        return bake_files({stem + ".exr"}, Layout::automatic, order);
    }
    if (layout == Layout::angular || layout == Layout::mirrorball) {
        // Disc images are 4f across, about as many texels as six faces of f; outside the disc, junk.
        test::write_image(stem + ".exr", disc_image(layout, 4 * f, rad, 7.0f));
        return bake_files({stem + ".exr"}, layout, order);
    }
    test::write_image(stem + ".exr", cross_image(layout, f, rad));
    return bake_files({stem + ".exr"}, Layout::automatic, order);
}

RGB sky(const Vec3& d) {
    const double sun = std::pow(std::max(0.0, 0.48 * d.x + 0.6 * d.y + 0.64 * d.z), 8.0) * 4;
    return {0.3 + 0.5 * std::max(0.0, d.y) + sun + 0.2 * d.x, 0.4 + 0.3 * d.z * d.z + 0.8 * sun, 0.6 + 0.4 * d.y + 0.5 * sun};
}

using test::max_abs_difference;

constexpr Layout cube_layouts[] = {Layout::hcross, Layout::vcross, Layout::hstrip, Layout::vstrip, Layout::faces, Layout::exr_cube};
constexpr Layout all_layouts[] = {Layout::hcross, Layout::vcross, Layout::hstrip, Layout::vstrip, Layout::faces,
                                  Layout::exr_cube, Layout::angular, Layout::mirrorball};

// One smooth environment in every layout bakes to the coefficients of a fine lat-long bake of it,
// with an error that falls (about 4× per doubling: texel-centre sampling of a smooth function).
TEST(Layouts, OneEnvironmentAgreesInEveryLayout) {
    test::TempDir dir;
    test::write_image(dir.file("ref.exr"), test::latlong_image(2048, 1024, sky));
    const SHCoefficients reference = bake_files({dir.file("ref.exr")}).radiance;
    for (Layout l : all_layouts) {
        const double coarse = max_abs_difference(bake_layout(dir, l, 16, sky).radiance, reference);
        const double fine = max_abs_difference(bake_layout(dir, l, 64, sky).radiance, reference);
        EXPECT_LT(fine, coarse / 4) << to_string(l) << ": " << coarse << " -> " << fine;
        EXPECT_LT(fine, 2e-3 * reference.values[0][0]) << to_string(l);
    }
}

TEST(Layouts, WhiteFurnaceInEveryLayout) {
    test::TempDir dir;
    const double l00 = 2 * std::sqrt(pi);
    for (Layout l : all_layouts)
        for (int f : {1, 5, 32}) {
            if (l == Layout::exr_cube && f == 1) continue;  // OpenIO's cube needs a face of 2 or more texels to carry a direction
            const BakeResult r = bake_layout(dir, l, f, [](const Vec3&) { return RGB{1, 1, 1}; }, 6);
            EXPECT_NEAR(r.radiance.values[0][0], l00, 1e-12 * l00) << to_string(l) << " " << f;
            for (std::size_t i = 1; i < r.radiance.values.size(); ++i)
                EXPECT_NEAR(r.radiance.values[i][2], 0.0, 1e-12 * l00) << to_string(l) << " " << f << " index " << i;
        }
}

// Red toward +X, green toward +Y, blue toward +Z (and dimmer on the opposite faces): each colour's
// energy lands in the band-1 coefficient of its axis, positive, in every layout.
TEST(Layouts, OrientationOfALabelledEnvironment) {
    test::TempDir dir;
    const Radiance labelled = [](const Vec3& d) {
        const double ax = std::abs(d.x), ay = std::abs(d.y), az = std::abs(d.z);
        RGB v{0.1, 0.1, 0.1};
        if (ax >= ay && ax >= az) v[0] = d.x > 0 ? 1.0 : 0.2;
        if (ay >= ax && ay >= az) v[1] = d.y > 0 ? 1.0 : 0.2;
        if (az >= ax && az >= ay) v[2] = d.z > 0 ? 1.0 : 0.2;
        return v;
    };
    for (Layout l : all_layouts) {
        const SHCoefficients c = bake_layout(dir, l, 16, labelled).radiance;
        EXPECT_GT(c.at(1, 1)[0], 0.1) << to_string(l);   // red: +X
        EXPECT_GT(c.at(1, -1)[1], 0.1) << to_string(l);  // green: +Y
        EXPECT_GT(c.at(1, 0)[2], 0.1) << to_string(l);   // blue: +Z
        // Cube grids share the labelled faces' symmetries exactly; a disc's grid only approximately
        // (its texels straddle the face boundaries), so there the cross terms are small, not zero.
        const double zero = is_cube_layout(l) ? 1e-12 : 0.05;
        EXPECT_NEAR(c.at(1, -1)[0], 0.0, zero) << to_string(l);
        EXPECT_NEAR(c.at(1, 0)[0], 0.0, zero) << to_string(l);
        EXPECT_NEAR(c.at(1, 1)[1], 0.0, zero) << to_string(l);
        EXPECT_NEAR(c.at(1, 1)[2], 0.0, zero) << to_string(l);
    }
}

// OpenEXR's mapping: the library's face frames reproduce Imf::CubeMap::direction at every texel.
TEST(Layouts, OpenExrCubeMappingMatchesImfCubeMap) {
    const int f = 8;
    const Imath::Box2i dw({0, 0}, {f - 1, 6 * f - 1});
    const CubeArrangement arr = cube_arrangement(Layout::exr_cube, f, 6 * f, "test");
    for (int face = 0; face < 6; ++face)
        for (int py = 0; py < f; ++py)
            for (int px = 0; px < f; ++px) {
                const auto cf = static_cast<Imf::CubeMapFace>(face);
                const Imath::V2f pos = Imf::CubeMap::pixelPosition(cf, dw, Imath::V2f(float(px), float(py)));
                const Imath::V3f want = Imf::CubeMap::direction(cf, dw, Imath::V2f(float(px), float(py)));
                const FaceRegion& r = arr.faces[face];
                const Vec3 got = cube_texel_direction(r.frame, f, arr.grid, std::lround(pos.x) - r.x, std::lround(pos.y) - r.y);
                const Vec3 w = normalized({want.x, want.y, want.z});
                EXPECT_NEAR(got.x, w.x, 1e-6);
                EXPECT_NEAR(got.y, w.y, 1e-6);
                EXPECT_NEAR(got.z, w.z, 1e-6);
            }
}

// Seams: for every boundary texel of every face of every cross and strip, the texel just across the
// edge (found through the library's arrangement) holds nearly the same value of a smooth
// environment; a wrongly placed or turned face would put a distant direction there.
TEST(Layouts, EverySharedEdgeIsSeamless) {
    const int f = 32;
    const Radiance smooth = [](const Vec3& d) { return RGB{1 + d.x + 0.5 * d.y * d.z, 1 + d.y, 1 + d.z - 0.3 * d.x * d.y}; };
    for (Layout l : {Layout::hcross, Layout::vcross, Layout::hstrip, Layout::vstrip}) {
        const test::Image im = cross_image(l, f, smooth);
        const CubeArrangement arr = cube_arrangement(l, im.width, im.height, "test");
        int checked = 0;
        for (const FaceRegion& r : arr.faces)
            for (int k = 0; k < f; ++k)
                for (auto [a, b, da, db] : {std::tuple{0, k, -1, 0}, {f - 1, k, 1, 0}, {k, 0, 0, -1}, {k, f - 1, 0, 1}}) {
                    // A point one texel beyond the edge, in this face's plane, and the face that holds it.
                    const double u = -1 + (2.0 * (a + da) + 1) / f, v = -1 + (2.0 * (b + db) + 1) / f;
                    const Vec3 d = normalized(r.frame * Vec3{u, v, 1});
                    const FaceRegion* best = nullptr;
                    double best_z = -2;
                    for (const FaceRegion& g : arr.faces) {
                        const Vec3 lg = transpose(g.frame) * d;
                        if (lg.z > best_z) best_z = lg.z, best = &g;
                    }
                    const Vec3 lg = transpose(best->frame) * d;
                    const int ga = std::clamp(int(std::floor((lg.x / lg.z + 1) * f / 2)), 0, f - 1);
                    const int gb = std::clamp(int(std::floor((lg.y / lg.z + 1) * f / 2)), 0, f - 1);
                    for (int c = 0; c < 3; ++c)
                        EXPECT_NEAR(im.at(r.x + a, r.y + b, c), im.at(best->x + ga, best->y + gb, c), 0.2)
                            << to_string(l) << " face " << r.face << " texel " << a << "," << b;
                    ++checked;
                }
        EXPECT_EQ(checked, 6 * 4 * f);
    }
}

// A face stored turned 90° clockwise bakes like the standard cross once --face-rotate says so.
TEST(Layouts, PerFaceOverridesUndoAStoredRotation) {
    test::TempDir dir;
    const int f = 16;
    test::Image im = cross_image(Layout::hcross, f, sky);
    const test::Image standard = im;
    // Turn the +Y face (column 1, row 0) 90° clockwise in place: stored (a, b) = standard (b, f−1−a).
    for (int b = 0; b < f; ++b)
        for (int a = 0; a < f; ++a)
            for (int c = 0; c < 3; ++c) im.at(f + a, b, c) = standard.at(f + b, f - 1 - a, c);
    test::write_image(dir.file("std.exr"), standard);
    test::write_image(dir.file("rot.exr"), im);
    std::array<FaceTransform, 6> t{};
    t[2].rotate_cw = 90;
    const SHCoefficients want = bake_files({dir.file("std.exr")}).radiance;
    EXPECT_LT(max_abs_difference(bake_files({dir.file("rot.exr")}, Layout::automatic, 2, t).radiance, want), 1e-12);
    EXPECT_GT(max_abs_difference(bake_files({dir.file("rot.exr")}).radiance, want), 1e-3);
}

// The {face} placeholder accepts the common spellings.
TEST(Layouts, FacePlaceholderSpellings) {
    test::TempDir dir;
    const SHCoefficients want = bake_layout(dir, Layout::faces, 8, sky).radiance;
    for (auto names : {std::array<const char*, 6>{"posx", "negx", "posy", "negy", "posz", "negz"},
                       std::array<const char*, 6>{"+x", "-x", "+y", "-y", "+z", "-z"}}) {
        const std::string sub = dir.file(names[0]);
        std::filesystem::create_directory(sub);
        for (int face = 0; face < 6; ++face) test::write_image(sub + "/" + names[face] + ".exr", face_image(face, 8, sky));
        const BakeResult r = bake_files({sub + "/{face}.exr"});
        EXPECT_EQ(max_abs_difference(r.radiance, want), 0.0) << names[0];
        EXPECT_EQ(r.source.files.size(), 6u);
        EXPECT_EQ(r.source.files[4].face, "+Z");
    }
}

TEST(Layouts, HotTexelInACrossMatchesItsTexelIntegral) {
    test::TempDir dir;
    const int f = 8;
    // The −Z face of a vertical cross is stored turned 180°: its stored top-left texel is standard (f−1, f−1).
    test::Image im = test::constant_image(3 * f, 4 * f, 0.0f);
    for (int c = 0; c < 3; ++c) im.at(f + 0, 3 * f + 0, c) = 1;
    test::write_image(dir.file("hot.exr"), im);
    const SHCoefficients got = bake_files({dir.file("hot.exr")}, Layout::automatic, 4).radiance;
    // Brute force over standard −Z texel (f−1, f−1): sc, tc ∈ [1 − 2/f, 1].
    const GaussLegendre gl = gauss_legendre(30);
    SHCoefficients want(4);
    std::vector<double> y(25);
    for (std::size_t p = 0; p < gl.nodes.size(); ++p)
        for (std::size_t q = 0; q < gl.nodes.size(); ++q) {
            const double sc = 1 - 1.0 / f + gl.nodes[p] / f, tc = 1 - 1.0 / f + gl.nodes[q] / f;
            const double r2 = 1 + sc * sc + tc * tc;
            const double w = gl.weights[p] * gl.weights[q] / (f * f) / (r2 * std::sqrt(r2));
            eval_basis(4, gl_direction(5, sc, tc), y.data());
            for (int i = 0; i < 25; ++i) want.values[i][0] += w * y[i];
        }
    for (int i = 0; i < 25; ++i) EXPECT_NEAR(got.values[i][0], want.values[i][0], 1e-12) << i;
}

template <typename F>
void expect_bad_input(F&& f, const std::string& fragment) {
    try {
        f();
        ADD_FAILURE() << "no error; expected " << fragment;
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input) << e.what();
        EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
}

TEST(Layouts, BadInputNamesTheProblem) {
    test::TempDir dir;
    const char* names[6] = {"px", "nx", "py", "ny", "pz", "nz"};
    for (int face = 0; face < 6; ++face) test::write_image(dir.file(std::string("a_") + names[face] + ".exr"), face_image(face, face == 3 ? 4 : 8, sky));
    expect_bad_input([&] { bake_files({dir.file("a_{face}.exr")}); }, "faces must all be the same size");
    for (int face = 0; face < 6; ++face)
        test::write_image(dir.file(std::string("b_") + names[face] + ".exr"), face == 2 ? test::constant_image(8, 6, 1.0f) : face_image(face, 8, sky));
    expect_bad_input([&] { bake_files({dir.file("b_{face}.exr")}); }, "not square");
    for (int face = 0; face < 5; ++face) test::write_image(dir.file(std::string("c_") + names[face] + ".exr"), face_image(face, 8, sky));
    expect_bad_input([&] { bake_files({dir.file("c_{face}.exr")}); }, "no spelling finds all six face files");
    for (const char* n : {"right", "left", "top", "bottom", "front", "back"}) test::write_image(dir.file(std::string("d_") + n + ".exr"), face_image(0, 8, sky));
    expect_bad_input([&] { bake_files({dir.file("d_{face}.exr")}); }, "ambiguous");
    test::write_image(dir.file("square.exr"), test::constant_image(32, 32, 1.0f));
    expect_bad_input([&] { bake_files({dir.file("square.exr")}); }, "angular probe or a mirror ball");
    test::write_image(dir.file("uneven.exr"), test::constant_image(130, 96, 1.0f));
    expect_bad_input([&] { bake_files({dir.file("uneven.exr")}, Layout::hcross); }, "does not split into a 4x3 grid");
    write_exr_cube(dir.file("cube.exr"), 8, sky);
    expect_bad_input([&] { bake_files({dir.file("cube.exr")}, Layout::vstrip); }, "contradicts the file's OpenEXR envmap attribute (cube)");
    EXPECT_NO_THROW({
        BakeOptions o;
        o.inputs = {dir.file("cube.exr")};
        o.layout = Layout::vstrip;
        o.force_layout = true;
        bake(o);
    });
}

// With --face-names, right/left/… is accepted in the order given.
TEST(Layouts, FaceNamesFlagResolvesAmbiguousSpellings) {
    test::TempDir dir;
    const char* names[6] = {"right", "left", "top", "bottom", "front", "back"};
    for (int face = 0; face < 6; ++face) test::write_image(dir.file(std::string("e_") + names[face] + ".exr"), face_image(face, 8, sky));
    BakeOptions o;
    o.inputs = {dir.file("e_{face}.exr")};
    o.face_names = std::array<std::string, 6>{"right", "left", "top", "bottom", "front", "back"};
    const BakeResult r = bake(o);
    EXPECT_EQ(r.source.face_spelling, "--face-names");
    EXPECT_LT(max_abs_difference(r.radiance, bake_layout(dir, Layout::faces, 8, sky).radiance), 1e-15);
}

// Blank regions of a cross are not part of the result; non-zero data there is reported.
TEST(Layouts, BlankRegionsAreIgnoredAndReported) {
    test::TempDir dir;
    test::Image im = cross_image(Layout::hcross, 8, sky);
    const SHCoefficients clean = [&] {
        test::write_image(dir.file("clean.exr"), im);
        return bake_files({dir.file("clean.exr")}).radiance;
    }();
    for (int y = 0; y < 8; ++y)
        for (int x = 24; x < 32; ++x) im.at(x, y, 0) = 5;  // top-right blank
    test::write_image(dir.file("dirty.exr"), im);
    std::vector<std::string> warnings;
    BakeOptions o;
    o.inputs = {dir.file("dirty.exr")};
    o.warning = [&](const std::string& s) { warnings.push_back(s); };
    const BakeResult r = bake(o);
    EXPECT_EQ(max_abs_difference(r.radiance, clean), 0.0);
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find("top-right blank"), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[0].find("64 non-zero texel(s)"), std::string::npos) << warnings[0];
    // Data in several blanks (a one-texel bleed round every face, say): one warning naming each.
    for (int x = 0; x < 8; ++x) im.at(x, 16, 1) = 2;  // bottom-left blank, 8 texels
    test::write_image(dir.file("bleed.exr"), im);
    warnings.clear();
    o.inputs = {dir.file("bleed.exr")};
    EXPECT_EQ(max_abs_difference(bake(o).radiance, clean), 0.0);
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_NE(warnings[0].find(": 2 blank regions of the hcross hold 72 non-zero texels ("), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[0].find("top-right blank (column 3, row 0): 64"), std::string::npos) << warnings[0];
    EXPECT_NE(warnings[0].find("bottom-left blank (column 0, row 2): 8"), std::string::npos) << warnings[0];
}

// A 6x8 Radiance cross whose irradiance has a long, nearly flat valley, along which an unbounded
// minimum search crawls at a step of ~1e-9 rad for seconds. The search's moves are bounded
// (diagnostics.h); the minimum found is still at or below the best of the 4096-direction scan.
TEST(Diagnostics, MinimumSearchIsBoundedAlongAFlatValley) {
    BakeOptions o;
    o.inputs = {std::string(SHPROBE_SOURCE_DIR) + "/testdata/fuzz-regressions/image/vcross_6x8_long_flat_valley.hdr"};
    o.threads = 1;
    const auto start = std::chrono::steady_clock::now();
    const BakeResult r = bake(o);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    // Generous for a sanitizer build on a loaded machine; the bounded search needs milliseconds.
    EXPECT_LT(seconds, 2.0);
    std::vector<double> y(static_cast<std::size_t>(coefficient_count(r.irradiance.order)));
    for (std::size_t c = 0; c < 3; ++c) {
        double lattice = INFINITY;
        for (const Vec3& n : comparison_directions()) {
            eval_basis(r.irradiance.order, n, y.data());
            double e = 0;
            for (std::size_t i = 0; i < y.size(); ++i) e += r.irradiance.values[i][c] * y[i];
            lattice = std::min(lattice, e);
        }
        EXPECT_LE(r.minimum[c].value, lattice) << c;
        EXPECT_LT(r.minimum[c].value, 0) << c;  // this map rings: its order-2 irradiance dips below zero
    }
}

}  // namespace
}  // namespace shprobe
