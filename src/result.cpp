#include <shprobe/result.h>

#include <shprobe/reconstruct.h>
#include <shprobe/version.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string_view>
#include <vector>

namespace shprobe {

namespace {

using json = nlohmann::ordered_json;

json coefficients(const SHCoefficients& c) {
    json a = json::array();
    for (const RGB& v : c.values) a.push_back({v[0], v[1], v[2]});
    return a;
}

json vec(const Vec3& v) { return json::array({v.x, v.y, v.z}); }
json rgb(const RGB& v) {
    json a = json::array();
    for (double x : v) a.push_back(std::isfinite(x) ? json(x) : json(nullptr));
    return a;
}

// diagnostics.reconstruction_error (reconstruct.h): the order-N irradiance against the brute-force
// reference, per channel.
json reconstruction_error_json(const ReconstructionError& e) {
    json channels = json::array();
    for (const ChannelError& c : e.per_channel)
        channels.push_back({{"mean_abs", c.mean_abs}, {"rms", c.rms}, {"max_abs", c.max_abs}, {"worst", c.worst}, {"worst_direction", vec(c.worst_direction)}});
    return {{"order", e.order},
            {"definition", "(E_sh - E_ref) / max(E_ref, floor) per channel, floor = 1e-3 * mean E_ref"},
            {"directions", {{"count", e.directions}, {"set", "Fibonacci lattice, output frame (as compare's irradiance metric)"}}},
            {"floor", rgb(e.floor)},
            {"per_channel", channels},
            {"reference",
             {{"method", "direct integration of max(0, n.w) over an area-weighted lat-long downsample of the source"},
              {"grid", {e.grid_width, e.grid_height}},
              {"subdivision", reference_subdivision},
              {"integration_accuracy", reference_integration_accuracy}}}};
}

std::string convention_name(LatLongConvention c) { return c == LatLongConvention::openexr ? "openexr" : "cells"; }

json min_irradiance_json(const std::array<ChannelMinimum, 3>& minimum) {
    json per_channel = json::array();
    bool negative = false;
    for (const ChannelMinimum& m : minimum) {
        per_channel.push_back({{"value", m.value}, {"direction", vec(m.direction)}});
        negative = negative || m.value < 0;
    }
    return {{"per_channel", per_channel}, {"negative", negative}};
}

// The ringing window (window.h): present only when one was asked for, so that results baked with
// --window none (the default) keep their bytes.
const char* window_definition(WindowKind k) {
    switch (k) {
        case WindowKind::hann: return "w_l = (1 + cos(pi l / width)) / 2 for l < width, else 0";
        case WindowKind::lanczos: return "w_l = sin(pi l / width) / (pi l / width) for 0 < l < width, w_0 = 1, else 0";
        case WindowKind::gauss: return "w_l = exp(-alpha l (l + 1))";
        case WindowKind::sloan: return "w_l = 1 / (1 + lambda (l (l + 1))^2), the weakest lambda that makes the irradiance non-negative";
        case WindowKind::none: break;
    }
    return "w_l = 1";
}

json window_json(const WindowReport& w) {
    json doc = {{"name", to_string(w.kind)},
                {"definition", window_definition(w.kind)},
                {"parameter", {{"name", window_parameter_name(w.kind)}, {"value", w.parameter}}},
                {"factors", w.factors},
                {"applied_to", "radiance and irradiance, every band l multiplied by w_l, after the lights were folded in"},
                {"irradiance_change_relative_rms", rgb(w.change)}};
    if (w.sloan) {
        const SloanChoice& s = *w.sloan;
        doc["search"] = {{"method", "bisection in log lambda"},
                         {"tolerance", sloan_tolerance},
                         {"achieved", s.achieved},
                         {"already_non_negative", s.already_non_negative},
                         {"lambda_below", s.lambda_below},
                         {"evaluations", s.evaluations},
                         {"note", s.note}};
    }
    return doc;
}

// The colour flags as given (the config file's content is in the result's colorspace.config.sha256).
json colour_options_json(const ColourOptions& c) {
    return {{"colorspace", c.working_space.empty() ? json(nullptr) : json(c.working_space)},
            {"input_colorspace", c.input_space.empty() ? json(nullptr) : json(c.input_space)},
            {"ocio_config", c.config_path.empty() ? json(nullptr) : json(c.config_path)},
            {"exposure", c.exposure},
            {"scale", c.scale}};
}

json input_colour_json(const SourceFile& f) {
    json j = {{"name", f.colour.name}, {"origin", f.colour.origin}, {"converted", !f.conversion.empty()}};
    if (!f.conversion.empty()) j["transform"] = f.conversion;
    return j;
}

// The colour space of the numbers, of each input and how one became the other.
json colour_json(const BakeResult& r) {
    const ColourReport& c = r.colour;
    json config = {{"origin", c.config_origin}};
    if (c.config_origin == "built-in") {
        config["name"] = c.config;
    } else {
        config["path"] = c.config;
        config["sha256"] = c.config_sha256;
    }
    config["ocio_version"] = ocio_version();
    json input = nullptr;
    bool converted = false;
    for (const SourceFile& f : r.source.files) converted = converted || !f.conversion.empty();
    if (!r.source.files.empty()) {
        input = input_colour_json(r.source.files[0]);
        for (const SourceFile& f : r.source.files)
            if (f.colour.name != r.source.files[0].colour.name || f.conversion != r.source.files[0].conversion) {
                input = {{"name", "per file (see source.files[].colorspace)"}, {"origin", "per file"}, {"converted", converted}};
                break;
            }
    }
    return {{"name", c.working},
            {"origin", c.working_origin == "default" ? "default working space (linear Rec.709 primaries, D65)" : flag(Option::colorspace)},
            {"linear", true},
            {"converted", converted},
            {"input", input},
            {"exposure", c.exposure},
            {"scale", c.scale},
            {"factor", c.factor},
            {"factor_definition", "the map's radiance was multiplied by factor = scale * 2^exposure (lights are not)"},
            {"config", config}};
}

// max_error (max_error.h): present only with --max-error, so that other results keep their bytes.
json bound_json(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json max_error_json(const MaxErrorReport& m) {
    json doc = {{"requested", m.requested},
                {"metric", "max over directions n and channels of |E(n) - E_full(n)| / mean(E_full), E the order-N irradiance, E_full the exact "
                           "per-texel integration of the full-resolution map"},
                {"strategy", m.strategy},
                {"factor", m.factor}};
    if (m.strategy == "mip") doc["mip_level"] = m.mip_level;
    if (!m.filter.empty()) doc["filter"] = m.filter;
    doc["projected"] = {{"width", m.projected_width}, {"height", m.projected_height}};
    doc["bound"] = bound_json(m.bound);
    if (m.a_priori_bound) doc["a_priori_bound"] = bound_json(*m.a_priori_bound);
    if (m.data_bound) doc["data_bound"] = bound_json(*m.data_bound);
    if (!m.levels_tried.empty()) {
        json tried = json::array();
        for (const MaxErrorAttempt& a : m.levels_tried)
            tried.push_back({{"mip_level", a.mip_level}, {"factor", a.factor}, {"data_bound", bound_json(a.data_bound)}, {"accepted", a.accepted}});
        doc["levels_tried"] = tried;
    }
    if (!m.notes.empty()) doc["notes"] = m.notes;
    return doc;
}

// lights.folded and lights.kept: one entry per light, the kept ones in rank order (the renderer
// shades the first ones first).
json light_entry(const LightsReport& lr, const RankedLight& k, const std::string* name, const std::string* kept_json) {
    json entry = {{"index", k.index}, {"type", to_string(k.type)}};
    if (name) entry["name"] = *name;
    entry["rank"] = k.rank;
    entry["score"] = k.score;
    entry["received"] = rgb(k.received);
    if (k.pin_keep || k.pin_fold) entry["pinned"] = k.pin_keep ? "keep" : "fold";
    if (k.kept)
        entry["light"] = json::parse(*kept_json);
    else
        entry["mean_irradiance"] = rgb(lr.mean_irradiance[static_cast<std::size_t>(k.index)]);
    return entry;
}

// Each entry of lights.folded (kept = false) or lights.kept (kept = true), in the order the result
// lists them, made one at a time.
void for_each_light_entry(const LightsReport& lr, bool kept, const std::function<void(const json&)>& emit) {
    if (!kept) {
        auto name = lr.names.begin();
        for (const RankedLight& k : lr.ranking) {
            while (name != lr.names.end() && name->first < k.index) ++name;
            const std::string* n = name != lr.names.end() && name->first == k.index ? &name->second : nullptr;
            if (!k.kept) emit(light_entry(lr, k, n, nullptr));
        }
        return;
    }
    std::vector<std::size_t> order;  // positions in kept_json, by rank
    for (std::size_t i = 0; i < lr.kept_json.size(); ++i) order.push_back(i);
    const auto rank = [&](std::size_t i) { return lr.ranking[static_cast<std::size_t>(lr.kept_json[i].first)].rank; };
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return rank(a) < rank(b); });
    for (std::size_t i : order) {
        const int index = lr.kept_json[i].first;
        const auto name = std::lower_bound(lr.names.begin(), lr.names.end(), std::pair<int, std::string>(index, ""));
        const std::string* n = name != lr.names.end() && name->first == index ? &name->second : nullptr;
        emit(light_entry(lr, lr.ranking[static_cast<std::size_t>(index)], n, &lr.kept_json[i].second));
    }
}

std::size_t light_entry_count(const LightsReport& lr, bool kept) { return kept ? lr.kept_json.size() : lr.count - lr.kept_json.size(); }

// The result's lights section; with LightEntries::streamed its folded and kept arrays are left empty,
// for write_result to fill as it writes them.
enum class LightEntries { built, streamed };
json lights_json(const BakeResult& r, LightEntries entries) {
    if (!r.lights) return {{"folded", json::array()}, {"kept", json::array()}};
    const LightsReport& lr = *r.lights;
    json folded = json::array(), kept = json::array();
    if (entries == LightEntries::built) {
        for_each_light_entry(lr, false, [&](const json& e) { folded.push_back(e); });
        for_each_light_entry(lr, true, [&](const json& e) { kept.push_back(e); });
    }
    return {{"file", {{"path", lr.path}, {"sha256", lr.sha256}}},
            {"probe_position", vec(lr.probe_position)},
            {"importance_weights", {r.options.importance_c1, r.options.importance_c2}},
            {"keep", r.options.keep},
            {"count", lr.count},
            {"frame", "output frame: positions and directions as given, not moved by the frame options"},
            {"folded", folded},
            {"kept", kept}};
}

}  // namespace

