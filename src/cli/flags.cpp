#include "flags.h"

#include <shprobe/colour.h>
#include <shprobe/error.h>
#include <shprobe/frame.h>
#include <shprobe/layout.h>
#include <shprobe/reconstruct.h>

#include <cctype>
#include <cstdlib>

namespace shprobe::cli {

namespace {

// CLI11 names the option before a validator's message ("--order: …"); the library's message names it
// too, so its own "--order: " goes.
std::string without_option_name(const std::string& message) {
    if (message.rfind("-", 0) != 0) return message;
    const std::size_t colon = message.find(": ");
    return colon == std::string::npos ? message : message.substr(colon + 2);
}

template <typename Convert, typename Check>
CLI::Validator converted_rule(Convert convert, Check check) {
    return CLI::Validator(
        [convert, check](std::string& text) -> std::string {
            const auto value = convert(text);
            if (!value) return "";  // CLI11's conversion error names it
            try {
                check(*value);
            } catch (const Error& e) {
                return without_option_name(e.what());
            }
            return "";
        },
        "");
}

}  // namespace

CLI::Validator rule(void (*check)(int)) { return converted_rule(int_from_text, check); }
CLI::Validator rule(void (*check)(double)) { return converted_rule(number_from_text, check); }
CLI::Validator rule_for(Option option, void (*check)(int, Option)) {
    return converted_rule(int_from_text, [check, option](int v) { check(v, option); });
}
CLI::Validator rule_for(Option option, void (*check)(double, Option)) {
    return converted_rule(number_from_text, [check, option](double v) { check(v, option); });
}

namespace {

template <typename Parse>
CLI::Validator parsed(Parse parse) {
    return CLI::Validator(
        [parse](std::string& text) -> std::string {
            try {
                parse(text);
            } catch (const Error& e) {
                return without_option_name(e.what());
            }
            return "";
        },
        "");
}

}  // namespace

void setup_colour_flags(CLI::App& app, ColourOptions& c) {
    app.add_option(flag(Option::colorspace), c.working_space, "Linear working space of the coefficients (default: Linear Rec.709 (sRGB))")
        ->type_name("NAME");
    app.add_option(flag(Option::input_colorspace), c.input_space, "Colour space of the input map(s), overriding the files' metadata")->type_name("NAME");
    app.add_option(flag(Option::ocio_config), c.config_path, "OpenColorIO configuration file (default: $OCIO, else the built-in one)")->type_name("FILE");
    app.add_option(flag(Option::exposure), c.exposure, "Multiply the map's radiance by 2^EV")
        ->type_name("EV")
        ->capture_default_str()
        ->check(rule_for(Option::exposure, check_exposure));
    app.add_option(flag(Option::scale), c.scale, "Multiply the map's radiance by K (with --exposure: K * 2^EV)")
        ->type_name("K")
        ->capture_default_str()
        ->check(rule(check_scale));
}

void resolve_colour_flags(ColourOptions& c) {
    const char* env = std::getenv("OCIO");
    if (c.config_path.empty()) {
        if (env && *env) {
            c.config_path = env;
            c.config_origin = "$OCIO";
        }
    } else if (c.config_origin.empty() || (c.config_origin == "$OCIO" && (!env || c.config_path != env))) {
        c.config_origin = flag(Option::ocio_config);
    }
}

void setup_map_flags(CLI::App& app, MapFlags& f) {
    setup_colour_flags(app, f.bake.colour);
    app.add_option(flag(Option::lights), f.lights, "A shprobe.lights/1 JSON file of analytical lights to fold into the SH")->type_name("FILE");
    app.add_option(flag(Option::keep), f.bake.keep, "Keep the N most important lights out of the SH, listed for full shading")
        ->type_name("N")
        ->capture_default_str()
        ->check(rule(check_keep));
    app.add_option(flag(Option::importance_weights), f.importance_weights,
                   "c1,c2 of the importance score c1*chroma + c2*intensity (default " + shortest(default_importance_chroma) + "," +
                       shortest(default_importance_intensity) + ")")
        ->type_name("C1,C2")
        ->check(parsed(parse_importance_weights));
    app.add_option(flag(Option::layout), f.layout,
                   "auto (the OpenEXR envmap attribute, else the aspect ratio), latlong, hcross, vcross, hstrip, vstrip, faces, "
                   "exr-cube, angular, mirrorball")
        ->type_name("LAYOUT")
        ->capture_default_str()
        ->check(parsed(parse_layout));
    app.add_flag(flag(Option::force_layout), f.bake.force_layout, "Let --layout contradict the file's OpenEXR envmap attribute");
    app.add_option(flag(Option::face_rotate), f.face_rotate,
                   "FACE=DEGREES: the face as stored is the standard (OpenGL) face turned 90, 180 or 270 degrees clockwise; repeatable")
        ->type_name("FACE=DEG")
        ->check(parsed([](const std::string& s) { parse_face_value(s, Option::face_rotate); }));
    app.add_option(flag(Option::face_flip), f.face_flip,
                   "FACE=x|y|xy: the face as stored is mirrored left-right (x) and/or top-bottom (y), after any rotation; repeatable")
        ->type_name("FACE=AXES")
        ->check(parsed([](const std::string& s) { parse_face_value(s, Option::face_flip); }));
    app.add_option(flag(Option::face_names), f.face_names,
                   "Six comma-separated names that {face} stands for, in +X,-X,+Y,-Y,+Z,-Z order (e.g. right,left,top,bottom,front,back)")
        ->type_name("NAMES")
        ->check(parsed(parse_face_names));
    app.add_option(flag(Option::order), f.bake.order, "SH order N: coefficients for every band l <= N")
        ->type_name("N")
        ->capture_default_str()
        ->check(rule(check_order));
    app.add_option(flag(Option::yaw), f.bake.frame.yaw_degrees, "Turn the environment about +Y by DEGREES, carrying +Z toward +X")
        ->type_name("DEGREES")
        ->capture_default_str()
        ->check(rule(check_yaw));
    app.add_flag(flag(Option::mirror_x), f.bake.frame.mirror_x, "Mirror the environment left to right (X -> -X)");
    app.add_option(flag(Option::up), f.up, "Up axis of the output frame: y (canonical) or z ((x, y, z) -> (x, -z, y))")
        ->type_name("AXIS")
        ->check(CLI::IsMember({to_string(UpAxis::y), to_string(UpAxis::z)}))
        ->capture_default_str();
    app.add_option(flag(Option::nonfinite), f.nonfinite, "NaN and infinite texels: error (fail), zero, or clamp=V")
        ->type_name("POLICY")
        ->capture_default_str()
        ->check(parsed(parse_nonfinite));
    app.add_flag(flag(Option::no_truncation_estimate), f.no_truncation_estimate,
                 "Project only up to --order (skip the bands that estimate the truncation error)");
    app.add_flag(flag(Option::measure_error), f.measure_error,
                 "Measure the reconstruction error against the brute-force reference into diagnostics.reconstruction_error (no map written)");
    app.add_option(flag(Option::window), f.window,
                   "Taper band l of the stored coefficients by w_l (w_0 = 1) against ringing: none, hann[=W], lanczos[=W] (width W in "
                   "bands, default order+1), gauss[=A] (w_l = exp(-A l(l+1))), or sloan (the weakest window that makes the irradiance "
                   "non-negative); the un-windowed coefficients stay in the result")
        ->type_name("NAME[=VALUE]")
        ->capture_default_str()
        ->check(parsed(parse_window));
    app.add_option(flag(Option::max_error), f.max_error,
                   "Project the coarsest downsample or MIP level whose bound on the irradiance error, relative to the mean irradiance, "
                   "is <= E (see MAX ERROR in the man page); recorded in the result's max_error")
        ->type_name("E")
        ->check(parsed(parse_max_error));
}

void resolve_map_flags(MapFlags& f) {
    resolve_colour_flags(f.bake.colour);
    f.bake.nonfinite = parse_nonfinite(f.nonfinite);
    f.bake.lights = f.lights.empty() ? std::nullopt : std::optional<std::string>(f.lights);
    f.bake.importance_c1 = default_importance_chroma;
    f.bake.importance_c2 = default_importance_intensity;
    if (!f.importance_weights.empty()) std::tie(f.bake.importance_c1, f.bake.importance_c2) = parse_importance_weights(f.importance_weights);
    f.bake.layout = parse_layout(f.layout);
    f.bake.face_transforms = {};
    for (const std::string& spec : f.face_rotate) {
        const auto [face, value] = parse_face_value(spec, Option::face_rotate);
        f.bake.face_transforms[static_cast<std::size_t>(face)].rotate_cw = std::stoi(value);
    }
    for (const std::string& spec : f.face_flip) {
        const auto [face, value] = parse_face_value(spec, Option::face_flip);
        f.bake.face_transforms[static_cast<std::size_t>(face)].flip_x = value.find('x') != std::string::npos;
        f.bake.face_transforms[static_cast<std::size_t>(face)].flip_y = value.find('y') != std::string::npos;
    }
    f.bake.face_names.reset();
    if (!f.face_names.empty()) f.bake.face_names = parse_face_names(f.face_names);
    f.bake.frame.up = f.up == to_string(UpAxis::z) ? UpAxis::z : UpAxis::y;
    f.bake.estimate_truncation = !f.no_truncation_estimate;
    f.bake.measure_error = f.measure_error;
    f.bake.window = parse_window(f.window);
    f.bake.max_error.reset();
    if (!f.max_error.empty()) f.bake.max_error = parse_max_error(f.max_error);
}

void setup_comparison_flags(CLI::App& app, ComparisonFlags& f, bool check) {
    const std::string what = check ? "With --check or --update-golden: " : "";
    const Option metric = check ? Option::check_metric : Option::metric, abs = check ? Option::check_abs : Option::abs,
                 rel = check ? Option::check_rel : Option::rel, ignore = check ? Option::check_ignore : Option::ignore;
    app.add_option(flag(metric), f.metric, what + "coefficients (each radiance coefficient) or irradiance (E(n) over 4096 fixed directions)")
        ->type_name("METRIC")
        ->check(CLI::IsMember({to_string(CompareMetric::coefficients), to_string(CompareMetric::irradiance)}))
        ->capture_default_str();
    app.add_option(flag(abs), f.abs, what + "Absolute tolerance")->type_name("A")->capture_default_str()->check(rule_for(abs, check_tolerance));
    app.add_option(flag(rel), f.rel, what + "Relative tolerance: of |L00| per channel (coefficients), of |E(n)| (irradiance)")
        ->type_name("R")
        ->capture_default_str()
        ->check(rule_for(rel, check_tolerance));
    std::vector<std::string> fields(std::begin(compare_ignorable), std::end(compare_ignorable));
    app.add_option(flag(ignore), f.ignore, what + "Metadata that may differ: order, frame, colorspace, basis, window (comma-separated or repeated)")
        ->type_name("FIELDS")
        ->delimiter(',')
        ->check(CLI::Validator(
            [fields](std::string& name) -> std::string {
                for (const std::string& k : fields)
                    if (name == k) return "";
                return "unknown field " + quote(name) + " (fields: order, frame, colorspace, basis, window)";
            },
            ""));
}

CompareOptions resolve_comparison_flags(const ComparisonFlags& f) {
    CompareOptions o;
    o.metric = f.metric == to_string(CompareMetric::irradiance) ? CompareMetric::irradiance : CompareMetric::coefficients;
    o.abs = f.abs;
    o.rel = f.rel;
    o.ignore.insert(f.ignore.begin(), f.ignore.end());
    return o;
}

namespace {

void add_map_spec_flags(CLI::App& app, MapOutputFlags& f, Option layout, Option size, Option format) {
    app.add_option(flag(layout), f.layout, "Layout of the map(s): latlong, hcross, vcross, hstrip, vstrip, faces (six files, {face} in the path), exr-cube")
        ->type_name("LAYOUT")
        ->capture_default_str();
    app.add_option(flag(size), f.size, "Size: WxH or W for lat-long (W = 2H; default 256x128), the face size for cube layouts (default 64)")
        ->type_name("SIZE");
    app.add_option(flag(format), f.format, "Pixel type of the OpenEXR map(s): float or half (half stops at 65504)")
        ->type_name("TYPE")
        ->capture_default_str();
}

}  // namespace

void setup_bake_map_flags(CLI::App& app, MapOutputFlags& f) {
    app.add_option(flag(Option::irradiance_map), f.irradiance, "Also write E(n) reconstructed from the coefficients as an OpenEXR map (FILE.exr)")
        ->type_name("FILE");
    app.add_option(flag(Option::reference), f.reference,
                   "Also write the brute-force reference irradiance of the source map (direct integration of a downsample of it)")
        ->type_name("FILE");
    app.add_option(flag(Option::error_map), f.error, "Also write the relative error (E_sh - E_ref) / max(E_ref, floor) of the reconstruction, per channel")
        ->type_name("FILE");
    add_map_spec_flags(app, f, Option::irradiance_layout, Option::irradiance_size, Option::irradiance_format);
}

void setup_render_map_flags(CLI::App& app, MapOutputFlags& f) {
    add_map_spec_flags(app, f, Option::render_layout, Option::render_size, Option::render_format);
}

MapRequests resolve_map_outputs(const MapOutputFlags& f, bool render) {
    MapRequests m;
    m.spec.layout = parse_map_layout(f.layout, flag(render ? Option::render_layout : Option::irradiance_layout));
    if (!f.size.empty()) parse_map_size(f.size, flag(render ? Option::render_size : Option::irradiance_size), m.spec);
    m.spec.pixel_type = parse_map_pixel_type(f.format, flag(render ? Option::render_format : Option::irradiance_format));
    m.irradiance = f.irradiance;
    m.reference = f.reference;
    m.error = f.error;
    return m;
}

void setup_preview_display_flags(CLI::App& app, std::string& display, std::string& view) {
    app.add_option(flag(Option::preview_display), display,
                   "OpenColorIO display of the preview (default: the configuration's default; built-in: \"sRGB - Display\")")
        ->type_name("NAME");
    app.add_option(flag(Option::preview_view), view,
                   "OpenColorIO view of that display (default: its default; built-in: \"Un-tone-mapped\", also \"ACES 1.0 - SDR Video\")")
        ->type_name("NAME");
}

void check_preview_display(const ColourConfig& config, const std::string& working, const std::string& display, const std::string& view) {
    if (display.empty() && view.empty()) return;
    const std::string space = resolve_working_space(config, working);
    try {
        const DisplayProcessor check(config, space, 0.0, display, view);
    } catch (const Error& e) {
        // "display: unknown view …" → "--preview-view: unknown view …"
        std::string what = e.what();
        for (const char* prefix : {"usage: ", "display: "})
            if (what.rfind(prefix, 0) == 0) what.erase(0, std::string(prefix).size());
        throw_usage(std::string(flag(what.find("unknown view") != std::string::npos ? Option::preview_view : Option::preview_display)) + ": " + what);
    }
}

void check_preview_path(const std::string& preview) {
    std::string suffix = preview.size() < 5 ? "" : preview.substr(preview.size() - 4);
    for (char& c : suffix) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (suffix != ".png") throw_usage(std::string(flag(Option::preview)) + ": " + quote(preview) + ": the picture is a PNG; name it NAME.png");
}

}  // namespace shprobe::cli
