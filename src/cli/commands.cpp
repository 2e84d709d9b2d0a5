#include "commands.h"

#include <shprobe/error.h>
#include <shprobe/output.h>
#include <shprobe/result.h>
#include <shprobe/version.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <iostream>
#include <new>

#include <unistd.h>

namespace shprobe::cli {

namespace {

void message(const std::string& line) { std::cerr << "shprobe: " << line << "\n"; }

NonFiniteOptions parse_nonfinite(const std::string& s) {
    if (s == "error") return {NonFinitePolicy::error, 0};
    if (s == "zero") return {NonFinitePolicy::zero, 0};
    if (s.rfind("clamp=", 0) == 0) {
        const std::string v = s.substr(6);
        char* end = nullptr;
        const double value = std::strtod(v.c_str(), &end);
        if (!v.empty() && end && *end == '\0' && std::isfinite(value) && value >= 0 && value <= std::numeric_limits<float>::max())
            return {NonFinitePolicy::clamp, static_cast<double>(static_cast<float>(value))};  // the value texels get
        throw_usage("--nonfinite: clamp=V needs a number 0 <= V <= 3.4028235e38, got " + quote(v));
    }
    throw_usage("--nonfinite: expected error, zero or clamp=V, got " + quote(s));
}

// A one-line progress indicator on stderr, only when stderr is a terminal.
class Progress {
public:
    Progress(bool enabled, std::string label) : enabled_(enabled && ::isatty(STDERR_FILENO)), label_(std::move(label)) {}
    ~Progress() { clear(); }
    void update(double fraction) {
        if (!enabled_) return;
        const int percent = static_cast<int>(fraction * 100);
        if (percent == last_) return;
        last_ = percent;
        std::fprintf(stderr, "\rshprobe: %s %3d%%", label_.c_str(), percent);
        std::fflush(stderr);
        shown_ = true;
    }
    void clear() {
        if (shown_) std::fprintf(stderr, "\r\033[K");
        shown_ = false;
    }

private:
    bool enabled_;
    std::string label_;
    int last_ = -1;
    bool shown_ = false;
};

}  // namespace

void setup_bake(CLI::App& app, BakeCommand& cmd) {
    app.add_option("map", cmd.bake.inputs,
                   "The environment map, in any format OpenImageIO reads; or one path with a {face} placeholder; or six face "
                   "files (+X -X +Y -Y +Z -Z) with --layout faces; none with --lights for a lights-only bake")
        ->type_name("MAP");
    app.add_option("--lights", cmd.lights, "A shprobe.lights/1 JSON file of analytical lights to fold into the SH")->type_name("FILE");
    app.add_option("--keep", cmd.bake.keep, "Keep the N most important lights out of the SH, listed for full shading")
        ->type_name("N")
        ->capture_default_str();
    app.add_option("--importance-weights", cmd.importance_weights,
                   "c1,c2 of the importance score c1*chroma + c2*intensity (default 0.7,0.3)")
        ->type_name("C1,C2");
    app.add_option("--layout", cmd.layout,
                   "auto (the OpenEXR envmap attribute, else the aspect ratio), latlong, hcross, vcross, hstrip, vstrip, faces, "
                   "exr-cube, angular, mirrorball")
        ->type_name("LAYOUT")
        ->capture_default_str();
    app.add_flag("--force-layout", cmd.bake.force_layout, "Let --layout contradict the file's OpenEXR envmap attribute");
    app.add_option("--face-rotate", cmd.face_rotate,
                   "FACE=DEGREES: the face as stored is the standard (OpenGL) face turned 90, 180 or 270 degrees clockwise; repeatable")
        ->type_name("FACE=DEG");
    app.add_option("--face-flip", cmd.face_flip,
                   "FACE=x|y|xy: the face as stored is mirrored left-right (x) and/or top-bottom (y), after any rotation; repeatable")
        ->type_name("FACE=AXES");
    app.add_option("--face-names", cmd.face_names,
                   "Six comma-separated names that {face} stands for, in +X,-X,+Y,-Y,+Z,-Z order (e.g. right,left,top,bottom,front,back)")
        ->type_name("NAMES");
    app.add_option("-o,--output", cmd.output, "Where to write the shprobe.sh/1 JSON result ('-' for standard output)")
        ->type_name("PATH")
        ->capture_default_str();
    app.add_option("--order", cmd.bake.order, "SH order N: coefficients for every band l <= N")
        ->type_name("N")
        ->capture_default_str();
    app.add_option("--threads", cmd.bake.threads, "Threads in all (0 = every core); the result does not depend on it")
        ->type_name("N")
        ->capture_default_str();
    app.add_option("--yaw", cmd.bake.frame.yaw_degrees, "Turn the environment about +Y by DEGREES, carrying +Z toward +X")
        ->type_name("DEGREES")
        ->capture_default_str();
    app.add_flag("--mirror-x", cmd.bake.frame.mirror_x, "Mirror the environment left to right (X -> -X)");
    app.add_option("--up", cmd.up, "Up axis of the output frame: y (canonical) or z ((x, y, z) -> (x, -z, y))")
        ->type_name("AXIS")
        ->check(CLI::IsMember({"y", "z"}))
        ->capture_default_str();
    app.add_option("--nonfinite", cmd.nonfinite, "NaN and infinite texels: error (fail), zero, or clamp=V")
        ->type_name("POLICY")
        ->capture_default_str();
    app.add_flag("--no-truncation-estimate", cmd.no_truncation_estimate,
                 "Project only up to --order (skip the bands that estimate the truncation error)");
    app.add_flag("-q,--quiet", cmd.verbosity.quiet, "No progress and no warnings on stderr (errors still print)");
    app.add_flag("-v,--verbose", cmd.verbosity.verbose, "Say what was decided and how long it took, on stderr");
}

int parse_face(const std::string& flag, const std::string& name) {
    static const char* spellings[6][4] = {{"+X", "px", "posx", "+x"}, {"-X", "nx", "negx", "-x"}, {"+Y", "py", "posy", "+y"},
                                          {"-Y", "ny", "negy", "-y"}, {"+Z", "pz", "posz", "+z"}, {"-Z", "nz", "negz", "-z"}};
    for (int f = 0; f < 6; ++f)
        for (const char* s : spellings[f])
            if (name == s) return f;
    throw_usage(flag + ": unknown face " + quote(name) + " (faces: +X -X +Y -Y +Z -Z, or px nx py ny pz nz)");
}

std::pair<int, std::string> split_face_value(const std::string& flag, const std::string& spec) {
    const std::size_t eq = spec.find('=');
    if (eq == std::string::npos) throw_usage(flag + ": expected FACE=VALUE, got " + quote(spec));
    return {parse_face(flag, spec.substr(0, eq)), spec.substr(eq + 1)};
}

int run_bake(BakeCommand& cmd) {
    cmd.bake.nonfinite = parse_nonfinite(cmd.nonfinite);
    if (!cmd.lights.empty()) cmd.bake.lights = cmd.lights;
    if (cmd.bake.inputs.empty() && cmd.lights.empty()) throw_usage("MAP is required (or --lights for a lights-only bake)");
    if (!cmd.importance_weights.empty()) {
        const std::size_t comma = cmd.importance_weights.find(',');
        char* e1 = nullptr;
        char* e2 = nullptr;
        const std::string a = cmd.importance_weights.substr(0, comma);
        const std::string b = comma == std::string::npos ? "" : cmd.importance_weights.substr(comma + 1);
        cmd.bake.importance_c1 = std::strtod(a.c_str(), &e1);
        cmd.bake.importance_c2 = std::strtod(b.c_str(), &e2);
        if (comma == std::string::npos || a.empty() || b.empty() || *e1 || *e2)
            throw_usage("--importance-weights: expected C1,C2 (two numbers), got " + quote(cmd.importance_weights));
    }
    cmd.bake.layout = parse_layout(cmd.layout);
    for (const std::string& spec : cmd.face_rotate) {
        const auto [face, value] = split_face_value("--face-rotate", spec);
        if (value != "0" && value != "90" && value != "180" && value != "270")
            throw_usage("--face-rotate: " + quote(spec) + ": the angle must be 0, 90, 180 or 270");
        cmd.bake.face_transforms[static_cast<std::size_t>(face)].rotate_cw = std::stoi(value);
    }
    for (const std::string& spec : cmd.face_flip) {
        const auto [face, value] = split_face_value("--face-flip", spec);
        if (value != "x" && value != "y" && value != "xy" && value != "yx") throw_usage("--face-flip: " + quote(spec) + ": expected x, y or xy");
        cmd.bake.face_transforms[static_cast<std::size_t>(face)].flip_x = value.find('x') != std::string::npos;
        cmd.bake.face_transforms[static_cast<std::size_t>(face)].flip_y = value.find('y') != std::string::npos;
    }
    if (!cmd.face_names.empty()) {
        std::array<std::string, 6> names;
        std::size_t start = 0;
        int n = 0;
        for (; n < 7; ++n) {
            const std::size_t comma = cmd.face_names.find(',', start);
            const std::string part = cmd.face_names.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
            if (part.empty() || n == 6) throw_usage("--face-names: expected six non-empty comma-separated names, got " + quote(cmd.face_names));
            names[static_cast<std::size_t>(n)] = part;
            if (comma == std::string::npos) break;
            start = comma + 1;
        }
        if (n != 5) throw_usage("--face-names: expected six non-empty comma-separated names, got " + quote(cmd.face_names));
        cmd.bake.face_names = names;
    }
    cmd.bake.frame.up = cmd.up == "z" ? UpAxis::z : UpAxis::y;
    cmd.bake.estimate_truncation = !cmd.no_truncation_estimate;
    if (cmd.verbosity.quiet && cmd.verbosity.verbose > 0) throw_usage("--quiet and --verbose: choose one");
    validate(cmd.bake);
    if (cmd.output != "-") {
        std::error_code ec;
        std::vector<std::string> read = cmd.bake.inputs;
        if (cmd.bake.lights) read.push_back(*cmd.bake.lights);
        for (const std::string& in : read)
            if (std::filesystem::equivalent(in, cmd.output, ec))
                throw_usage("-o: " + quote(cmd.output) + " is the input map; refusing to overwrite it");
    }

    const std::string input = cmd.bake.inputs.empty() ? cmd.lights : cmd.bake.inputs.front();
    Progress progress(!cmd.verbosity.quiet, "bake " + input);
    cmd.bake.progress = [&](double f) { progress.update(f); };
    if (cmd.verbosity.verbose > 0) cmd.bake.note = [&](const std::string& s) { message("bake: " + s); };
    if (!cmd.verbosity.quiet) cmd.bake.warning = [&](const std::string& s) {
        progress.clear();
        message("warning: " + s);
    };

    const auto start = std::chrono::steady_clock::now();
    const BakeResult result = bake(cmd.bake);
    progress.clear();
    write_file_atomically(cmd.output, to_text(result));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    if (!cmd.verbosity.quiet) {
        for (int c = 0; c < 3; ++c)
            if (result.minimum[static_cast<std::size_t>(c)].value < 0) {
                message("warning: " + quote(input) + ": the order-" + std::to_string(result.radiance.order) +
                        " irradiance goes negative (ringing); see diagnostics.min_irradiance");
                break;
            }
        if (result.census.nonfinite > 0)
            message("warning: " + quote(input) + ": " + std::to_string(result.census.nonfinite) +
                    " non-finite texel value(s) replaced (--nonfinite " + to_string(result.options.nonfinite) + ")");
    }
    if (cmd.verbosity.verbose > 0) {
        const ImageInfo im = result.source.files.empty() ? ImageInfo{} : result.source.files.front().image;
        char line[512];
        std::snprintf(line, sizeof line, "bake: %s: %s, %dx%d %s %s, order %d, %.3f s -> %s", quote(input).c_str(),
                      to_string(result.source.layout).c_str(), im.width, im.height, im.format.c_str(), im.pixel_type.c_str(),
                      result.radiance.order, seconds, cmd.output == "-" ? "standard output" : quote(cmd.output).c_str());
        message(line);
    }
    return 0;
}

int run(int argc, char** argv) {
    CLI::App app{"shprobe: prefilter HDR environment maps into spherical-harmonics irradiance.\n"
                 "Conventions, the result format and the exit codes are in shprobe(1).",
                 "shprobe"};
    app.set_version_flag("--version", std::string("shprobe ") + version);
    app.require_subcommand(1);
    BakeCommand bake_cmd;
    CLI::App* bake_app = app.add_subcommand("bake", "Project an environment map onto SH and write the coefficients as JSON");
    setup_bake(*bake_app, bake_cmd);

    auto is_command = [&](const std::string& name) {
        for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
            if (sub->check_name(name)) return true;
        return false;
    };
    if (argc > 1 && argv[1][0] != '-' && !is_command(argv[1])) {
        message("usage: unknown command " + quote(argv[1]) + " (commands: bake; see shprobe --help)");
        return static_cast<int>(ExitCode::usage);
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        std::string what = e.what();
        message("usage: " + what + " (see shprobe --help)");
        return static_cast<int>(ExitCode::usage);
    }

    try {
        if (bake_app->parsed()) return run_bake(bake_cmd);
        return static_cast<int>(ExitCode::usage);
    } catch (const Error& e) {
        message((e.code() == ExitCode::usage ? "usage: " : "") + std::string(e.what()));
        return static_cast<int>(e.code());
    } catch (const std::bad_alloc&) {
        message("internal: out of memory");
        return static_cast<int>(ExitCode::internal);
    } catch (const std::exception& e) {
        message(std::string("internal: ") + e.what());
        return static_cast<int>(ExitCode::internal);
    }
}

}  // namespace shprobe::cli
