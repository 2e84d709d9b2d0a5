// shprobe's flags: how each option is spelled on the command line and turned into the library's
// options. Every rule a value must follow is the library's (options.h): a flag's validator calls it, so
// a bad value is refused while the command line is parsed, with the library's message.
#pragma once

#include <shprobe/batch.h>
#include <shprobe/bake.h>
#include <shprobe/compare.h>
#include <shprobe/options.h>

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace shprobe::cli {

// The options of one map, as flags spell them. A batch copies them for every map, and a manifest
// entry's "args" override them map by map (the same flags, parsed by the same code).
struct MapFlags {
    BakeOptions bake;
    std::string nonfinite = "error";
    std::string up = "y";
    std::string layout = "auto";
    std::string latlong_convention;  // "", shprobe or openexr
    std::vector<std::string> face_rotate, face_flip;
    std::string face_names;
    std::string lights;
    std::string importance_weights;
    bool no_truncation_estimate = false;
    bool measure_error = false;
    std::string window = "none";  // --window NAME[=VALUE]
    std::string max_error;        // --max-error E; empty: full resolution
};

// The flags every map may carry (also accepted in a manifest's per-map "args").
void setup_map_flags(CLI::App& app, MapFlags& flags);
// Turns the flags' text into flags.bake (idempotent). Throws Error(usage) naming the flag.
void resolve_map_flags(MapFlags& flags);

// Colour management (OpenColorIO): the working space, the input's space, the configuration, exposure.
void setup_colour_flags(CLI::App& app, ColourOptions& colour);
// $OCIO names the configuration when --ocio-config does not (an empty $OCIO is unset).
void resolve_colour_flags(ColourOptions& colour);

// Tolerances and what may differ, for `compare` and for `bake --check` (its flags prefixed "check-").
struct ComparisonFlags {
    std::string metric = "coefficients";
    double abs = 0;
    double rel = 1e-9;
    std::vector<std::string> ignore;
};
void setup_comparison_flags(CLI::App& app, ComparisonFlags& flags, bool check);
CompareOptions resolve_comparison_flags(const ComparisonFlags& flags);

// The maps a bake (or `render`) writes beside its result (reconstruct.h). In `bake` the flags are
// --irradiance-map, --reference, --error-map with --irradiance-layout/-size/-format; in `render`,
// -o with --layout/--size/--format.
struct MapOutputFlags {
    std::string irradiance, reference, error;  // paths; empty = not written
    std::string layout = "latlong";
    std::string size;  // empty: 256x128 lat-long, 64 a cube face
    std::string format = "float";
};
void setup_bake_map_flags(CLI::App& app, MapOutputFlags& flags);
void setup_render_map_flags(CLI::App& app, MapOutputFlags& flags);
// Throws Error(usage) naming the flag (bake's or render's spelling).
MapRequests resolve_map_outputs(const MapOutputFlags& flags, bool render);

// Refuses (Error(usage), naming the first one given) any of `options` given on `app`'s command line:
// they have no effect without `needs`, e.g. "--check GOLDEN or --update-golden GOLDEN (the comparison
// they tune)". Options are told apart by whether they were given, not by their values.
void refuse_given(const CLI::App& app, std::initializer_list<Option> options, const std::string& needs);

// --preview-display NAME and --preview-view NAME.
void setup_preview_display_flags(CLI::App& app, std::string& display, std::string& view);
// Throws Error(usage) naming the flag when `config` has no such display or view (for the working
// space `working`, "" = the default one).
void check_preview_display(const ColourConfig& config, const std::string& working, const std::string& display, const std::string& view);
// --preview must name a .png. Throws Error(usage).
void check_preview_path(const std::string& preview);

// A validator that applies a library rule to the value (converted as T): the value is refused with
// the rule's message. A value that does not convert is left to CLI11's conversion, which says so.
CLI::Validator rule(void (*check)(int));
CLI::Validator rule(void (*check)(double));
CLI::Validator rule_for(Option option, void (*check)(int, Option));
CLI::Validator rule_for(Option option, void (*check)(double, Option));
}  // namespace shprobe::cli
