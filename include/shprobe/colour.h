// shprobe — colour management with OpenColorIO 2.1 (OpenColorIO stays inside colour.cpp).
//
// Coefficients are computed in a linear working space (`--colorspace`, default "Linear Rec.709 (sRGB)").
// Every input file has a colour space, decided in this order:
//   1. --input-colorspace NAME;
//   2. the file's metadata (oiio:ColorSpace), when the file states it: OpenImageIO's own defaults
//      ("sRGB" for a JPEG or a PNG without sRGB/gAMA/iCCP/cHRM chunks, "Linear" for any OpenEXR file)
//      are guesses, not statements, and skipped. A name the configuration knows (name, alias or role)
//      is used as is; OpenImageIO's conventional names ("linear", "Linear", "sRGB", "GammaX",
//      "GammaCorrectedX") are mapped; any other name is a warning that names it and the assumption made;
//   3. an OpenEXR `chromaticities` attribute: Rec.709, ACES AP0, ACES AP1 or Rec.2020 primaries (within
//      1e-4 in x and y) select that space; other primaries give an exact matrix, RGB → CIE XYZ from the
//      primaries and white, Bradford-adapted to D65, then into the configuration's aces_interchange space;
//   4. the format's default: floating-point data is linear Rec.709 (OpenEXR's default chromaticities);
//      integer data (8- or 16-bit PNG, JPEG, TIFF, …) is sRGB-encoded, with a warning naming the
//      assumption.
// Texels are converted by one OCIO CPU processor per file, 32-bit float in and out, built with
// OPTIMIZATION_LOSSLESS (no LUT baking, no fast pow/log approximations; adjacent matrices composed in
// double): deterministic, and safe to call from any thread. When the input space is the working space
// no processor is built and the texels are not touched.
//
// The built-in configuration (used when neither --ocio-config nor $OCIO names one) is made in code from
// OCIO 2.1's built-in transforms, with the names and aliases of the ACES 1.3 studio/CG configs, so
// names users know work. Reference space ACES2065-1.
//     ACES2065-1              aliases aces2065_1, ACES - ACES2065-1, lin_ap0
//     ACEScg                  aliases ACES - ACEScg, lin_ap1                  (ACEScg_to_ACES2065-1)
//     Linear Rec.709 (sRGB)   aliases lin_rec709_srgb, Utility - Linear - Rec.709, lin_rec709, lin_srgb,
//                             Utility - Linear - sRGB                       (AP0 → XYZ D65 → Rec.709)
//     Linear Rec.2020         aliases lin_rec2020, Utility - Linear - Rec.2020  (AP0 → XYZ D65 → Rec.2020)
//     Linear P3-D65           aliases lin_p3d65, Utility - Linear - P3-D65     (AP0 → XYZ D65 → P3-D65)
//     sRGB - Texture          aliases srgb_tx, Utility - sRGB - Texture, srgb_texture,
//                             Input - Generic - sRGB - Texture  (linear Rec.709, sRGB curve: gamma 2.4, offset 0.055)
//     Raw                     aliases Utility - Raw (data: never converted)
//     roles: scene_linear, rendering, default → Linear Rec.709 (sRGB); data → Raw;
//            aces_interchange, reference → ACES2065-1
//     display "sRGB - Display" (DISPLAY - CIE-XYZ-D65_to_sRGB), views "Un-tone-mapped" (the default:
//     linear Rec.709 through the sRGB inverse EOTF), "ACES 1.0 - SDR Video", "Raw".
// The matrices between primaries are OCIO's (Bradford chromatic adaptation between the ACES white,
// x = 0.32168, y = 0.33767, and D65, x = 0.3127, y = 0.3290).
#pragma once

#include <shprobe/image_source.h>

#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace shprobe {

inline constexpr const char* default_working_space = "Linear Rec.709 (sRGB)";
inline constexpr const char* builtin_config_name = "shprobe built-in (ACES 1.3 names, OCIO built-in transforms)";

struct ColourOptions {
    std::string working_space;  // --colorspace; "" = the default (linear Rec.709)
    std::string input_space;    // --input-colorspace; "" = from each file
    std::string config_path;    // --ocio-config, or $OCIO; "" = the built-in configuration
    std::string config_origin;  // "--ocio-config", "$OCIO" or "" (for the record)
    double exposure = 0;        // --exposure EV
    double scale = 1;           // --scale K
    // Input radiance is multiplied by scale · 2^exposure (applied to the map's coefficients, which is
    // the same as scaling every texel because the projection is linear, and exact in double).
    double factor() const;
};

namespace detail {
struct ColourConfigAccess;  // src/colour.cpp: the OCIO configuration, for the transforms built there
}