json options_json(const BakeOptions& o) {
    json transforms = json::object();
    for (int f = 0; f < 6; ++f) {
        const FaceTransform& t = o.face_transforms[static_cast<std::size_t>(f)];
        if (!t.is_identity())
            transforms[cube_face_names[static_cast<std::size_t>(f)]] = {{"rotate_cw", t.rotate_cw}, {"flip_x", t.flip_x}, {"flip_y", t.flip_y}};
    }
    json doc = {{"order", o.order},
                {"layout", to_string(o.layout)},
                {"force_layout", o.force_layout},
                {"face_transforms", transforms},
                {"face_names", o.face_names ? json(*o.face_names) : json(nullptr)},
                {"yaw_degrees", o.frame.yaw_degrees},
                {"mirror_x", o.frame.mirror_x},
                {"up", to_string(o.frame.up)},
                {"nonfinite", to_string(o.nonfinite)},
                {"estimate_truncation", o.estimate_truncation},
                {"keep", o.keep},
                {"importance_weights", {o.importance_c1, o.importance_c2}}};
    // Only when set, so that results baked without them keep their bytes.
    if (o.latlong_convention) doc["latlong_convention"] = *o.latlong_convention == LatLongConvention::openexr ? "openexr" : "shprobe";
    if (o.measure_error) doc["measure_error"] = true;
    if (o.window.kind != WindowKind::none) {
        json w = {{"name", to_string(o.window.kind)}};
        if (o.window.kind != WindowKind::sloan) w[window_parameter_name(o.window.kind)] = resolved_window_parameter(o.window, o.order);
        doc["window"] = w;
    }
    doc["colour"] = colour_options_json(o.colour);
    if (o.max_error) doc["max_error"] = *o.max_error;
    return doc;
}

