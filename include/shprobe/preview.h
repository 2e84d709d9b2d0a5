// shprobe — the preview picture: one PNG a person reads at a glance to see where the light comes from.
//
// Layout (pixels; x from the left, y from the top; every size fixed, whatever the inputs):
//
//   preview_width × preview_height = 1072 × 640, 8-bit RGB, background dark grey (display value 0.12).
//
//     y   8 ┌ label ─────────────── legend ┐  ┌ label ───────────────────────┐
//     y  32 │ source (lat-long, 512×256)    │  │ irradiance (SH, lat-long,     │
//           │ x 16 … 527                    │  │ 512×256) x 544 … 1055         │
//     y 288 └───────────────────────────────┘  └───────────────────────────────┘
//     y 304   label "diffuse sphere lit by the SH"   label "... lit by the reference"
//     y 328 ┌ 248² ┐ ┌ 248² ┐                  ┌ 248² ┐ ┌ 248² ┐
//           │ SH   │ │ SH   │                  │ ref. │ │ ref. │   x 16, 280, 544, 808
//           │front │ │back  │                  │front │ │back  │
//     y 576 └──────┘ └──────┘                  └──────┘ └──────┘
//     y 582   captions "front, from +Z" / "back, from -Z" under each sphere
//     y 612   one line: the exposure, the key, the albedo, and the display and view used
//
//  * The two maps are lat-long panels in the map's own (canonical) frame, the DESIGN.md cell
//    convention: the centre column looks along +Z, three quarters across along +X, the top row is +Y.
//    Marks name the output frame's six axes where they fall (for the default frame options: +Z in the
//    middle, +X right of it, −X left, −Z at the edges, +Y and −Y on the top and bottom rows); four ticks
//    point at the direction of the brightest irradiance (luminance), on both maps, from 7 to 15 px
//    away (the direction itself stays in view). The legend "ticks: max E; hatched: <0" is at the
//    right end of the source's label.
//  * The footer is drawn at 2x when it fits the width, else at 1x.
//  * Without a source grid the source panel is dark and says "source not available"; without a
//    reference the reference spheres are, with "reference not computed": the layout never changes.
//  * Spheres: an orthographic view of a unit sphere of radius 112 px centred in its 248×248 panel.
//    "front" is seen from the map's +Z axis looking back at the centre (the hemisphere of normals
//    facing +Z, the middle of the map; +X is on the screen's LEFT, as in a left-handed engine whose
//    camera sits on +Z), "back" from −Z (normals facing −Z; +X on the right). Rim marks name the
//    output axes. A pixel on the disc with normal n shows the outgoing radiance of a Lambertian
//    surface of albedo preview_albedo = 0.8: (0.8/π) · E(n). Rim pixels are anti-aliased (4×4
//    coverage, blended with the background after the display transform).
//
// Tone mapping. Every panel shows radiance-like values — the source L, the irradiance as E/π (what a
// white Lambertian surface reflects), the spheres 0.8·E/π — all multiplied by one factor
//     k = 2^exposure_ev · 0.18 / L̄,   L̄ = mean luminance of the environment's radiance = E_00·Y_00/π
// (Rec. 709 luminance weights of the irradiance coefficient E_00), so the environment's mean shows as
// 18 % grey and the panels compare with each other. k depends on the coefficients alone, so a preview
// made at bake time and one made later from the saved result have the same exposure. When L̄ is not
// positive and finite (a black map) k = 2^exposure_ev. The scaled linear values then go through the
// display transform (default: the sRGB encoding of linear Rec. 709, clamped to [0, 1]) and are
// rounded to 8 bits. Negative values (the ringing of a truncated SH) are hatched in magenta rather
// than shown as black, on every panel. Labels and marks are drawn afterwards, in display values, with
// a built-in 5×7 bitmap font (drawn at 2×).
//
// Deterministic: the same inputs give byte-identical PNG bytes for any thread count (each pixel is
// computed alone; the PNG carries no time or software chunk).
#pragma once

#include <shprobe/colour.h>

#include <shprobe/radiance_grid.h>
#include <shprobe/sh.h>

#include <array>
#include <cstddef>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace shprobe {

inline constexpr int preview_width = 1072;
inline constexpr int preview_height = 640;
inline constexpr double preview_albedo = 0.8;
inline constexpr double preview_key = 0.18;
inline constexpr float preview_background = 0.12f;  // display value of the background (and ink 0.92)
// Pixels whose scaled linear value is negative in some channel (ringing) are hatched: every pixel
// with (x + y) % preview_hatch_period == 0 takes the display colour preview_hatch.
inline constexpr int preview_hatch_period = 6;
inline constexpr std::array<float, 3> preview_hatch = {0.85f, 0.2f, 0.6f};

// A rectangle of the preview: x, y of its top-left pixel, its size.
struct PreviewRect {
    int x = 0, y = 0, width = 0, height = 0;
    bool contains(int px, int py) const { return px >= x && py >= y && px < x + width && py < y + height; }
};

