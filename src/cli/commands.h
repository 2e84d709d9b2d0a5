// shprobe's command line: one options struct plus a setup/run pair per subcommand.
#pragma once

#include <shprobe/bake.h>
#include <shprobe/compare.h>

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace shprobe::cli {

struct Verbosity {
    bool quiet = false;
    int verbose = 0;
};

// The options of one map, as flags spell them. A batch copies them for every map, and a manifest
// entry's "args" override them map by map (the same flags, parsed by the same code).
struct MapFlags {
    BakeOptions bake;
    std::string nonfinite = "error";
    std::string up = "y";
    std::string layout = "auto";
    std::vector<std::string> face_rotate, face_flip;
    std::string face_names;
    std::string lights;
    std::string importance_weights;
    bool no_truncation_estimate = false;
    bool measure_error = false;
    std::string window = "none";  // --window NAME[=VALUE]
    std::string max_error;        // --max-error E; empty: full resolution
};

// The maps a bake (or `render`) writes beside its result (reconstruct.h). In `bake` the flags are
// --irradiance-map, --reference, --error-map with --irradiance-layout/-size/-format; in `render`,
// -o with --layout/--size/--format.
struct MapOutputFlags {
    std::string irradiance, reference, error;  // paths; empty = not written
    std::string layout = "latlong";
    std::string size;  // empty: 256x128 lat-long, 64 a cube face
    std::string format = "float";
};
struct MapOutputs {
    MapSpec spec;
    std::string irradiance, reference, error;
    bool any() const { return !irradiance.empty() || !reference.empty() || !error.empty(); }
    bool needs_reference() const { return !reference.empty() || !error.empty(); }
};

// Tolerances and what may differ, for `compare` and for `bake --check` (its flags prefixed "check-").
struct ComparisonFlags {
    std::string metric = "coefficients";
    double abs = 0;
    double rel = 1e-9;
    std::vector<std::string> ignore;
};

struct BakeCommand {
    MapFlags map;
    std::vector<std::string> inputs;
    std::string output = "-";
    CLI::Option* output_option = nullptr;
    // Batch: several maps into a directory, from the command line or a manifest.
    std::string output_dir, manifest;
    int jobs = 1;
    bool keep_going = false;
    bool skip_unchanged = false;
    std::string depfile;
    std::vector<std::string> exports;  // FORMAT or FORMAT=PATH
    MapOutputFlags map_outputs;        // --irradiance-map, --reference, --error-map (single bakes)
    // --preview PNG and --preview-exposure EV: the picture of the bake (a single bake only).
    std::string preview;
    double preview_exposure = 0;
    CLI::Option* preview_exposure_option = nullptr;
    std::string preview_display, preview_view;
    // --check GOLDEN: compare the result with a golden one; --update-golden rewrites it instead.
    std::string check;
    bool update_golden = false;
    ComparisonFlags check_flags;
    Verbosity verbosity;
};

struct RenderCommand {
    std::string result;
    MapOutputFlags maps;  // maps.irradiance is -o
    int threads = 0;
    std::string refused_reference;  // --reference / --error-map: refused with a reason
    // --preview PNG (with or instead of -o) and its exposure; the colour configuration to display with.
    std::string preview;
    double preview_exposure = 0;
    CLI::Option* preview_exposure_option = nullptr;
    std::string preview_display, preview_view;
    ColourOptions colour;
};

struct CompareCommand {
    std::string expected, actual;
    ComparisonFlags flags;
    bool json = false;
    bool quiet = false;
};

// The flags every map may carry (also accepted in a manifest's per-map "args").
void setup_map_flags(CLI::App& app, MapFlags& flags);
// Turns the flags' text into flags.bake (idempotent). Throws Error(usage) naming the flag.
void resolve_map_flags(MapFlags& flags);

void setup_comparison_flags(CLI::App& app, ComparisonFlags& flags, const std::string& prefix);
// Throws Error(usage) naming the flag (with its prefix).
CompareOptions resolve_comparison_flags(const ComparisonFlags& flags, const std::string& prefix);

void setup_compare(CLI::App& app, CompareCommand& cmd);
int run_compare(CompareCommand& cmd);

void setup_bake(CLI::App& app, BakeCommand& cmd);
int run_bake(BakeCommand& cmd);

void setup_render(CLI::App& app, RenderCommand& cmd);
int run_render(RenderCommand& cmd);

// Bake's map flags; resolve checks them (Error(usage) naming the flag, `layout_flag`… for the spec).
void setup_bake_map_flags(CLI::App& app, MapOutputFlags& flags);
MapOutputs resolve_map_outputs(const MapOutputFlags& flags, const std::string& layout_flag, const std::string& size_flag,
                               const std::string& format_flag);
// The files of the requested maps of a bake (the reference and error maps need result.radiance_grid),
// appended to `files` for one write_files_atomically with the result.
void add_map_files(const MapOutputs& maps, const BakeResult& result, int threads, std::vector<std::pair<std::string, std::string>>& files);

// What a preview shows (preview.h): the irradiance in the output frame, the grid (source panel; and the
// reference spheres when `reference`), and how to display the working space.
struct PreviewSource {
    const SHCoefficients& irradiance;
    const Mat3& frame_matrix;
    const RadianceGrid* grid = nullptr;
    bool reference = false;
    const ColourConfig* config = nullptr;
    std::string working_space;
    std::string display, view;  // "" = the configuration's default display, its default view
};
// The picture as PNG bytes, through OpenColorIO's default display and view of `config` from the
// working space. Throws Error(usage) when the configuration does not know the working space.
std::string render_preview_png(const PreviewSource& source, double exposure_ev, int threads);
// --preview must name a .png; --preview-exposure lies in −64 … 64. Throws Error(usage).
void check_preview_flags(const std::string& preview, double exposure_ev);
// $OCIO names the configuration when --ocio-config does not (an empty $OCIO is unset).
void resolve_colour_flags(ColourOptions& c);
// --preview-display NAME and --preview-view NAME.
void setup_preview_display_flags(CLI::App& app, std::string& display, std::string& view);
// Throws Error(usage) naming the flag when `config` has no such display or view (for the working
// space `working`, "" = the default one).
void check_preview_display(const ColourConfig& config, const std::string& working, const std::string& display, const std::string& view);

// "shprobe: <line>" on stderr, serialised across threads.
void message(const std::string& line);

// Runs the whole program: parses argv, dispatches, maps every error onto the exit-code contract and
// prints it as one line on stderr. Returns the exit status.
int run(int argc, char** argv);

}  // namespace shprobe::cli
