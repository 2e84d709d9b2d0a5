// The preview picture: its documented size and panels, shading checked pixel by pixel against the
// formula of include/shprobe/preview.h, the light's direction found where it must be, determinism,
// and `bake --preview` end to end.
#include <shprobe/error.h>
#include <shprobe/frame.h>
#include <shprobe/latlong.h>
#include <shprobe/preview.h>

#include "support.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

namespace shprobe {
namespace {

namespace fs = std::filesystem;
using test::run_shprobe;

constexpr double pi = std::numbers::pi;

// A distant light of irradiance `irradiance` (at normal incidence) arriving from direction `to_light`:
// radiance δ(ω − l), so L_lm = I Y_lm(l) and E_lm = Â_l I Y_lm(l).
SHCoefficients directional_irradiance(const Vec3& to_light, double irradiance, int order = 2) {
    SHCoefficients radiance(order);
    const std::vector<double> y = eval_basis(order, normalized(to_light));
    for (std::size_t i = 0; i < y.size(); ++i) radiance.values[i] = {irradiance * y[i], irradiance * y[i], irradiance * y[i]};
    return irradiance_from_radiance(radiance);
}

// The order-N irradiance of that light by the addition theorem, independent of the SH code:
// E(n) = I Σ_l Â_l (2l+1)/(4π) P_l(n·l).
double directional_closed_form(const Vec3& n, const Vec3& to_light, double irradiance) {
    const double c = n.x * to_light.x + n.y * to_light.y + n.z * to_light.z;
    const double p[3] = {1, c, 0.5 * (3 * c * c - 1)};
    const double a[3] = {pi, 2 * pi / 3, pi / 4};
    double e = 0;
    for (int l = 0; l <= 2; ++l) e += a[l] * (2 * l + 1) / (4 * pi) * p[l];
    return irradiance * e;
}

const Vec3 sun = normalized({0.5, 0.6, 0.62});  // above, toward +X and +Z: visible from the front

double lum(const PreviewImage& im, int x, int y) { return 0.2126 * im.at(x, y, 0) + 0.7152 * im.at(x, y, 1) + 0.0722 * im.at(x, y, 2); }

// The preview pixel of a sphere panel where the normal (canonical frame) is n; n must face the view.
std::pair<int, int> sphere_pixel(PreviewPanel panel, const Vec3& n) {
    const bool front = panel == PreviewPanel::sh_front || panel == PreviewPanel::reference_front;
    const double u = front ? -n.x : n.x, v = n.y;
    const PreviewRect r = preview_panel_rect(panel);
    return {r.x + static_cast<int>(std::floor(preview_sphere_centre + u * preview_sphere_radius)),
            r.y + static_cast<int>(std::floor(preview_sphere_centre - v * preview_sphere_radius))};
}

// The normal a sphere pixel's centre shows (the inverse of sphere_pixel, exact at pixel centres).
Vec3 sphere_normal(PreviewPanel panel, int x, int y) {
    const bool front = panel == PreviewPanel::sh_front || panel == PreviewPanel::reference_front;
    const PreviewRect r = preview_panel_rect(panel);
    const double u = (x - r.x + 0.5 - preview_sphere_centre) / preview_sphere_radius, v = (preview_sphere_centre - (y - r.y + 0.5)) / preview_sphere_radius;
    const double z = std::sqrt(std::max(0.0, 1 - u * u - v * v));
    return front ? Vec3{-u, v, z} : Vec3{u, v, -z};
}

unsigned char srgb8(double linear) {
    const double v = std::clamp(linear, 0.0, 1.0);
    const double e = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
    return static_cast<unsigned char>(std::lround(e * 255));
}

PreviewImage decode_png_file(const std::string& path, int* channels = nullptr, OIIO::TypeDesc* format = nullptr) {
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << OIIO::geterror();
    if (!in) return {};
    PreviewImage im{in->spec().width, in->spec().height, {}};
    if (channels) *channels = in->spec().nchannels;
    if (format) *format = in->spec().format;
    im.rgb.resize(static_cast<std::size_t>(im.width) * im.height * 3);
    in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, im.rgb.data());
    return im;
}

// PNG bytes read back through a file.
PreviewImage decode_png(const std::string& bytes, int* channels = nullptr, OIIO::TypeDesc* format = nullptr) {
    test::TempDir dir;
    const std::string path = dir.file("p.png");
    {
        std::ofstream f(path, std::ios::binary);
        f << bytes;
    }
    return decode_png_file(path, channels, format);
}

// One code value of rounding, and one more for float versus double arithmetic near a rounding edge.
constexpr int code_tolerance = 1;

// A reference of one direction at a time, as PreviewInputs::reference takes it (a row at once).
std::function<void(std::span<const Vec3>, std::span<RGB>)> each_direction(std::function<RGB(const Vec3&)> f) {
    return [f = std::move(f)](std::span<const Vec3> d, std::span<RGB> out) {
        for (std::size_t i = 0; i < d.size(); ++i) out[i] = f(d[i]);
    };
}

TEST(Preview, HasTheDocumentedSizeAndIsAn8BitRgbPng) {
    PreviewInputs in;
    in.irradiance = directional_irradiance(sun, 3.0);
    const PreviewImage im = render_preview(in);
    EXPECT_EQ(im.width, preview_width);
    EXPECT_EQ(im.height, preview_height);
    EXPECT_EQ(im.width, 1072);
    EXPECT_EQ(im.height, 640);
    ASSERT_EQ(im.rgb.size(), 1072u * 640u * 3u);

    int channels = 0;
    OIIO::TypeDesc format;
    const std::string png = encode_png(im);
    ASSERT_GT(png.size(), 8u);
    EXPECT_EQ(png.substr(1, 3), "PNG");
    const PreviewImage back = decode_png(png, &channels, &format);
    EXPECT_EQ(back.width, 1072);
    EXPECT_EQ(back.height, 640);
    EXPECT_EQ(channels, 3);
    EXPECT_EQ(format, OIIO::TypeDesc::UINT8);
    EXPECT_EQ(back.rgb, im.rgb);  // lossless
    // No time chunk: the bytes depend on the picture alone.
    EXPECT_EQ(png.find("tIME"), std::string::npos);
}

TEST(Preview, PanelsLieWhereTheHeaderSays) {
    const PreviewRect src = preview_panel_rect(PreviewPanel::source), irr = preview_panel_rect(PreviewPanel::irradiance);
    EXPECT_EQ(src.x, 16);
    EXPECT_EQ(src.y, 32);
    EXPECT_EQ(src.width, 512);
    EXPECT_EQ(src.height, 256);
    EXPECT_EQ(irr.x, 544);
    EXPECT_EQ(irr.y, 32);
    const PreviewPanel spheres[] = {PreviewPanel::sh_front, PreviewPanel::sh_back, PreviewPanel::reference_front, PreviewPanel::reference_back};
    for (int k = 0; k < 4; ++k) {
        const PreviewRect r = preview_panel_rect(spheres[k]);
        EXPECT_EQ(r.x, 16 + k * 264);
        EXPECT_EQ(r.y, 328);
        EXPECT_EQ(r.width, 248);
        EXPECT_EQ(r.height, 248);
        EXPECT_LE(r.x + r.width, preview_width - 16);
    }
    EXPECT_EQ(irr.x + irr.width, preview_width - 16);
}

TEST(Preview, TheLitSphereIsBrighterTowardTheLightAndShadedByTheFormula) {
    PreviewInputs in;
    in.irradiance = directional_irradiance(sun, 3.0);
    const PreviewImage im = render_preview(in);
    const double k = preview_scale(in.irradiance, 0);

    // Front view: the point facing the light against the point mirrored through the disc's centre.
    const auto [tx, ty] = sphere_pixel(PreviewPanel::sh_front, sun);
    const auto [ax, ay] = sphere_pixel(PreviewPanel::sh_front, {-sun.x, -sun.y, sun.z});
    EXPECT_GT(lum(im, tx, ty), lum(im, ax, ay) + 100) << "toward " << lum(im, tx, ty) << ", away " << lum(im, ax, ay);
    // +X is on the left of the front view: a light toward +X brightens the left half.
    EXPECT_LT(tx, preview_panel_rect(PreviewPanel::sh_front).x + 124);
    // Back view (+X on the right): the light's side (+Y, +X) against the opposite one.
    const Vec3 lit_back = normalized({sun.x, sun.y, -0.3}), dark_back = normalized({-sun.x, -sun.y, -0.3});
    const auto [bx, by] = sphere_pixel(PreviewPanel::sh_back, lit_back);
    const auto [dx, dy] = sphere_pixel(PreviewPanel::sh_back, dark_back);
    EXPECT_GT(lum(im, bx, by), lum(im, dx, dy) + 40);
    EXPECT_GT(bx, preview_panel_rect(PreviewPanel::sh_back).x + 124);

    // Every pixel well inside the discs is (0.8/π) E(n) · k through the sRGB encoding, E by the
    // addition theorem.
    int checked = 0, hatched = 0;
    for (PreviewPanel panel : {PreviewPanel::sh_front, PreviewPanel::sh_back}) {
        const PreviewRect r = preview_panel_rect(panel);
        for (int y = r.y; y < r.y + r.height; y += 7)
            for (int x = r.x; x < r.x + r.width; x += 7) {
                const double u = (x - r.x + 0.5 - preview_sphere_centre) / preview_sphere_radius, v = (preview_sphere_centre - (y - r.y + 0.5)) / preview_sphere_radius;
                if (u * u + v * v > 0.95 * 0.95) continue;
                const Vec3 n = sphere_normal(panel, x, y);
                const double e = directional_closed_form(n, sun, 3.0);
                // The order-2 clamped cosine rings below zero around n·l = −0.5: hatched there.
                if (e < -1e-3 && (x + y) % preview_hatch_period == 0) {
                    for (int c = 0; c < 3; ++c) ASSERT_EQ(im.at(x, y, c), std::lround(preview_hatch[c] * 255)) << x << "," << y;
                    ++hatched;
                    continue;
                }
                if (std::abs(e) < 1e-3) continue;  // the sign, and so the hatch, is a rounding away
                const unsigned char expected = srgb8(k * preview_albedo / pi * e);
                for (int c = 0; c < 3; ++c) ASSERT_NEAR(im.at(x, y, c), expected, code_tolerance) << x << "," << y;
                ++checked;
            }
    }
    EXPECT_GT(checked, 1000);
    EXPECT_GT(hatched, 5);
}

TEST(Preview, TheIrradianceMapPeaksAtTheLightsDirection) {
    // The float map: its brightest texel holds the light's direction, and every texel is the closed form.
    const std::vector<float> map = irradiance_latlong(directional_irradiance(sun, 2.0), frame_matrix({}), 512, 256);
    std::size_t best = 0;
    for (std::size_t i = 0; i < 512u * 256u; ++i) {
        if (map[i * 3] > map[best * 3]) best = i;
        const int x = static_cast<int>(i % 512), y = static_cast<int>(i / 512);
        const double e = directional_closed_form(latlong_direction((x + 0.5) / 512, (y + 0.5) / 256), sun, 2.0);
        ASSERT_NEAR(map[i * 3], e, 1e-6 * 2.0 + 1e-6 * std::abs(e)) << x << "," << y;  // float storage
    }
    const double sun_x = (std::atan2(sun.x, sun.z) / (2 * pi) + 0.5) * 512, sun_y = (0.5 - std::asin(sun.y) / pi) * 256;
    EXPECT_NEAR(static_cast<double>(best % 512) + 0.5, sun_x, 1.0);
    EXPECT_NEAR(static_cast<double>(best / 512) + 0.5, sun_y, 1.0);

    // The picture: the centroid of the brightest pixels of the irradiance panel (the ticks that point
    // at the expected place left out, symmetrically) is there within two pixels.
    PreviewInputs in;
    in.irradiance = directional_irradiance(sun, 2.0);
    const PreviewImage im = render_preview(in);
    const PreviewRect r = preview_panel_rect(PreviewPanel::irradiance);
    const int ex = static_cast<int>(best % 512), ey = static_cast<int>(best / 512);  // the ticks point at the texel
    auto tick = [&](int x, int y) {
        const int dx = std::abs(x - ex), dy = std::abs(y - ey);
        return (dx <= 1 && dy >= 6 && dy <= 16) || (dy <= 1 && dx >= 6 && dx <= 16);
    };
    double top = -1;
    for (int y = 0; y < r.height; ++y)
        for (int x = 0; x < r.width; ++x)
            if (!tick(x, y)) top = std::max(top, lum(im, r.x + x, r.y + y));
    double sx = 0, sy = 0, n = 0;
    for (int y = 0; y < r.height; ++y)
        for (int x = 0; x < r.width; ++x)
            if (!tick(x, y) && lum(im, r.x + x, r.y + y) == top) sx += x + 0.5, sy += y + 0.5, n += 1;
    ASSERT_GT(n, 0);
    EXPECT_NEAR(sx / n, sun_x, 2.0);
    EXPECT_NEAR(sy / n, sun_y, 2.0);
    // And the ticks are drawn there: light pixels at the four arms.
    EXPECT_GT(im.at(r.x + ex + 10, r.y + ey, 0), 200);
    EXPECT_GT(im.at(r.x + ex, r.y + ey - 10, 0), 200);
    EXPECT_EQ(im.at(r.x + ex + 10, r.y + ey + 1, 0), 0);  // the dark outline beside an arm
}

TEST(Preview, TheFrameMatrixMovesTheLightOnTheMaps) {
    // A yaw of 90° carries canonical +Z to output +X: a light at output +X then sits at the map's
    // centre column (canonical +Z), on the equator.
    FrameOptions f;
    f.yaw_degrees = 90;
    const Mat3 m = frame_matrix(f);
    const Vec3 out_x = m * Vec3{0, 0, 1};
    ASSERT_NEAR(out_x.x, 1, 1e-12);
    const std::vector<float> map = irradiance_latlong(directional_irradiance({1, 0, 0}, 1.0), m, 512, 256);
    std::size_t best = 0;
    for (std::size_t i = 0; i < 512u * 256u; ++i)
        if (map[i * 3] > map[best * 3]) best = i;
    EXPECT_NEAR(static_cast<double>(best % 512) + 0.5, 256, 1.0);
    EXPECT_NEAR(static_cast<double>(best / 512) + 0.5, 128, 1.0);

    // And on the spheres: the front view (canonical +Z, now output +X) faces the light.
    PreviewInputs in;
    in.irradiance = directional_irradiance({1, 0, 0}, 1.0);
    in.frame_matrix = m;
    const PreviewImage im = render_preview(in);
    const auto [fx, fy] = sphere_pixel(PreviewPanel::sh_front, {0, 0, 1});
    const auto [bx, by] = sphere_pixel(PreviewPanel::sh_back, {0, 0, -1});
    EXPECT_GT(lum(im, fx, fy), lum(im, bx, by) + 100);
}

TEST(Preview, LabelsAreDrawn) {
    PreviewInputs in;
    in.irradiance = directional_irradiance(sun, 1.0);
    const PreviewImage im = render_preview(in);
    const unsigned char background = static_cast<unsigned char>(std::lround(preview_background * 255));
    auto ink_pixels = [&](const PreviewRect& r) {
        int n = 0;
        for (int y = r.y; y < r.y + r.height; ++y)
            for (int x = r.x; x < r.x + r.width; ++x) n += im.at(x, y, 0) > background + 100 ? 1 : 0;
        return n;
    };
    for (PreviewPanel p : {PreviewPanel::source, PreviewPanel::irradiance, PreviewPanel::sh_front, PreviewPanel::sh_back,
                           PreviewPanel::reference_front, PreviewPanel::reference_back})
        EXPECT_GT(ink_pixels(preview_label_rect(p)), 40) << static_cast<int>(p);
    EXPECT_GT(ink_pixels(preview_group_label_rect(false)), 100);
    EXPECT_GT(ink_pixels(preview_group_label_rect(true)), 100);
    // The caption line at the bottom.
    EXPECT_GT(ink_pixels({16, 612, 1040, 24}), 200);
    // Nothing but background between the panels (margins stay clear of ink).
    EXPECT_EQ(ink_pixels({528, 40, 16, 240}), 0);
}

TEST(Preview, MissingSourceAndReferenceAreSaidAndTheLayoutStays) {
    PreviewInputs in;
    in.irradiance = directional_irradiance(sun, 1.0);
    const PreviewImage im = render_preview(in);
    const PreviewRect src = preview_panel_rect(PreviewPanel::source);
    // The note in the middle of the source panel, dim text on a darker panel.
    int note = 0;
    for (int y = src.y + 118; y < src.y + 140; ++y)
        for (int x = src.x + 100; x < src.x + 412; ++x) note += im.at(x, y, 0) > 100 ? 1 : 0;
    EXPECT_GT(note, 100);
    EXPECT_EQ(im.at(src.x + 20, src.y + 200, 0), static_cast<unsigned char>(std::lround(0.06 * 255)));
    // No disc in the reference panels: their centres are background or the note's text.
    const PreviewRect ref = preview_panel_rect(PreviewPanel::reference_front);
    const unsigned char background = static_cast<unsigned char>(std::lround(preview_background * 255));
    EXPECT_EQ(im.at(ref.x + 124, ref.y + 40, 0), background);
    EXPECT_EQ(im.at(ref.x + 124, ref.y + 200, 0), background);
}

TEST(Preview, SourceAndReferencePanelsShowTheirInputs) {
    // A source grid of two halves (left dim, right bright) and a reference of the exact clamped cosine.
    RadianceGrid grid{8, 4, std::vector<double>(8 * 4 * 3)};
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 8; ++i)
            for (int c = 0; c < 3; ++c) grid.rgb[(j * 8 + i) * 3 + c] = i < 4 ? 0.05 * (c + 1) : 0.4;
    PreviewInputs in;
    in.source = grid;
    in.irradiance = directional_irradiance(sun, 3.0);
    in.reference = each_direction([](const Vec3& n) {
        const double e = 3.0 * std::max(0.0, n.x * sun.x + n.y * sun.y + n.z * sun.z);
        return RGB{e, e, e};
    });
    const PreviewImage im = render_preview(in);
    const double k = preview_scale(in.irradiance, 0);
    const PreviewRect src = preview_panel_rect(PreviewPanel::source);
    // Panel pixel (x, y) shows grid cell (x·8/512, y·4/256): far from the marks.
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(im.at(src.x + 40, src.y + 200, c), srgb8(k * 0.05 * (c + 1)), code_tolerance);
        EXPECT_NEAR(im.at(src.x + 470, src.y + 200, c), srgb8(k * 0.4), code_tolerance);
    }
    int checked = 0;
    for (PreviewPanel panel : {PreviewPanel::reference_front, PreviewPanel::reference_back}) {
        const PreviewRect r = preview_panel_rect(panel);
        for (int y = r.y + 20; y < r.y + 228; y += 9)
            for (int x = r.x + 20; x < r.x + 228; x += 9) {
                const double u = (x - r.x + 0.5 - preview_sphere_centre) / preview_sphere_radius, v = (preview_sphere_centre - (y - r.y + 0.5)) / preview_sphere_radius;
                if (u * u + v * v > 0.9) continue;
                const Vec3 n = sphere_normal(panel, x, y);
                const double e = 3.0 * std::max(0.0, n.x * sun.x + n.y * sun.y + n.z * sun.z);
                ASSERT_NEAR(im.at(x, y, 1), srgb8(k * preview_albedo / pi * e), code_tolerance) << x << "," << y;
                ++checked;
            }
    }
    EXPECT_GT(checked, 500);
}