namespace {

json document_json(const BakeResult& r, LightEntries entries) {
    json doc;
    doc["format"] = result_format;
    doc["generator"] = {{"name", "shprobe"}, {"version", version}};
    json factors = json::array();
    for (int l = 0; l <= r.radiance.order; ++l) factors.push_back(irradiance_factor(l));
    doc["basis"] = {{"type", "real"},
                    {"normalization", "orthonormal"},
                    {"condon_shortley_phase", false},
                    {"ordering", "l*(l+1)+m"},
                    {"order", r.radiance.order},
                    {"count", coefficient_count(r.radiance.order)},
                    {"radiance_definition", "L_lm = integral of L(w) Y_lm(w) dw"},
                    {"irradiance_definition", "E_lm = A_l * L_lm"},
                    {"irradiance_factors", factors}};
    json matrix = json::array();
    for (const auto& row : r.frame_matrix) matrix.push_back({row[0], row[1], row[2]});
    doc["frame"] = {{"canonical", "+Y up, +Z at the centre of a lat-long map, +X to its right"},
                    {"yaw_degrees", r.options.frame.yaw_degrees},
                    {"mirror_x", r.options.frame.mirror_x},
                    {"up", to_string(r.options.frame.up)},
                    {"matrix", matrix}};
    doc["colorspace"] = colour_json(r);
    const SourceDescription& src = r.source;
    json source = {{"layout", to_string(src.layout)}, {"layout_decided_by", src.layout_reason}};
    if (src.layout == Layout::latlong) {
        json mapping = {{"convention", convention_name(src.convention)}};
        if (!src.convention_reason.empty()) mapping["decided_by"] = src.convention_reason;
        if (src.convention == LatLongConvention::openexr)
            mapping["note"] = "Imf::LatLongMap, the mirror image of the canonical frame (+X left of +Z)";
        source["mapping"] = mapping;
    }
    if (is_cube_layout(src.layout)) {
        source["face_size"] = src.face_size;
        source["face_grid"] = src.grid == CubeGrid::points ? "points (Imf::CubeMap: pixel centres on the face edges)" : "cells";
        if (!src.face_spelling.empty()) source["face_spelling"] = src.face_spelling;
        json frames = json::object();
        for (int f = 0; f < 6; ++f) {
            json m = json::array();
            for (const auto& row : src.face_frames[static_cast<std::size_t>(f)]) m.push_back({row[0], row[1], row[2]});
            frames[cube_face_names[static_cast<std::size_t>(f)]] = m;
        }
        source["face_frames"] = frames;
        json transforms = json::object();
        for (int f = 0; f < 6; ++f) {
            const FaceTransform& t = r.options.face_transforms[static_cast<std::size_t>(f)];
            if (!t.is_identity())
                transforms[cube_face_names[static_cast<std::size_t>(f)]] = {{"rotate_cw", t.rotate_cw}, {"flip_x", t.flip_x}, {"flip_y", t.flip_y}};
        }
        source["face_transforms"] = transforms;
        json blanks = json::array();
        for (const BlankReport& b : src.blanks) blanks.push_back({{"region", b.region}, {"nonzero_texels", b.nonzero_texels}});
        source["blank_regions"] = blanks;
    }
    json files = json::array();
    for (const SourceFile& f : src.files) {
        const ImageInfo& im = f.image;
        json j = {{"path", f.path}, {"sha256", f.sha256}};
        if (!f.face.empty()) j["face"] = f.face;
        j["format"] = im.format;
        j["width"] = im.width;
        j["height"] = im.height;
        j["data_window"] = {{"x", im.data_x}, {"y", im.data_y}, {"width", im.data_width}, {"height", im.data_height}};
        j["channels_in_file"] = im.file_channels;
        j["channels_used"] = im.channels_used;
        j["pixel_type"] = im.pixel_type;
        if (!im.decode_scale_origin.empty())
            j["decode_scale"] = {{"rgb", {im.decode_scale[0], im.decode_scale[1], im.decode_scale[2]}}, {"from", im.decode_scale_origin}};
        if (im.orientation != 1) j["orientation"] = im.orientation;
        j["colorspace"] = input_colour_json(f);
        files.push_back(j);
    }
    source["files"] = files;
    doc["source"] = source;
    doc["options"] = options_json(r.options);
    doc["radiance"] = coefficients(r.radiance);
    doc["irradiance"] = coefficients(r.irradiance);
    if (r.window) {
        doc["window"] = window_json(*r.window);
        doc["unwindowed"] = {{"radiance", coefficients(r.window->radiance)}, {"irradiance", coefficients(r.window->irradiance)}};
    }
    doc["lights"] = lights_json(r, entries);
    json diag = {{"texels", r.census.texels},
                 {"nonfinite_texels", r.census.nonfinite},
                 {"negative_texels", r.census.negative},
                 {"min_irradiance", min_irradiance_json(r.minimum)}};
    if (r.window) diag["min_irradiance_unwindowed"] = min_irradiance_json(r.window->minimum);
    if (r.census.first_nonfinite)
        diag["first_nonfinite_texel"] = {{"x", r.census.first_nonfinite->x},
                                         {"y", r.census.first_nonfinite->y},
                                         {"channel", r.census.first_nonfinite->channel}};
    if (r.truncation) {
        const TruncationEstimate& t = *r.truncation;
        diag["truncation"] = {{"order", t.order},
                              {"estimated_from_order", t.estimated_from},
                              {"relative_rms", rgb(t.relative_rms)},
                              {"max_abs_bound", rgb(t.max_abs_bound)},
                              {"relative_max_bound", rgb(t.relative_max_bound)}};
    }
    if (r.reconstruction_error) diag["reconstruction_error"] = reconstruction_error_json(*r.reconstruction_error);
    doc["diagnostics"] = diag;
    if (r.max_error) doc["max_error"] = max_error_json(*r.max_error);
    return doc;
}

}  // namespace

