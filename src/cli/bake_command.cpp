// `shprobe bake`: one map to a result, or a batch of maps into a directory.
//
// A batch is a list of MapJobs, all checked before the first is baked (flags, manifest entries,
// output names), then baked by --jobs workers that each get an equal share of the thread budget. Each
// map's result is written atomically when it is done; a failure stops the batch (the maps in flight
// finish) unless --keep-going is given. stdout carries nothing in a batch; progress, the per-map lines
// of -v and the summary go to stderr.
#include "commands.h"

#include <shprobe/error.h>
#include <shprobe/manifest.h>
#include <shprobe/exports.h>
#include <shprobe/output.h>
#include <shprobe/preview.h>
#include <shprobe/result_reader.h>
#include <shprobe/result.h>
#include <shprobe/sha256.h>
#include <shprobe/version.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <iostream>
#include <thread>

#include <unistd.h>

namespace shprobe::cli {

namespace fs = std::filesystem;

namespace {

std::mutex stderr_mutex;

// SIGINT and SIGTERM stop a bake cleanly: the first one is noted here, every bake in progress stops
// before its next band (nothing is written for it), no new map starts, and what finished is
// reported; the process then exits 128 + the signal's number. A second signal stops at once.
std::atomic<int> stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs a lock-free atomic");

extern "C" void on_stop_signal(int sig) {
    if (stop_signal.exchange(sig) != 0) {
        std::signal(sig, SIG_DFL);
        std::raise(sig);
    }
}

class StopSignals {
public:
    StopSignals() {
        struct sigaction sa {};
        sa.sa_handler = on_stop_signal;
        sigemptyset(&sa.sa_mask);
        sa.sa_flags = SA_RESTART;
        sigaction(SIGINT, &sa, &old_int_);
        sigaction(SIGTERM, &sa, &old_term_);
    }
    ~StopSignals() {
        sigaction(SIGINT, &old_int_, nullptr);
        sigaction(SIGTERM, &old_term_, nullptr);
    }
    StopSignals(const StopSignals&) = delete;
    StopSignals& operator=(const StopSignals&) = delete;

private:
    struct sigaction old_int_ {}, old_term_ {};
};

std::string signal_name(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "signal " + std::to_string(sig); }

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

// --window NAME[=VALUE] (window.h); the value's range is checked by validate(WindowOptions).
WindowOptions parse_window(const std::string& spec) {
    const std::size_t eq = spec.find('=');
    const std::string name = spec.substr(0, eq);
    const std::optional<WindowKind> kind = parse_window_kind(name);
    if (!kind) throw_usage("--window: unknown window " + quote(name) + " (windows: none, hann, lanczos, gauss, sloan)");
    WindowOptions w{*kind, std::nullopt};
    if (eq != std::string::npos) {
        const std::string v = spec.substr(eq + 1);
        char* end = nullptr;
        const double value = std::strtod(v.c_str(), &end);
        if (*kind == WindowKind::none || *kind == WindowKind::sloan) w.parameter = 0;  // refused by validate, naming the window
        else if (v.empty() || !end || *end != '\0') throw_usage("--window: " + quote(spec) + ": expected " + name + "=NUMBER");
        else w.parameter = value;
    }
    validate(w);
    return w;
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

// One line of progress on stderr, only when stderr is a terminal: a bake's fraction of rows, or a
// batch's maps done with their rate and the time left.
class Progress {
public:
    explicit Progress(bool enabled) : enabled_(enabled && ::isatty(STDERR_FILENO)) {}
    ~Progress() { clear(); }
    void show(const std::string& text) {
        if (!enabled_) return;
        std::lock_guard lock(stderr_mutex);
        if (text == last_) return;
        last_ = text;
        std::fprintf(stderr, "\rshprobe: %s\033[K", text.c_str());
        std::fflush(stderr);
        shown_ = true;
    }
    // Clears the line (before a message is printed, and at the end).
    void clear() {
        if (!enabled_) return;
        std::lock_guard lock(stderr_mutex);
        clear_locked();
    }
    void clear_locked() {
        if (shown_) std::fprintf(stderr, "\r\033[K");
        shown_ = false;
        last_.clear();
    }
    bool enabled() const { return enabled_; }

private:
    bool enabled_;
    bool shown_ = false;
    std::string last_;
};

std::string duration_text(double seconds) {
    const long s = std::lround(seconds);
    char buf[32];
    if (s >= 3600)
        std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
    else
        std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
    return buf;
}

// A result's file name for an input: its file name without the last extension, ".json" added
// ("maps/sky.exr" → "sky.json"); a {face} placeholder and the separators beside it are dropped, and
// when nothing is left the directory's name is used ("pisa/{face}.hdr" → "pisa.json").
std::string result_name(const std::string& input) {
    const fs::path p(input);
    std::string stem = p.filename().string();
    const std::size_t dot = stem.rfind('.');
    if (dot != std::string::npos && dot > 0) stem.resize(dot);
    const std::size_t face = stem.find("{face}");
    if (face != std::string::npos) {
        stem.erase(face, 6);
        auto separator = [](char c) { return c == '_' || c == '-' || c == '.' || c == ' '; };
        while (!stem.empty() && separator(stem.back())) stem.pop_back();
        while (!stem.empty() && separator(stem.front())) stem.erase(stem.begin());
        if (stem.empty()) stem = p.parent_path().filename().string();
    }
    if (stem.empty() || stem == "." || stem == "..") stem = "result";
    return stem + ".json";
}

std::string lower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

// Make / Ninja depfile escaping: a space and '#' take a backslash, '$' doubles.
std::string depfile_escape(const std::string& path) {
    std::string out;
    for (char c : path) {
        if (c == '\n' || c == '\r') throw_usage("--depfile: the path " + quote(path) + " holds a line break, which a depfile cannot name");
        if (c == ' ' || c == '#' || c == '\\') out += '\\';
        if (c == '$') out += '$';
        out += c;
    }
    return out;
}

struct ExportRequest {
    ExportFormat format;
    std::string path;
};

struct MapJob {
    std::string label;  // the input as given, for messages
    MapFlags flags;
    std::string output;  // "-" is stdout (a single bake only)
    std::vector<ExportRequest> exports;
    MapOutputs maps;
    std::string preview;  // --preview PNG ("" for none)
    double preview_exposure = 0;
    std::string preview_display, preview_view;  // "" = the configuration's defaults
    // --check: compare the result with this golden one (or rewrite it, with --update-golden).
    std::string golden;
    bool update_golden = false;
    CompareOptions comparison;
};

// --export FORMAT[=PATH] → what to write where; a bare FORMAT writes beside the result: its path
// without ".json" plus the format's suffix (sky.json → sky.glsl).
std::vector<ExportRequest> export_requests(const std::vector<std::string>& specs, const std::string& output, bool batch) {
    std::vector<ExportRequest> out;
    for (const std::string& spec : specs) {
        const std::size_t eq = spec.find('=');
        const std::string name = spec.substr(0, eq);
        const std::optional<ExportFormat> format = parse_export_format(name);
        if (!format) throw_usage("--export: unknown format " + quote(name) + " (formats: glsl, hlsl, gltf, three, unity, filament, rh-matrix)");
        for (const ExportRequest& r : out)
            if (r.format == *format) throw_usage("--export: " + name + " is given twice");
        std::string path;
        if (eq != std::string::npos) {
            if (batch) throw_usage("--export: " + quote(spec) + ": a batch names its exports after its results; give the format alone");
            path = spec.substr(eq + 1);
            if (path.empty()) throw_usage("--export: " + quote(spec) + ": expected FORMAT=PATH with a path");
        } else {
            if (output == "-") throw_usage("--export: " + name + " without =PATH needs -o FILE (exports are named after the result)");
            std::string stem = output;
            if (stem.size() > 5 && stem.compare(stem.size() - 5, 5, ".json") == 0) stem.resize(stem.size() - 5);
            path = stem + default_export_suffix(*format);
        }
        if (path == output) throw_usage("--export: " + quote(path) + " is the result's own path");
        out.push_back({*format, path});
    }
    return out;
}

enum class Outcome { not_run, baked, skipped, failed };

struct MapReport {
    Outcome outcome = Outcome::not_run;
    ExitCode code = ExitCode::success;
    std::string error;
    std::vector<std::string> files;  // what the bake read (for the depfile)
};

// Is the result already at `output` what this job would write? It is when it was written by this
// version of shprobe from files with the same paths and contents (SHA-256) under the same options.
// Anything unreadable or different means "bake it again"; the reason goes to -v. An input that is not
// a regular file (a pipe) can only be read once, so it is never hashed here: the map is baked again.
bool is_up_to_date(const MapJob& job, const std::vector<std::string>& files, std::string& reason) {
    std::error_code ec;
    if (job.output == "-" || !fs::is_regular_file(job.output, ec)) {
        reason = "no previous result";
        return false;
    }
    for (const ExportRequest& e : job.exports)
        if (!fs::is_regular_file(e.path, ec)) {
            reason = "the " + to_string(e.format) + " export " + quote(e.path) + " is missing";
            return false;
        }
    if (!job.preview.empty() && !fs::is_regular_file(job.preview, ec)) {
        reason = "the preview " + quote(job.preview) + " is missing";
        return false;
    }
    for (const std::string& f : files)
        if (!fs::is_regular_file(f, ec)) {
            reason = quote(f) + " is not a regular file (a pipe cannot be read twice)";
            return false;
        }
    ResultDocument previous;
    try {
        previous = read_result(job.output);
    } catch (const Error&) {
        reason = "the previous result is not a readable shprobe result";
        return false;
    }
    if (previous.generator_version != version) {
        reason = "the previous result was written by another version of shprobe";
        return false;
    }
    if (previous.options != options_json(job.flags.bake)) {
        reason = "the options differ";
        return false;
    }
    {
        // The OCIO configuration in use now (--ocio-config, else a non-empty $OCIO, both resolved into
        // config_path; empty: built-in) against the one the previous result records, path and content.
        const std::string& config = job.flags.bake.colour.config_path;
        const nlohmann::ordered_json::json_pointer path_ptr("/colorspace/config/path"), sha_ptr("/colorspace/config/sha256");
        const auto& doc = previous.document;
        const bool recorded = doc.contains(path_ptr) && doc.contains(sha_ptr);
        if (recorded != !config.empty() ||
            (recorded && (doc.at(path_ptr) != config || !fs::is_regular_file(config, ec) || doc.at(sha_ptr) != sha256_file(config)))) {
            reason = "the OCIO configuration changed";
            return false;
        }
    }
    const std::size_t maps = files.size() - (job.flags.bake.lights ? 1 : 0);
    if (previous.source_files.size() != maps) {
        reason = "the input files differ";
        return false;
    }
    for (std::size_t i = 0; i < maps; ++i)
        if (previous.source_files[i].first != files[i] || previous.source_files[i].second != sha256_file(files[i])) {
            reason = "the content of " + quote(files[i]) + " changed";
            return false;
        }
    const nlohmann::ordered_json::json_pointer lights_path("/lights/file/path");
    const bool had_lights = previous.document.contains(nlohmann::ordered_json::json_pointer("/lights/file"));
    if (job.flags.bake.lights) {
        const auto& doc = previous.document;
        if (!had_lights || !doc.contains(lights_path) || doc.at(lights_path) != *job.flags.bake.lights || !previous.lights_sha256 ||
            *previous.lights_sha256 != sha256_file(*job.flags.bake.lights)) {
            reason = "the lights file changed";
            return false;
        }
    } else if (had_lights) {
        reason = "the previous result folded in lights";
        return false;
    }
    return true;
}

struct Reporting {
    Verbosity verbosity;
    Progress* progress = nullptr;
    bool band_progress = false;  // a single bake shows its rows; a batch shows maps
};

void say(const Reporting& r, const std::string& line) {
    std::lock_guard lock(stderr_mutex);
    if (r.progress) r.progress->clear_locked();
    std::cerr << "shprobe: " << line << "\n";
}

// --check: the new result against the golden one. A mismatch prints the comparison's table on stderr
// and throws Error(comparison_failed); --update-golden rewrites the golden file (when it changed) and
// says how it changed.
void check_against_golden(const MapJob& job, const std::optional<ResultDocument>& golden, const std::string& text, const Reporting& rep) {
    const ResultDocument actual = parse_result(text, "bake of " + job.label);
    if (job.update_golden) {
        std::error_code ec;
        std::string how = "created";
        if (fs::exists(job.golden, ec)) {
            try {
                const Comparison c = compare(read_result(job.golden), actual, job.comparison);
                how = c.match ? "matched; rewritten" : "updated: " + std::to_string(c.failed_values) + " of " + std::to_string(c.compared_values) +
                                                           " values and " + std::to_string(c.metadata.size()) + " metadata fields changed";
            } catch (const Error&) {
                how = "replaced (the old file was not a readable result)";
            }
        }
        write_file_atomically(job.golden, text);
        if (!rep.verbosity.quiet) say(rep, "check: " + quote(job.golden) + ": " + how);
        return;
    }
    const Comparison c = compare(*golden, actual, job.comparison);
    if (c.match) {
        if (rep.verbosity.verbose > 0) say(rep, "check: " + quote(job.label) + " matches " + quote(job.golden));
        return;
    }
    if (!rep.verbosity.quiet) {
        std::lock_guard lock(stderr_mutex);
        std::cerr << to_table(c);
    }
    throw Error(ExitCode::comparison_failed, "check: " + quote(job.label) + ": the result differs from " + quote(job.golden) + " (" +
                                                 std::to_string(c.failed_values) + " of " + std::to_string(c.compared_values) +
                                                 " values outside the tolerance); --update-golden rewrites it");
}

// The stored (windowed) irradiance going negative, and a sloan window that could not prevent it.
void warn_ringing(const Reporting& rep, const std::string& label, const BakeResult& result) {
    const bool negative = std::any_of(result.minimum.begin(), result.minimum.end(), [](const ChannelMinimum& m) { return m.value < 0; });
    if (!negative) return;
    const std::string order = std::to_string(result.radiance.order);
    if (!result.window) {
        say(rep, "warning: " + quote(label) + ": the order-" + order + " irradiance goes negative (ringing); see diagnostics.min_irradiance");
    } else if (result.window->sloan && !result.window->sloan->achieved) {
        say(rep, "warning: " + quote(label) + ": --window sloan: " + result.window->sloan->note);
    } else {
        char value[64];
        std::snprintf(value, sizeof value, "%.17g", result.window->parameter);
        say(rep, "warning: " + quote(label) + ": the order-" + order + " irradiance goes negative (ringing) even with --window " +
                     to_string(result.window->kind) + "=" + value + "; see diagnostics.min_irradiance (--window sloan removes it)");
    }
}

// --preview: the picture of a bake (render_preview_png, render_command.cpp). The reference spheres only
// without lights: the reference integrates the map alone.
std::string preview_png(const BakeResult& result, const MapJob& job, int threads) {
    const ColourConfig config = ColourConfig::load(result.options.colour.config_path,
                                                   result.options.colour.config_origin.empty() ? "--ocio-config" : result.options.colour.config_origin);
    const RadianceGrid* grid = result.radiance_grid ? &*result.radiance_grid : nullptr;
    return render_preview_png(
        {result.irradiance, result.frame_matrix, grid, grid && !result.lights, &config, result.colour.working, job.preview_display, job.preview_view},
        job.preview_exposure, threads);
}

// Checks --preview and --preview-exposure and puts them in the job. Throws Error(usage).
void resolve_preview_flags(const BakeCommand& cmd, bool batch, MapJob& job) {
    const bool exposure_given = cmd.preview_exposure_option && cmd.preview_exposure_option->count() > 0;
    if (cmd.preview.empty()) {
        if (exposure_given) throw_usage("--preview-exposure: needs --preview PNG (the picture it exposes)");
        if (!cmd.preview_display.empty() || !cmd.preview_view.empty())
            throw_usage(std::string(cmd.preview_display.empty() ? "--preview-view" : "--preview-display") + ": needs --preview PNG");
        return;
    }
    if (batch) throw_usage("--preview: one map at a time (a batch writes no pictures); bake the map alone with --preview");
    check_preview_flags(cmd.preview, cmd.preview_exposure);
    if (cmd.preview == job.output) throw_usage("--preview: " + quote(cmd.preview) + " is the result's own path");
    for (const ExportRequest& e : job.exports)
        if (cmd.preview == e.path) throw_usage("--preview: " + quote(cmd.preview) + " is also the path of the " + to_string(e.format) + " export");
    job.preview = cmd.preview;
    job.preview_exposure = cmd.preview_exposure;
    job.preview_display = cmd.preview_display;
    job.preview_view = cmd.preview_view;
    // An unknown display or view fails now, not after the bake.
    if (!cmd.preview_display.empty() || !cmd.preview_view.empty()) {
        ColourOptions colour = job.flags.bake.colour;
        resolve_colour_flags(colour);
        const ColourConfig config = ColourConfig::load(colour.config_path, colour.config_origin.empty() ? "--ocio-config" : colour.config_origin);
        check_preview_display(config, colour.working_space, cmd.preview_display, cmd.preview_view);
    }
    job.flags.bake.collect_radiance_grid = true;  // the source panel and the reference spheres
}

// Bakes one map and writes its result. Throws Error.
void bake_map(const MapJob& job, int threads, bool skip_unchanged, const Reporting& rep, MapReport& report) {
    const auto start = std::chrono::steady_clock::now();
    BakeOptions options = job.flags.bake;
    options.threads = threads;
    options.cancelled = [] { return stop_signal.load() != 0; };
    if (rep.band_progress && rep.progress) {
        const std::string label = "bake " + job.label;
        options.progress = [&rep, label](double f) {
            char pct[16];
            std::snprintf(pct, sizeof pct, " %3d%%", static_cast<int>(f * 100));
            rep.progress->show(label + pct);
        };
    }
    const std::string prefix = rep.band_progress ? "bake: " : "bake: " + quote(job.label) + ": ";
    if (rep.verbosity.verbose > 0) options.note = [&rep, prefix](const std::string& s) { say(rep, prefix + s); };
    if (!rep.verbosity.quiet) options.warning = [&rep](const std::string& s) { say(rep, "warning: " + s); };

    report.files = input_files(options);
    if (skip_unchanged) {
        std::string reason;
        if (is_up_to_date(job, report.files, reason)) {
            report.outcome = Outcome::skipped;
            if (rep.verbosity.verbose > 0) say(rep, "bake: " + quote(job.label) + ": unchanged, skipped (" + quote(job.output) + ")");
            return;
        }
        if (rep.verbosity.verbose > 0) say(rep, "bake: " + quote(job.label) + ": " + reason + ", baking");
    }

    // A golden result that cannot be read fails the check before the bake, and before -o is written.
    std::optional<ResultDocument> golden;
    if (!job.golden.empty() && !job.update_golden) golden = read_result(job.golden);
    const BakeResult result = bake(options);
    if (rep.progress && rep.band_progress) rep.progress->clear();
    // Every text first, so that a failing export leaves no result behind it.
    const std::string text = to_text(result);
    std::vector<std::string> exported;
    const std::string colorspace = result.colour.working;
    for (const ExportRequest& e : job.exports)
        exported.push_back(export_text(e.format, result.radiance, {fs::path(job.output).filename().string(), colorspace}));
    // The result and its exports as one write: any that cannot be written leaves all as they were.
    std::vector<std::pair<std::string, std::string>> files;
    if (!job.output.empty()) files.emplace_back(job.output, text);
    for (std::size_t i = 0; i < job.exports.size(); ++i) files.emplace_back(job.exports[i].path, exported[i]);
    add_map_files(job.maps, result, threads, files);
    if (!job.preview.empty()) files.emplace_back(job.preview, preview_png(result, job, threads));
    write_files_atomically(files);
    if (!job.golden.empty()) check_against_golden(job, golden, text, rep);
    report.outcome = Outcome::baked;
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    if (!rep.verbosity.quiet) {
        warn_ringing(rep, job.label, result);
        if (result.census.nonfinite > 0)
            say(rep, "warning: " + quote(job.label) + ": " + std::to_string(result.census.nonfinite) +
                         " non-finite texel value(s) replaced (--nonfinite " + to_string(result.options.nonfinite) + ")");
    }
    if (rep.verbosity.verbose > 0) {
        const ImageInfo im = result.source.files.empty() ? ImageInfo{} : result.source.files.front().image;
        char line[1024];
        std::snprintf(line, sizeof line, "bake: %s: %s, %dx%d %s %s, order %d, %.3f s -> %s", quote(job.label).c_str(),
                      to_string(result.source.layout).c_str(), im.width, im.height, im.format.c_str(), im.pixel_type.c_str(),
                      result.radiance.order, seconds,
                      job.output == "-" ? "standard output" : job.output.empty() ? "(no -o: not written)" : quote(job.output).c_str());
        say(rep, line);
        if (const auto& e = result.reconstruction_error) {
            const ChannelError& worst = *std::max_element(e->per_channel.begin(), e->per_channel.end(),
                                                          [](const ChannelError& a, const ChannelError& b) { return a.max_abs < b.max_abs; });
            std::snprintf(line, sizeof line, "bake: %s: order-%d irradiance against the reference: max %.3g%% at (%.3f, %.3f, %.3f), rms %.3g%%",
                          quote(job.label).c_str(), e->order, 100 * worst.max_abs, worst.worst_direction.x, worst.worst_direction.y,
                          worst.worst_direction.z, 100 * worst.rms);
            say(rep, line);
        }
    }
}

void refuse_overwriting_inputs(const MapJob& job) {
    std::error_code ec;
    std::vector<std::string> read = job.flags.bake.inputs;
    if (job.flags.bake.lights) read.push_back(*job.flags.bake.lights);
    std::vector<std::pair<std::string, std::string>> written;
    if (job.output != "-") written.emplace_back("-o", job.output);
    for (const ExportRequest& e : job.exports) written.emplace_back("--export", e.path);
    if (!job.preview.empty()) written.emplace_back("--preview", job.preview);
    if (job.update_golden) written.emplace_back("--check", job.golden);
    if (!job.maps.irradiance.empty()) written.emplace_back("--irradiance-map", job.maps.irradiance);
    if (!job.maps.reference.empty()) written.emplace_back("--reference", job.maps.reference);
    if (!job.maps.error.empty()) written.emplace_back("--error-map", job.maps.error);
    std::set<std::string> seen;
    for (const auto& [flag, path] : written)
        if (!seen.insert(path).second) throw_usage(flag + ": " + quote(path) + " is also written by another output");
    for (const auto& [flag, path] : written)
        for (std::size_t i = 0; i < read.size(); ++i)
            if (fs::equivalent(read[i], path, ec))
                throw_usage(flag + ": " + quote(path) + (i < job.flags.bake.inputs.size() ? " is the input map" : " is the lights file") +
                            "; refusing to overwrite it");
}

void write_depfile(const std::string& path, const std::vector<MapJob>& jobs, const std::vector<MapReport>& reports) {
    std::string text;
    for (std::size_t i = 0; i < jobs.size(); ++i) {
        text += depfile_escape(jobs[i].output) + ":";
        for (const std::string& f : reports[i].files) text += " \\\n  " + depfile_escape(f);
        text += "\n";
    }
    write_file_atomically(path, text);
}

}  // namespace

void message(const std::string& line) {
    std::lock_guard lock(stderr_mutex);
    std::cerr << "shprobe: " << line << "\n";
}

// Colour management (OpenColorIO): the working space, the input's space, the configuration, exposure.
void setup_colour_flags(CLI::App& app, ColourOptions& c) {
    app.add_option("--colorspace", c.working_space, "Linear working space of the coefficients (default: Linear Rec.709 (sRGB))")->type_name("NAME");
    app.add_option("--input-colorspace", c.input_space, "Colour space of the input map(s), overriding the files' metadata")->type_name("NAME");
    app.add_option("--ocio-config", c.config_path, "OpenColorIO configuration file (default: $OCIO, else the built-in one)")->type_name("FILE");
    app.add_option("--exposure", c.exposure, "Multiply the map's radiance by 2^EV")->type_name("EV")->capture_default_str();
    app.add_option("--scale", c.scale, "Multiply the map's radiance by K (with --exposure: K * 2^EV)")->type_name("K")->capture_default_str();
}

// $OCIO names the configuration when --ocio-config does not (an empty $OCIO is unset).
void resolve_colour_flags(ColourOptions& c) {
    if (c.config_path.empty()) {
        const char* env = std::getenv("OCIO");
        if (env && *env) {
            c.config_path = env;
            c.config_origin = "$OCIO";
        }
    } else {
        const char* env = std::getenv("OCIO");
        if (c.config_origin.empty() || (c.config_origin == "$OCIO" && (!env || c.config_path != env))) c.config_origin = "--ocio-config";
    }
}

void setup_map_flags(CLI::App& app, MapFlags& f) {
    setup_colour_flags(app, f.bake.colour);
    app.add_option("--lights", f.lights, "A shprobe.lights/1 JSON file of analytical lights to fold into the SH")->type_name("FILE");
    app.add_option("--keep", f.bake.keep, "Keep the N most important lights out of the SH, listed for full shading")
        ->type_name("N")
        ->capture_default_str();
    app.add_option("--importance-weights", f.importance_weights, "c1,c2 of the importance score c1*chroma + c2*intensity (default 0.7,0.3)")
        ->type_name("C1,C2");
    app.add_option("--layout", f.layout,
                   "auto (the OpenEXR envmap attribute, else the aspect ratio), latlong, hcross, vcross, hstrip, vstrip, faces, "
                   "exr-cube, angular, mirrorball")
        ->type_name("LAYOUT")
        ->capture_default_str();
    app.add_flag("--force-layout", f.bake.force_layout, "Let --layout contradict the file's OpenEXR envmap attribute");
    app.add_option("--face-rotate", f.face_rotate,
                   "FACE=DEGREES: the face as stored is the standard (OpenGL) face turned 90, 180 or 270 degrees clockwise; repeatable")
        ->type_name("FACE=DEG");
    app.add_option("--face-flip", f.face_flip,
                   "FACE=x|y|xy: the face as stored is mirrored left-right (x) and/or top-bottom (y), after any rotation; repeatable")
        ->type_name("FACE=AXES");
    app.add_option("--face-names", f.face_names,
                   "Six comma-separated names that {face} stands for, in +X,-X,+Y,-Y,+Z,-Z order (e.g. right,left,top,bottom,front,back)")
        ->type_name("NAMES");
    app.add_option("--order", f.bake.order, "SH order N: coefficients for every band l <= N")->type_name("N")->capture_default_str();
    app.add_option("--yaw", f.bake.frame.yaw_degrees, "Turn the environment about +Y by DEGREES, carrying +Z toward +X")
        ->type_name("DEGREES")
        ->capture_default_str();
    app.add_flag("--mirror-x", f.bake.frame.mirror_x, "Mirror the environment left to right (X -> -X)");
    app.add_option("--up", f.up, "Up axis of the output frame: y (canonical) or z ((x, y, z) -> (x, -z, y))")
        ->type_name("AXIS")
        ->check(CLI::IsMember({"y", "z"}))
        ->capture_default_str();
    app.add_option("--nonfinite", f.nonfinite, "NaN and infinite texels: error (fail), zero, or clamp=V")->type_name("POLICY")->capture_default_str();
    app.add_flag("--no-truncation-estimate", f.no_truncation_estimate, "Project only up to --order (skip the bands that estimate the truncation error)");
    app.add_flag("--measure-error", f.measure_error,
                 "Measure the reconstruction error against the brute-force reference into diagnostics.reconstruction_error (no map written)");
    app.add_option("--window", f.window,
                   "Taper band l of the stored coefficients by w_l (w_0 = 1) against ringing: none, hann[=W], lanczos[=W] (width W in "
                   "bands, default order+1), gauss[=A] (w_l = exp(-A l(l+1))), or sloan (the weakest window that makes the irradiance "
                   "non-negative); the un-windowed coefficients stay in the result")
        ->type_name("NAME[=VALUE]")
        ->capture_default_str();
    app.add_option("--max-error", f.max_error,
                   "Project the coarsest downsample or MIP level whose bound on the irradiance error, relative to the mean irradiance, "
                   "is <= E (see MAX ERROR in the man page); recorded in the result's max_error")
        ->type_name("E");
}

// --max-error E: a finite number > 0.
std::optional<double> parse_max_error(const std::string& s) {
    if (s.empty()) return std::nullopt;
    char* end = nullptr;
    const double e = std::strtod(s.c_str(), &end);
    if (!end || *end != '\0' || !std::isfinite(e) || !(e > 0))
        throw_usage("--max-error: expected a finite number > 0 (the irradiance error relative to the mean irradiance), got " + quote(s));
    return e;
}

void resolve_map_flags(MapFlags& f) {
    resolve_colour_flags(f.bake.colour);
    f.bake.nonfinite = parse_nonfinite(f.nonfinite);
    f.bake.lights = f.lights.empty() ? std::nullopt : std::optional<std::string>(f.lights);
    f.bake.importance_c1 = 0.7;
    f.bake.importance_c2 = 0.3;
    if (!f.importance_weights.empty()) {
        const std::size_t comma = f.importance_weights.find(',');
        char* e1 = nullptr;
        char* e2 = nullptr;
        const std::string a = f.importance_weights.substr(0, comma);
        const std::string b = comma == std::string::npos ? "" : f.importance_weights.substr(comma + 1);
        f.bake.importance_c1 = std::strtod(a.c_str(), &e1);
        f.bake.importance_c2 = std::strtod(b.c_str(), &e2);
        if (comma == std::string::npos || a.empty() || b.empty() || *e1 || *e2)
            throw_usage("--importance-weights: expected C1,C2 (two numbers), got " + quote(f.importance_weights));
    }
    f.bake.layout = parse_layout(f.layout);
    f.bake.face_transforms = {};
    for (const std::string& spec : f.face_rotate) {
        const auto [face, value] = split_face_value("--face-rotate", spec);
        if (value != "0" && value != "90" && value != "180" && value != "270")
            throw_usage("--face-rotate: " + quote(spec) + ": the angle must be 0, 90, 180 or 270");
        f.bake.face_transforms[static_cast<std::size_t>(face)].rotate_cw = std::stoi(value);
    }
    for (const std::string& spec : f.face_flip) {
        const auto [face, value] = split_face_value("--face-flip", spec);
        if (value != "x" && value != "y" && value != "xy" && value != "yx") throw_usage("--face-flip: " + quote(spec) + ": expected x, y or xy");
        f.bake.face_transforms[static_cast<std::size_t>(face)].flip_x = value.find('x') != std::string::npos;
        f.bake.face_transforms[static_cast<std::size_t>(face)].flip_y = value.find('y') != std::string::npos;
    }
    f.bake.face_names.reset();
    if (!f.face_names.empty()) {
        std::array<std::string, 6> names;
        std::size_t start = 0;
        int n = 0;
        for (; n < 7; ++n) {
            const std::size_t comma = f.face_names.find(',', start);
            const std::string part = f.face_names.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
            if (part.empty() || n == 6) throw_usage("--face-names: expected six non-empty comma-separated names, got " + quote(f.face_names));
            names[static_cast<std::size_t>(n)] = part;
            if (comma == std::string::npos) break;
            start = comma + 1;
        }
        if (n != 5) throw_usage("--face-names: expected six non-empty comma-separated names, got " + quote(f.face_names));
        f.bake.face_names = names;
    }
    f.bake.frame.up = f.up == "z" ? UpAxis::z : UpAxis::y;
    f.bake.estimate_truncation = !f.no_truncation_estimate;
    f.bake.measure_error = f.measure_error;
    f.bake.window = parse_window(f.window);
    f.bake.max_error = parse_max_error(f.max_error);
}

void setup_bake(CLI::App& app, BakeCommand& cmd) {
    app.add_option("map", cmd.inputs,
                   "The environment map, in any format OpenImageIO reads; or one path with a {face} placeholder; or six face "
                   "files (+X -X +Y -Y +Z -Z) with --layout faces; none with --lights for a lights-only bake. With --output-dir, "
                   "each MAP is a map of its own (a batch)")
        ->type_name("MAP");
    cmd.output_option = app.add_option("-o,--output", cmd.output, "Where to write the shprobe.sh/1 JSON result ('-' for standard output)")
                            ->type_name("PATH")
                            ->capture_default_str();
    setup_map_flags(app, cmd.map);
    app.add_option("--threads", cmd.map.bake.threads, "Threads in all (0 = every core), shared by the --jobs of a batch; the result does not depend on it")
        ->type_name("N")
        ->capture_default_str();
    app.add_option("--output-dir", cmd.output_dir,
                   "Batch: bake every MAP (or every map of --manifest) into DIR/NAME.json, NAME being the map's file name without its "
                   "extension; created if missing")
        ->type_name("DIR");
    app.add_option("--manifest", cmd.manifest, "Batch: a shprobe.batch/1 JSON file listing the maps, with per-map outputs and flags")
        ->type_name("FILE");
    app.add_option("--jobs", cmd.jobs, "Batch: bake N maps at once (0 = one per core), sharing --threads between them")
        ->type_name("N")
        ->capture_default_str();
    app.add_flag("--keep-going", cmd.keep_going, "Batch: bake every map even when some fail, then list the failures (exit status of the first)");
    app.add_flag("--skip-unchanged", cmd.skip_unchanged,
                 "Leave a result alone when it records the same input contents (SHA-256), options and shprobe version");
    app.add_option("--depfile", cmd.depfile, "Write a Make/Ninja depfile: each result depends on the map, face and lights files it read")
        ->type_name("PATH");
    app.add_option("--export", cmd.exports,
                   "FORMAT[=PATH]: also write the order-2 lighting for an engine: glsl, hlsl, gltf, three, unity, filament, rh-matrix "
                   "(default PATH: the result's, .json replaced by the format's suffix); repeatable")
        ->type_name("FORMAT[=PATH]");
    app.add_option("--check", cmd.check,
                   "Compare the result with the golden result GOLDEN (exit 5 when they differ, with a table on stderr); the result itself "
                   "is written only with -o")
        ->type_name("GOLDEN");
    app.add_flag("--update-golden", cmd.update_golden, "With --check: rewrite GOLDEN with the new result instead of failing");
    setup_comparison_flags(app, cmd.check_flags, "check-");
    setup_bake_map_flags(app, cmd.map_outputs);
    app.add_option("--preview", cmd.preview,
                   "Also write PNG, a picture of the bake: the irradiance map and diffuse spheres lit by the SH, labelled (see PREVIEW "
                   "in the man page); a single bake only")
        ->type_name("PNG");
    cmd.preview_exposure_option = app.add_option("--preview-exposure", cmd.preview_exposure,
                                                 "Exposure of the --preview picture in stops, on top of its automatic key (mean radiance at 18% grey)")
                                      ->type_name("EV")
                                      ->capture_default_str();
    setup_preview_display_flags(app, cmd.preview_display, cmd.preview_view);
    app.add_flag("-q,--quiet", cmd.verbosity.quiet, "No progress and no warnings on stderr (errors still print)");
    app.add_flag("-v,--verbose", cmd.verbosity.verbose, "Say what was decided and how long it took, on stderr");
}

int run_bake(BakeCommand& cmd) {
    if (cmd.verbosity.quiet && cmd.verbosity.verbose > 0) throw_usage("--quiet and --verbose: choose one");
    if (cmd.map.bake.threads < 0 || cmd.map.bake.threads > max_threads)
        throw_usage("--threads: expected 0 (every core) to " + std::to_string(max_threads) + ", got " + std::to_string(cmd.map.bake.threads));
    const bool batch = !cmd.output_dir.empty() || !cmd.manifest.empty();
    resolve_map_flags(cmd.map);
    if (!cmd.exports.empty() && cmd.map.bake.order < 2) throw_usage("--export: the exports need --order 2 or more");

    std::vector<MapJob> jobs;
    if (cmd.update_golden && cmd.check.empty()) throw_usage("--update-golden: needs --check GOLDEN (the file to rewrite)");
    if (batch && !cmd.check.empty()) throw_usage("--check: one map at a time (a batch has no single golden result)");
    if (!batch) {
        if (cmd.inputs.empty() && cmd.map.lights.empty()) throw_usage("MAP is required (or --lights for a lights-only bake)");
        if (cmd.jobs != 1) throw_usage("--jobs: only a batch (--output-dir) bakes several maps");
        if (cmd.keep_going) throw_usage("--keep-going: only a batch (--output-dir) bakes several maps");
        if (cmd.skip_unchanged && cmd.output == "-") throw_usage("--skip-unchanged: needs -o FILE (a result to compare with)");
        if (!cmd.depfile.empty() && (cmd.output == "-" || !cmd.check.empty())) throw_usage("--depfile: needs -o FILE (the target the depfile names)");
        MapJob job;
        job.flags = cmd.map;
        job.flags.bake.inputs = cmd.inputs;
        job.label = cmd.inputs.empty() ? cmd.map.lights : cmd.inputs.front();
        job.output = cmd.output;
        if (!cmd.check.empty()) {
            if (cmd.skip_unchanged) throw_usage("--skip-unchanged: not with --check (a check always bakes)");
            job.golden = cmd.check;
            job.update_golden = cmd.update_golden;
            job.comparison = resolve_comparison_flags(cmd.check_flags, "check-");
            if (cmd.output_option && cmd.output_option->count() == 0) job.output.clear();  // no result on stdout
        }
        job.exports = export_requests(cmd.exports, job.output.empty() ? "-" : job.output, false);
        job.maps = resolve_map_outputs(cmd.map_outputs, "--irradiance-layout", "--irradiance-size", "--irradiance-format");
        if (!job.maps.irradiance.empty()) check_map_path(job.maps.spec, job.maps.irradiance, "--irradiance-map");
        if (!job.maps.reference.empty()) check_map_path(job.maps.spec, job.maps.reference, "--reference");
        if (!job.maps.error.empty()) check_map_path(job.maps.spec, job.maps.error, "--error-map");
        if (job.maps.needs_reference()) {
            const std::string flag = job.maps.reference.empty() ? "--error-map" : "--reference";
            if (job.flags.bake.lights) throw_usage(flag + ": not with --lights (the reference integrates the map alone, not the analytical lights)");
            job.flags.bake.measure_error = true;
        }
        if (job.maps.any() && cmd.skip_unchanged)
            throw_usage("--skip-unchanged: not with --irradiance-map/--reference/--error-map (a result does not record the maps' options)");
        resolve_preview_flags(cmd, false, job);
        validate(job.flags.bake);
        refuse_overwriting_inputs(job);
        jobs.push_back(std::move(job));
    } else {
        if (cmd.output_dir.empty()) throw_usage("--manifest: needs --output-dir DIR (where the results go)");
        {
            MapJob none;
            resolve_preview_flags(cmd, true, none);
        }
        if (cmd.output_option && cmd.output_option->count() > 0) throw_usage("-o: a batch (--output-dir) names its results itself; use a manifest's \"output\" to choose");
        for (const auto& [flag, value] : {std::pair<const char*, const std::string*>{"--irradiance-map", &cmd.map_outputs.irradiance},
                                          {"--reference", &cmd.map_outputs.reference},
                                          {"--error-map", &cmd.map_outputs.error}})
            if (!value->empty())
                throw_usage(std::string(flag) + ": one map at a time, not in a batch (--output-dir); bake the batch, then `shprobe render` each result, "
                            "or --measure-error for the figures");
        if (cmd.jobs < 0 || cmd.jobs > max_threads) throw_usage("--jobs: expected 0 (one per core) to " + std::to_string(max_threads) + ", got " + std::to_string(cmd.jobs));
        if (cmd.inputs.empty() && cmd.manifest.empty()) throw_usage("--output-dir: no MAP given (and no --manifest)");
        for (const std::string& in : cmd.inputs) {
            MapJob job;
            job.flags = cmd.map;
            job.flags.bake.inputs = {in};
            job.label = in;
            job.output = (fs::path(cmd.output_dir) / result_name(in)).string();
            job.exports = export_requests(cmd.exports, job.output, true);
            try {
                validate(job.flags.bake);
            } catch (const Error& e) {
                throw e.with_context(quote(in));
            }
            jobs.push_back(std::move(job));
        }
        if (!cmd.manifest.empty()) {
            const Manifest manifest = read_manifest(cmd.manifest);
            const fs::path base = fs::path(manifest.path).parent_path();
            for (const ManifestEntry& e : manifest.maps) {
                const std::string where = "manifest: " + quote(manifest.path) + ": " + e.pointer;
                MapJob job;
                job.flags = cmd.map;
                // The entry's flags over the command line's, parsed by the same code as the command line.
                CLI::App flags{"the flags of one map"};
                flags.set_help_flag();
                setup_map_flags(flags, job.flags);
                std::vector<std::string> args(e.args.rbegin(), e.args.rend());  // CLI11 takes them last first
                const std::string only_single = " (a map takes the flags of a single bake, not --output-dir, --jobs, -o, ...)";
                // Extras are collected rather than thrown: CLI11's own message lists them last first
                // ("2 --threads"), which reads as another command line than the one in the manifest.
                flags.allow_extras();
                try {
                    flags.parse(args);
                } catch (const CLI::Error& err) {
                    throw_bad_input(where + "/args: " + err.what() + only_single);
                }
                if (!flags.remaining().empty()) {
                    std::string extras;
                    for (const std::string& a : flags.remaining()) extras += (extras.empty() ? "" : " ") + a;
                    throw_bad_input(where + "/args: not a flag of a single bake: " + extras + only_single);
                }
                if (flags.count("--lights") > 0 && fs::path(job.flags.lights).is_relative() && !base.empty())
                    job.flags.lights = (base / job.flags.lights).string();
                job.flags.bake.inputs = e.inputs;
                job.label = e.inputs.front();
                job.output = (fs::path(cmd.output_dir) / (e.output ? *e.output : result_name(e.inputs.front()))).string();
                try {
                    resolve_map_flags(job.flags);
                    validate(job.flags.bake);
                } catch (const Error& err) {
                    throw_bad_input(where + ": " + err.what());
                }
                job.exports = export_requests(cmd.exports, job.output, true);
                jobs.push_back(std::move(job));
            }
        }
        // Two outputs must never land on one path: names that differ only in case collide too,
        // so a batch behaves the same on a case-insensitive file system.
        std::map<std::string, std::size_t> names;
        for (std::size_t i = 0; i < jobs.size(); ++i) {
            std::vector<std::string> written{jobs[i].output};
            for (const ExportRequest& e : jobs[i].exports) written.push_back(e.path);
            for (const std::string& path : written) {
                const auto [it, fresh] = names.emplace(lower(path), i);
                if (fresh) continue;
                if (jobs[it->second].label == jobs[i].label) throw_usage("--output-dir: " + quote(jobs[i].label) + " is given twice");
                throw_usage("--output-dir: " + quote(jobs[it->second].label) + " and " + quote(jobs[i].label) + " would both write " + quote(path) +
                            "; rename one, or give each an \"output\" in a --manifest");
            }
        }
        for (const MapJob& job : jobs) refuse_overwriting_inputs(job);
        std::set<fs::path> dirs{fs::path(cmd.output_dir)};
        for (const MapJob& job : jobs) dirs.insert(fs::path(job.output).parent_path());
        for (const fs::path& d : dirs) {
            std::error_code ec;
            fs::create_directories(d, ec);
            if (ec || !fs::is_directory(d))
                throw_output_failed("--output-dir: cannot create " + quote(d.string()) + (ec ? ": " + ec.message() : ": not a directory"));
        }
    }

    // The thread budget: --jobs maps at once, each with an equal share, never more threads than
    // the budget (one each at least).
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    const int budget = cmd.map.bake.threads == 0 ? cores : cmd.map.bake.threads;
    int workers = cmd.jobs == 0 ? budget : cmd.jobs;
    workers = std::max(1, std::min({workers, static_cast<int>(jobs.size()), budget}));
    const int threads_per_map = batch ? std::max(1, budget / workers) : cmd.map.bake.threads;

    Progress progress(!cmd.verbosity.quiet);
    Reporting rep{cmd.verbosity, &progress, !batch};
    std::vector<MapReport> reports(jobs.size());

    const StopSignals stop_signals;
    if (!batch) {
        try {
            bake_map(jobs[0], threads_per_map, cmd.skip_unchanged, rep, reports[0]);
        } catch (const Error& e) {
            if (e.code() != ExitCode::interrupted) throw;
            progress.clear();
            message(std::string(e.what()) + " by " + signal_name(stop_signal.load()) + "; nothing was written");
            return 128 + stop_signal.load();
        }
        progress.clear();
        if (!cmd.depfile.empty()) write_depfile(cmd.depfile, jobs, reports);
        return 0;
    }

    const auto start = std::chrono::steady_clock::now();
    std::atomic<std::size_t> next{0};
    std::atomic<bool> stop{false};
    std::mutex done_mutex;
    std::size_t done = 0;
    auto show_progress = [&] {
        if (!progress.enabled()) return;
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0;
        const std::size_t total = jobs.size();
        const int width = 20;
        const int filled = static_cast<int>(static_cast<double>(done) / static_cast<double>(total) * width);
        std::string bar = "[" + std::string(static_cast<std::size_t>(filled), '#') + std::string(static_cast<std::size_t>(width - filled), '.') + "]";
        char line[256];
        if (done > 0)
            std::snprintf(line, sizeof line, "batch %s %zu/%zu maps, %.2f maps/s, ETA %s", bar.c_str(), done, total, rate,
                          duration_text(static_cast<double>(total - done) / rate).c_str());
        else
            std::snprintf(line, sizeof line, "batch %s 0/%zu maps", bar.c_str(), total);
        progress.show(line);
    };
    show_progress();
    auto worker = [&] {
        for (;;) {
            if (stop.load() || stop_signal.load() != 0) return;
            const std::size_t i = next.fetch_add(1);
            if (i >= jobs.size()) return;
            MapReport& report = reports[i];
            try {
                bake_map(jobs[i], threads_per_map, cmd.skip_unchanged, rep, report);
            } catch (const Error& e) {
                report.outcome = e.code() == ExitCode::interrupted ? Outcome::not_run : Outcome::failed;
                report.code = e.code();
                report.error = e.what();
            } catch (const std::bad_alloc&) {
                report.outcome = Outcome::failed;
                report.code = ExitCode::internal;
                report.error = "internal: " + quote(jobs[i].label) + ": out of memory";
            } catch (const std::exception& e) {
                report.outcome = Outcome::failed;
                report.code = ExitCode::internal;
                report.error = "internal: " + quote(jobs[i].label) + ": " + e.what();
            }
            if (report.outcome == Outcome::failed) {
                say(rep, report.error);
                if (!cmd.keep_going) stop.store(true);
            }
            std::lock_guard lock(done_mutex);
            ++done;
            show_progress();
        }
    };
    std::vector<std::thread> pool;
    for (int w = 1; w < workers; ++w) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
    progress.clear();

    std::size_t baked = 0, skipped = 0, failed = 0, not_run = 0;
    std::vector<std::string> failures;
    ExitCode first_failure = ExitCode::success;
    for (std::size_t i = 0; i < jobs.size(); ++i) {
        switch (reports[i].outcome) {
            case Outcome::baked: ++baked; break;
            case Outcome::skipped: ++skipped; break;
            case Outcome::not_run: ++not_run; break;
            case Outcome::failed:
                ++failed;
                failures.push_back(quote(jobs[i].label));
                if (first_failure == ExitCode::success) first_failure = reports[i].code;
                break;
        }
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (failed > 0 && cmd.keep_going) {
        std::string list;
        for (const std::string& f : failures) list += (list.empty() ? "" : ", ") + f;
        message("batch: failed: " + list);
    }
    if (const int sig = stop_signal.load(); sig != 0) {
        char line[256];
        std::snprintf(line, sizeof line, "batch: interrupted by %s: %zu baked, %zu skipped, %zu failed, %zu not run, %zu maps in %.2f s", signal_name(sig).c_str(),
                      baked, skipped, failed, not_run, jobs.size(), seconds);
        message(line);
        return 128 + sig;
    }
    if (!cmd.verbosity.quiet || failed > 0) {
        char line[256];
        std::snprintf(line, sizeof line, "batch: %zu baked, %zu skipped, %zu failed%s, %zu maps in %.2f s", baked, skipped, failed,
                      not_run > 0 ? (", " + std::to_string(not_run) + " not run (stopped at the first failure; --keep-going bakes the rest)").c_str() : "",
                      jobs.size(), seconds);
        message(line);
    }
    if (failed > 0) return static_cast<int>(first_failure);
    if (!cmd.depfile.empty()) write_depfile(cmd.depfile, jobs, reports);
    return 0;
}

}  // namespace shprobe::cli