TEST(Preview, TheDisplayTransformAndExposureAreApplied) {
    PreviewInputs in;
    in.irradiance = directional_irradiance(sun, 3.0);
    // A linear "display" (clamp only): sphere pixels are k · (0.8/π) E · 2^EV in code values.
    PreviewOptions options;
    options.exposure_ev = -1;
    options.display = [](float* rgb, std::size_t n) {
        for (std::size_t i = 0; i < n * 3; ++i) rgb[i] = std::clamp(rgb[i], 0.0f, 1.0f);
    };
    options.display_name = "linear";
    const PreviewImage im = render_preview(in, options);
    const double k = preview_scale(in.irradiance, -1);
    EXPECT_DOUBLE_EQ(k, preview_scale(in.irradiance, 0) / 2);
    const auto [x, y] = sphere_pixel(PreviewPanel::sh_front, normalized({0.2, 0.3, 0.9}));
    const Vec3 n = sphere_normal(PreviewPanel::sh_front, x, y);
    const double expected = std::clamp(k * preview_albedo / pi * directional_closed_form(n, sun, 3.0), 0.0, 1.0) * 255;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(im.at(x, y, c), expected, code_tolerance);
    // The same pixel through the default sRGB transform is brighter (the encoding lifts mid-tones).
    PreviewOptions srgb;
    srgb.exposure_ev = -1;
    EXPECT_GT(render_preview(in, srgb).at(x, y, 0), im.at(x, y, 0) + 20);

    // A transform that paints every pixel one colour: every panel pixel (away from marks) shows it.
    PreviewOptions red;
    red.display = [](float* rgb, std::size_t pixels) {
        for (std::size_t i = 0; i < pixels; ++i) rgb[i * 3] = 1, rgb[i * 3 + 1] = 0, rgb[i * 3 + 2] = 0.5f;
    };
    const PreviewImage painted = render_preview(in, red);
    const PreviewRect irr = preview_panel_rect(PreviewPanel::irradiance);
    EXPECT_EQ(painted.at(irr.x + 20, irr.y + 200, 0), 255);
    EXPECT_EQ(painted.at(irr.x + 20, irr.y + 200, 1), 0);
    EXPECT_EQ(painted.at(irr.x + 20, irr.y + 200, 2), 128);
}