// An OCIO configuration, loaded once and shared (immutable; safe to use from any thread).
class ColourConfig {
public:
    // The built-in configuration.
    static ColourConfig builtin();
    // `path` empty → the built-in configuration. Throws Error(bad_input) naming the file and the flag
    // (`origin`, "--ocio-config" or "$OCIO") with OCIO's message when it cannot be read or is invalid.
    static ColourConfig load(const std::string& path, const std::string& origin = "--ocio-config");

    bool is_builtin() const;
    std::string path() const;    // "" for the built-in one
    std::string sha256() const;  // of the file; "" for the built-in one
    // The colour-space names, in the configuration's order (aliases and roles are not listed).
    std::vector<std::string> colour_space_names() const;
    // The configuration's name for `name` (a name, an alias or a role, as OCIO matches them), or
    // nothing.
    std::optional<std::string> find(const std::string& name) const;
    // find(), or Error(usage): `<flag>: unknown colour space "X" (known: A, B, …)`.
    std::string resolve(const std::string& name, const std::string& flag) const;

private:
    friend struct detail::ColourConfigAccess;
    struct Impl;
    std::shared_ptr<const Impl> impl_;
};

// The colour space of one input file and why.
struct InputColour {
    std::string name;     // the configuration's name, or a description ("linear, chromaticities …")
    std::string origin;   // "--input-colorspace", "file metadata (oiio:ColorSpace \"sRGB\")", …
    std::string warning;  // non-empty: an assumption the user should hear about (one line)
    // When the space is not one of the configuration's: RGB primaries and white (x, y pairs: r, g, b, w)
    // and the transfer (gamma 1 = linear; 0 = the sRGB curve).
    std::optional<std::array<double, 8>> primaries;
    double gamma = 1;
};

// Decides the colour space of a file (see the top of this header). `working` is the resolved working
// space (what a float file without metadata is assumed to be is linear Rec.709, not the working space).
// Throws Error(usage) for an unknown --input-colorspace.
InputColour input_colour(const ColourConfig& config, const ImageInfo& info, const ColourOptions& options);

// Texels from an input space to the working space, in place.
class ColourConversion {
public:
    // Throws Error(bad_input) when OCIO cannot build the transform (the message names both spaces).
    ColourConversion(const ColourConfig& config, const InputColour& input, const std::string& working);
    // True when the texels need no change (the same space, or OCIO finds the processor a no-op).
    bool is_identity() const { return !processor_; }
    // A short description of the transform (for the result), e.g. "OCIO 2.1.2 ColorSpaceTransform
    // ACEScg -> Linear Rec.709 (sRGB), 32-bit float CPU processor, OPTIMIZATION_LOSSLESS".
    const std::string& description() const { return description_; }
    // Converts width × height RGB texels (3 floats each, rows `row_stride` floats apart).
    void apply(float* rgb, int width, int height, std::size_t row_stride) const;

private:
    std::shared_ptr<const void> processor_;
    std::string description_;
};

// The preview's display transform: working-space linear RGB → display code values in [0, 1].
// `display` / `view` empty → the configuration's default display and its default view (built-in:
// "sRGB - Display" / "Un-tone-mapped", the sRGB inverse EOTF of linear Rec.709). The texels are
// multiplied by 2^exposure_ev first and the output is clamped to [0, 1].
class DisplayProcessor {
public:
    // Throws Error(usage) for an unknown working space, display or view (naming the known ones).
    DisplayProcessor(const ColourConfig& config, const std::string& working_space, double exposure_ev, const std::string& display = "",
                     const std::string& view = "");
    const std::string& display() const { return display_; }
    const std::string& view() const { return view_; }
    // pixel_count RGB pixels, 3 floats each, in place. Thread-safe.
    void apply(float* rgb, std::size_t pixel_count) const;

private:
    std::shared_ptr<const void> processor_;
    std::string display_, view_;
};

// The working space: `requested` (a name, alias or role), or when empty the configuration's linear
// Rec.709 space (found by the ACES names "Linear Rec.709 (sRGB)", "lin_rec709_srgb", "lin_rec709",
// "lin_srgb", …). Throws Error(usage) naming --colorspace and the known spaces when there is no such
// space, or when it is not linear.
std::string resolve_working_space(const ColourConfig& config, const std::string& requested);

// False when the space is not linear (checked numerically on its transform to the reference): a
// working space must be linear, the SH of an encoded signal mean nothing. Data spaces count as linear.
bool working_space_is_linear(const ColourConfig& config, const std::string& name);

// The OCIO library version ("2.1.2").
std::string ocio_version();

}  // namespace shprobe