enum class PreviewPanel { source, irradiance, sh_front, sh_back, reference_front, reference_back };

// Where each panel's picture lies (the lat-long maps 512×256, the spheres 248×248).
PreviewRect preview_panel_rect(PreviewPanel panel);
// The label box above each panel (the spheres' group labels lie above the pairs; their captions below
// each sphere: those are the boxes returned for the sphere panels).
PreviewRect preview_label_rect(PreviewPanel panel);
// The label box above a pair of spheres: the SH's (false) or the reference's (true).
PreviewRect preview_group_label_rect(bool reference);
// Sphere panels: the disc's centre (in preview pixels, pixel centres at +0.5) and radius.
inline constexpr double preview_sphere_radius = 112.0;
inline constexpr double preview_sphere_centre = 124.0;  // from the panel's top-left corner, in x and y

// Maps linear working-space RGB (already multiplied by k above) to display-encoded values in [0, 1],
// in place, for `pixels` RGB triples.
using DisplayTransform = std::function<void(float* rgb, std::size_t pixels)>;

// The built-in display transform: the sRGB encoding (IEC 61966-2-1 inverse EOTF) of linear Rec. 709,
// each channel clamped to [0, 1] first (NaN → 0).
void srgb_display_transform(float* rgb, std::size_t pixels);

struct PreviewInputs {
    // The source thumbnail (canonical frame); none: "source not available".
    std::optional<RadianceGrid> source;
    // Irradiance coefficients E_lm, in the output frame.
    SHCoefficients irradiance;
    // The output frame: output direction = frame_matrix · canonical direction (BakeResult::frame_matrix).
    Mat3 frame_matrix{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    // The exact irradiance for canonical directions, out[i] for directions[i] (a row of a sphere's
    // pixels at a time); empty: "reference not computed". Called from several threads at once when
    // PreviewOptions::threads > 1.
    std::function<void(std::span<const Vec3> canonical_directions, std::span<RGB> out)> reference;
};

struct PreviewOptions {
    double exposure_ev = 0.0;
    // Empty: srgb_display_transform. Called once per panel, from the calling thread.
    DisplayTransform display;
    // The display and view, for the footer (preview_display_name; "sRGB" names the built-in transform).
    std::string display_name = "sRGB";
    int threads = 1;  // 0 = every core; the picture does not depend on it
    // Asked before every row of every panel: true stops with Error(interrupted).
    std::function<bool()> cancelled;
};

// An 8-bit RGB picture, row-major, top row first.
struct PreviewImage {
    int width = 0, height = 0;
    std::vector<unsigned char> rgb;  // 3 · width · height
    unsigned char at(int x, int y, int c) const { return rgb[(static_cast<std::size_t>(y) * width + x) * 3 + c]; }
};

// k of the tone mapping above for these coefficients and exposure.
double preview_scale(const SHCoefficients& irradiance, double exposure_ev);

// The whole picture. Throws Error(usage) for an empty coefficient set or a source grid whose size
// does not match its data, naming the field.
PreviewImage render_preview(const PreviewInputs& inputs, const PreviewOptions& options = {});

// The picture as PNG file bytes (8-bit RGB, no time chunk), for write_files_atomically. Written with
// zlib, so a preview never loads the OpenImageIO module. Throws Error(internal) when the image is empty,
// its pixels do not match its size, or zlib cannot compress it.
std::string encode_png(const PreviewImage& image);

// What the preview of a bake or of a saved result shows, and how it is displayed.
struct PreviewSource {
    SHCoefficients irradiance;  // output frame
    Mat3 frame_matrix{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    const RadianceGrid* grid = nullptr;  // the source panel; none for a saved result
    bool reference = false;              // the reference spheres, from the grid (a bake without lights)
    const ColourConfig* config = nullptr;  // null: the built-in configuration
    std::string working_space;             // the coefficients' colour space
    std::string display, view;             // "" = the configuration's default display, its default view
};

// How the footer names a display transform: "<display> / <view>" ("sRGB - Display / Un-tone-mapped"
// for the built-in configuration's default).
std::string preview_display_name(const DisplayProcessor& display);

// The picture as PNG bytes, through OpenColorIO's display and view of the configuration, from the
// working space, the footer naming them (preview_display_name). Throws Error(usage) when the configuration does not know the working space, the
// display or the view.
std::string preview_png(const PreviewSource& source, double exposure_ev, int threads, const std::function<bool()>& cancelled = nullptr);

// A lat-long map of E(n) from the coefficients: width × height floats × 3, top row first, texel
// (i, j) evaluated at the canonical direction through its centre, E at frame_matrix · direction.
std::vector<float> irradiance_latlong(const SHCoefficients& irradiance, const Mat3& frame_matrix, int width, int height);

}  // namespace shprobe