TEST(Preview, TheKeyPutsTheMeanRadianceAtEighteenPercent) {
    // The white furnace, L = 1: E_00 = π · 2√π, the mean radiance 1, k = 0.18 · 2^EV.
    SHCoefficients furnace(2);
    furnace.values[0] = {2 * pi * std::sqrt(pi), 2 * pi * std::sqrt(pi), 2 * pi * std::sqrt(pi)};
    EXPECT_NEAR(preview_scale(furnace, 0), 0.18, 1e-15);
    EXPECT_NEAR(preview_scale(furnace, 2), 0.72, 1e-15);
    // Every pixel of the irradiance panel is then 0.18 (E/π = 1), and so is the source's.
    PreviewInputs in;
    in.irradiance = furnace;
    in.source = RadianceGrid{2, 1, {1, 1, 1, 1, 1, 1}};
    const PreviewImage im = render_preview(in);
    for (PreviewPanel p : {PreviewPanel::source, PreviewPanel::irradiance}) {
        const PreviewRect r = preview_panel_rect(p);
        EXPECT_NEAR(im.at(r.x + 30, r.y + 200, 1), srgb8(0.18), code_tolerance);
    }
    // A black map has no key: k = 2^EV.
    EXPECT_EQ(preview_scale(SHCoefficients(2), 1), 2.0);
}