json to_json(const BakeResult& r) { return document_json(r, LightEntries::built); }

namespace {

bool is_flat(const json& j) {
    if (!j.is_array()) return false;
    for (const json& e : j)
        if (e.is_structured()) return false;
    return true;
}

// The text as it is made, handed to the sink a piece at a time (or all at once: no sink). Scalars
// are written by one serializer into the text itself (json::dump makes a serializer, and looks up
// the locale, for every number). Strings come from files too (channel names, attributes): bytes that
// are not UTF-8 become U+FFFD, so that the result is valid JSON (nlohmann's default throws); valid
// text is written as it is.
class TextOut {
public:
    explicit TextOut(const ResultSink* sink) : sink_(sink), serializer_(nlohmann::detail::output_adapter<char, std::string>(text_), ' ', json::error_handler_t::replace) {}
    TextOut(const TextOut&) = delete;
    TextOut& operator=(const TextOut&) = delete;

    std::string& text() { return text_; }
    void scalar(const json& j) { serializer_.dump(j, false, false, 0); }
    // A key as JSON text: most are plain ASCII, written as they are; others as a JSON string.
    void key(const std::string& k) {
        const bool plain = std::all_of(k.begin(), k.end(), [](char c) { return c >= 0x20 && c < 0x7f && c != '"' && c != '\\'; });
        if (plain) {
            text_ += '"';
            text_ += k;
            text_ += '"';
        } else {
            scalar(json(k));
        }
    }
    void flush_if_full() {
        if (sink_ && text_.size() >= piece_bytes) flush();
    }
    void flush() {
        if (sink_ && !text_.empty()) (*sink_)(text_);
        if (sink_) text_.clear();
    }

private:
    static constexpr std::size_t piece_bytes = std::size_t{1} << 20;
    const ResultSink* sink_;
    std::string text_;
    nlohmann::detail::serializer<json> serializer_;
};

// A value written by a function of its indent instead of from the DOM (the lights' entries).
struct Splice {
    const json* at;
    std::function<void(int indent, TextOut& out)> write;
};

// Like json::dump(2), but an array of scalars stays on one line: a coefficient row reads [r, g, b].
void write_pretty(const json& j, int indent, TextOut& out, const std::vector<Splice>& splices = {}) {
    for (const Splice& s : splices)
        if (s.at == &j) return s.write(indent, out);
    std::string& text = out.text();
    const auto pad = [&](int n) { text.append(static_cast<std::size_t>(n), ' '); };
    if (is_flat(j)) {
        text += '[';
        for (std::size_t i = 0; i < j.size(); ++i) {
            if (i) text += ", ";
            out.scalar(j[i]);
        }
        text += ']';
    } else if (j.is_array()) {
        text += "[\n";
        for (std::size_t i = 0; i < j.size(); ++i) {
            pad(indent + 2);
            write_pretty(j[i], indent + 2, out, splices);
            text += i + 1 < j.size() ? ",\n" : "\n";
        }
        pad(indent);
        text += ']';
    } else if (j.is_object()) {
        if (j.empty()) {
            text += "{}";
            return;
        }
        text += "{\n";
        std::size_t i = 0;
        for (auto it = j.begin(); it != j.end(); ++it, ++i) {
            pad(indent + 2);
            out.key(it.key());
            text += ": ";
            write_pretty(it.value(), indent + 2, out, splices);
            text += i + 1 < j.size() ? ",\n" : "\n";
        }
        pad(indent);
        text += '}';
    } else {
        out.scalar(j);
    }
    out.flush_if_full();
}

// The entries of lights.folded or lights.kept, as write_pretty would write the array they make.
void write_light_entries(const LightsReport& lr, bool kept, int indent, TextOut& out) {
    const std::size_t n = light_entry_count(lr, kept);
    if (n == 0) {
        out.text() += "[]";
        return;
    }
    const std::string inner(static_cast<std::size_t>(indent + 2), ' ');
    out.text() += "[\n";
    std::size_t i = 0;
    for_each_light_entry(lr, kept, [&](const json& entry) {
        out.text() += inner;
        write_pretty(entry, indent + 2, out);
        out.text() += ++i < n ? ",\n" : "\n";
    });
    out.text() += std::string(static_cast<std::size_t>(indent), ' ') + ']';
}

void write_document(const BakeResult& r, TextOut& out) {
    const json doc = document_json(r, LightEntries::streamed);
    std::vector<Splice> splices;
    if (r.lights) {
        const json& lights = doc.at("lights");
        splices.push_back({&lights.at("folded"), [&](int indent, TextOut& o) { write_light_entries(*r.lights, false, indent, o); }});
        splices.push_back({&lights.at("kept"), [&](int indent, TextOut& o) { write_light_entries(*r.lights, true, indent, o); }});
    }
    write_pretty(doc, 0, out, splices);
    out.text() += "\n";
}

}  // namespace

void write_result(const BakeResult& r, const ResultSink& sink) {
    TextOut out(&sink);
    write_document(r, out);
    out.flush();
}

std::string to_text(const BakeResult& r) {
    TextOut out(nullptr);
    write_document(r, out);
    return std::move(out.text());
}

std::string pretty_text(const json& document) {
    TextOut out(nullptr);
    write_pretty(document, 0, out);
    return std::move(out.text()) + "\n";
}

}  // namespace shprobe