TEST(Preview, IsByteIdenticalForAnyThreadCount) {
    PreviewInputs in;
    in.irradiance = directional_irradiance(sun, 3.0, 4);
    in.reference = each_direction([](const Vec3& n) {
        const double e = 3.0 * std::max(0.0, n.x * sun.x + n.y * sun.y + n.z * sun.z);
        return RGB{e, 0.5 * e, 0.25 * e};
    });
    PreviewOptions one, three;
    one.threads = 1;
    three.threads = 3;
    const std::string a = encode_png(render_preview(in, one));
    EXPECT_EQ(a, encode_png(render_preview(in, three)));
    EXPECT_EQ(a, encode_png(render_preview(in, one)));
}

TEST(Preview, NegativeIrradianceIsHatchedNotHidden) {
    // E(n) = Y00 + Y10(n) = 0.282 + 0.489 z: negative for z < −0.577, i.e. around the back view's centre.
    SHCoefficients e(2);
    e.values[0] = {1, 1, 1};
    e.values[static_cast<std::size_t>(sh_index(1, 0))] = {1, 1, 1};
    PreviewInputs in;
    in.irradiance = e;
    const PreviewImage im = render_preview(in);
    auto hatched = [&](PreviewPanel panel) {
        const PreviewRect r = preview_panel_rect(panel);
        int n = 0;
        for (int y = r.y + 84; y < r.y + 164; ++y)
            for (int x = r.x + 84; x < r.x + 164; ++x) {
                const bool is_hatch = im.at(x, y, 0) == 217 && im.at(x, y, 1) == 51 && im.at(x, y, 2) == 153;
                if (is_hatch) {
                    EXPECT_EQ((x + y) % preview_hatch_period, 0) << x << "," << y;
                }
                n += is_hatch ? 1 : 0;
            }
        return n;
    };
    EXPECT_EQ(hatched(PreviewPanel::sh_front), 0);
    EXPECT_GT(hatched(PreviewPanel::sh_back), 80 * 80 / preview_hatch_period - 80);
    // Between the hatch lines the negative region is black (clamped by the display).
    const PreviewRect back = preview_panel_rect(PreviewPanel::sh_back);
    const int x = back.x + 124, y = back.y + 124 + ((back.x + back.y + 248) % preview_hatch_period == 0 ? 1 : 0);
    EXPECT_EQ(im.at(x, y, 0), 0);
}

void expect_usage_error(const PreviewInputs& in, const std::string& fragment) {
    try {
        render_preview(in);
        ADD_FAILURE() << "no throw, expected: " << fragment;
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::usage);
        EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
}

TEST(Preview, RefusesInputsOutOfContract) {
    PreviewInputs in;
    expect_usage_error(in, "preview: irradiance: expected (order+1)^2 coefficients, got 0");
    in.irradiance = directional_irradiance(sun, 1.0);
    in.source = RadianceGrid{4, 2, std::vector<double>(5)};
    expect_usage_error(in, "preview: source: a 4x2 grid needs 24 values, got 5");
}

// ---------------------------------------------------------------------------------------------------
// bake --preview

const std::string sample = std::string(SHPROBE_SOURCE_DIR) + "/testdata/sample_sky.exr";

TEST(PreviewCli, BakeWritesThePictureBesideTheResult) {
    test::TempDir dir;
    const std::string out = dir.file("sky.json"), png = dir.file("sky.png");
    const test::ProcessResult r = run_shprobe({"bake", sample, "-o", out, "--preview", png, "--threads", "1"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(out));
    int channels = 0;
    OIIO::TypeDesc format;
    const PreviewImage im = decode_png_file(png, &channels, &format);
    EXPECT_EQ(im.width, preview_width);
    EXPECT_EQ(im.height, preview_height);
    EXPECT_EQ(channels, 3);
    EXPECT_EQ(format, OIIO::TypeDesc::UINT8);
    // The sample's sun is above the horizon, toward +X of +Z: the front sphere's upper left (+X, +Y)
    // is brighter than its lower right.
    const auto [tx, ty] = sphere_pixel(PreviewPanel::sh_front, normalized({0.4, 0.6, 0.7}));
    const auto [ax, ay] = sphere_pixel(PreviewPanel::sh_front, normalized({-0.4, -0.6, 0.7}));
    EXPECT_GT(lum(im, tx, ty), lum(im, ax, ay) + 30);
    // The bake keeps a thumbnail of the map for the source panel: its sky (blue, upper quarter) is
    // bluer than its ground (lower quarter); and the reference spheres are lit the same way.
    const PreviewRect src = preview_panel_rect(PreviewPanel::source);
    const int cx = src.x + src.width / 8, sky_y = src.y + src.height / 4, ground_y = src.y + 3 * src.height / 4;
    EXPECT_GT(im.at(cx, sky_y, 2) - im.at(cx, sky_y, 0), im.at(cx, ground_y, 2) - im.at(cx, ground_y, 0) + 20);
    const auto [rx, ry] = sphere_pixel(PreviewPanel::reference_front, normalized({0.4, 0.6, 0.7}));
    const auto [bx, by] = sphere_pixel(PreviewPanel::reference_front, normalized({-0.4, -0.6, 0.7}));
    EXPECT_GT(lum(im, rx, ry), lum(im, bx, by) + 30);

    // Byte-identical for another thread count and an exposure that changes the picture.
    const std::string png3 = dir.file("sky3.png"), bright = dir.file("bright.png");
    ASSERT_EQ(run_shprobe({"bake", sample, "--preview", png3, "--threads", "3", "-q"}).exit_code, 0);
    EXPECT_EQ(test::read_text_file(png), test::read_text_file(png3));
    ASSERT_EQ(run_shprobe({"bake", sample, "--preview", bright, "--preview-exposure", "1", "-q"}).exit_code, 0);
    const PreviewImage b = decode_png_file(bright);
    EXPECT_GT(lum(b, ax, ay), lum(im, ax, ay) + 10);
}

// render --preview draws from a saved result what bake --preview drew from the bake: the same
// irradiance panel and SH spheres pixel for pixel (the same coefficients, frame and display), and
// says that the source and the reference are not in a result.
TEST(PreviewCli, RenderDrawsTheSamePictureFromTheSavedResult) {
    test::TempDir dir;
    const std::string out = dir.file("sky.json"), baked = dir.file("baked.png"), rendered = dir.file("rendered.png");
    ASSERT_EQ(run_shprobe({"bake", sample, "-o", out, "--yaw", "30", "--preview", baked, "-q"}).exit_code, 0);
    const test::ProcessResult r = run_shprobe({"render", out, "--preview", rendered});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    const PreviewImage a = decode_png_file(baked), b = decode_png_file(rendered);
    ASSERT_EQ(b.width, preview_width);
    ASSERT_EQ(b.height, preview_height);
    for (PreviewPanel panel : {PreviewPanel::irradiance, PreviewPanel::sh_front, PreviewPanel::sh_back}) {
        const PreviewRect rect = preview_panel_rect(panel);
        int differing = 0;
        for (int y = rect.y; y < rect.y + rect.height; ++y)
            for (int x = rect.x; x < rect.x + rect.width; ++x)
                for (int c = 0; c < 3; ++c) differing += a.at(x, y, c) != b.at(x, y, c);
        EXPECT_EQ(differing, 0) << static_cast<int>(panel);
    }
    // The source panel of the render is the dark "not available" one; the bake's shows the sky.
    const PreviewRect src = preview_panel_rect(PreviewPanel::source);
    const int x = src.x + src.width / 8, y = src.y + src.height / 4;
    EXPECT_GT(lum(a, x, y), lum(b, x, y) + 40);

    // With -o too, both are written; neither is a usage error (exit 2) that names what is missing.
    ASSERT_EQ(run_shprobe({"render", out, "-o", dir.file("e.exr"), "--preview", dir.file("both.png")}).exit_code, 0);
    EXPECT_TRUE(fs::exists(dir.file("e.exr")));
    EXPECT_EQ(test::read_text_file(dir.file("both.png")), test::read_text_file(rendered));
    const test::ProcessResult none = run_shprobe({"render", out});
    EXPECT_EQ(none.exit_code, 2);
    EXPECT_NE(none.err.find("nothing to write"), std::string::npos) << none.err;
    const test::ProcessResult bad = run_shprobe({"render", out, "--preview", dir.file("p.jpg")});
    EXPECT_EQ(bad.exit_code, 2);
    EXPECT_NE(bad.err.find("--preview:"), std::string::npos) << bad.err;
    EXPECT_FALSE(fs::exists(dir.file("p.jpg")));
}

// --preview-display and --preview-view choose OpenColorIO's display transform: the built-in ACES
// SDR view draws other pixels than the default un-tone-mapped sRGB; unknown names are usage errors
// naming the flag and listing the known ones, before anything is baked or written.
TEST(PreviewCli, DisplayAndViewChooseTheTransform) {
    test::TempDir dir;
    const std::string plain = dir.file("plain.png"), aces = dir.file("aces.png");
    ASSERT_EQ(run_shprobe({"bake", sample, "--preview", plain, "-q"}).exit_code, 0);
    ASSERT_EQ(run_shprobe({"bake", sample, "--preview", aces, "--preview-display", "sRGB - Display", "--preview-view", "ACES 1.0 - SDR Video", "-q"})
                  .exit_code,
              0);
    const PreviewImage a = decode_png_file(plain), b = decode_png_file(aces);
    const auto [x, y] = sphere_pixel(PreviewPanel::sh_front, normalized({0.4, 0.6, 0.7}));
    EXPECT_NE(lum(a, x, y), lum(b, x, y));
    const test::ProcessResult view = run_shprobe({"bake", sample, "-o", dir.file("r.json"), "--preview", dir.file("v.png"), "--preview-view", "Nope"});
    EXPECT_EQ(view.exit_code, 2);
    EXPECT_NE(view.err.find("--preview-view: unknown view \"Nope\" of \"sRGB - Display\" (known: Un-tone-mapped, ACES 1.0 - SDR Video, Raw)"),
              std::string::npos)
        << view.err;
    EXPECT_FALSE(fs::exists(dir.file("r.json")));
    ASSERT_EQ(run_shprobe({"bake", sample, "-o", dir.file("s.json"), "-q"}).exit_code, 0);
    const test::ProcessResult display = run_shprobe({"render", dir.file("s.json"), "--preview", dir.file("d.png"), "--preview-display", "Nope"});
    EXPECT_EQ(display.exit_code, 2);
    EXPECT_NE(display.err.find("--preview-display: unknown display \"Nope\""), std::string::npos) << display.err;
    EXPECT_FALSE(fs::exists(dir.file("d.png")));
}

// The footer names the display and view the picture went through: the ACES view's preview has the
// footer render_preview draws for "sRGB - Display / ACES 1.0 - SDR Video", not the default's.
TEST(PreviewCli, TheFooterNamesTheDisplayAndViewUsed) {
    const ColourConfig builtin = ColourConfig::builtin();
    const std::string working = resolve_working_space(builtin, "");
    EXPECT_EQ(preview_display_name(DisplayProcessor(builtin, working, 0.0)), "sRGB - Display / Un-tone-mapped");
    const DisplayProcessor aces(builtin, working, 0.0, "", "ACES 1.0 - SDR Video");
    EXPECT_EQ(preview_display_name(aces), "sRGB - Display / ACES 1.0 - SDR Video");

    test::TempDir dir;
    const std::string png = dir.file("aces.png"), result = dir.file("r.json");
    ASSERT_EQ(run_shprobe({"bake", sample, "-o", result, "--preview", png, "--preview-view", "ACES 1.0 - SDR Video", "-q"}).exit_code, 0);
    const nlohmann::json j = test::read_json_file(result);
    PreviewInputs in;
    in.irradiance = test::coefficients_from_json(j.at("irradiance"), j.at("basis").at("order").get<int>());
    auto footer_of = [&](const std::string& name) {
        PreviewOptions o;
        o.display = [&aces](float* rgb, std::size_t n) { aces.apply(rgb, n); };
        o.display_name = name;
        return render_preview(in, o);
    };
    const PreviewImage baked = decode_png_file(png), named = footer_of("sRGB - Display / ACES 1.0 - SDR Video"), srgb = footer_of("sRGB");
    const int footer_top = 612;
    int differ_named = 0, differ_srgb = 0;
    for (int y = footer_top; y < preview_height; ++y)
        for (int x = 0; x < preview_width; ++x)
            for (int c = 0; c < 3; ++c) {
                differ_named += baked.at(x, y, c) != named.at(x, y, c);
                differ_srgb += baked.at(x, y, c) != srgb.at(x, y, c);
            }
    EXPECT_EQ(differ_named, 0);
    EXPECT_GT(differ_srgb, 0);
}

// A refused command leaves neither the result nor the picture, nor a temporary.
void expect_refused(const std::vector<std::string>& extra, int code, const std::string& fragment) {
    test::TempDir dir;
    const std::string out = dir.file("r.json");
    std::vector<std::string> args{"bake", sample, "-o", out};
    for (std::string a : extra) {
        if (const std::size_t at = a.find("DIR/"); at != std::string::npos) a = a.substr(0, at) + dir.file(a.substr(at + 4));
        args.push_back(a);
    }
    const test::ProcessResult r = run_shprobe(args);
    EXPECT_EQ(r.exit_code, code) << r.err;
    EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
    EXPECT_FALSE(fs::exists(out));
    for (const auto& e : fs::directory_iterator(dir.path())) ADD_FAILURE() << "left behind: " << e.path();
}

TEST(PreviewCli, RefusesBadPreviewFlagsWithNothingWritten) {
    expect_refused({"--preview", "DIR/p.jpg"}, 2, "--preview: ");
    expect_refused({"--preview", "DIR/p.jpg"}, 2, "name it NAME.png");
    expect_refused({"--preview", "DIR/r.json"}, 2, "--preview");
    expect_refused({"--preview-exposure", "1"}, 2, "--preview-exposure: needs --preview");
    expect_refused({"--preview", "DIR/p.png", "--preview-exposure", "nan"}, 2, "--preview-exposure");
    expect_refused({"--preview", "DIR/p.png", "--export", "glsl=DIR/p.png"}, 2, "--preview");
    // An unwritable place fails the whole write: exit 4, the path named, no result either.
    expect_refused({"--preview", "DIR/missing/p.png"}, 4, "missing/p.png");
    // A directory in the way.
    test::TempDir dir;
    fs::create_directory(dir.file("p.png"));
    const test::ProcessResult r = run_shprobe({"bake", sample, "-o", dir.file("r.json"), "--preview", dir.file("p.png")});
    EXPECT_EQ(r.exit_code, 4) << r.err;
    EXPECT_FALSE(fs::exists(dir.file("r.json")));
}

TEST(PreviewCli, ABatchRefusesPreview) {
    test::TempDir dir;
    const test::ProcessResult r = run_shprobe({"bake", sample, "--output-dir", dir.file("out"), "--preview", dir.file("p.png")});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("--preview: one map at a time"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir.file("out")));
    EXPECT_FALSE(fs::exists(dir.file("p.png")));
}

}  // namespace
}  // namespace shprobe
