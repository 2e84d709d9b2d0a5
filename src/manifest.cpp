#include <shprobe/manifest.h>

#include <shprobe/error.h>
#include <shprobe/options.h>

#include "json_strict.h"

#include <filesystem>

namespace shprobe {

namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

std::string joined(const fs::path& base, const std::string& p) {
    const fs::path path(p);
    return path.is_absolute() || base.empty() ? p : (base / path).string();
}

}  // namespace

namespace {

// One map of the manifest (maps[i]), checked.
ManifestEntry read_map(const json& map, std::size_t i, const fs::path& base, const detail::JsonSource& source) {
    const std::string pointer = "/maps/" + std::to_string(i);
    detail::Fields<json> f(map, pointer, source);
    ManifestEntry e;
    e.pointer = pointer;
    if (!f.has("input")) source.fail(f.where("input"), "missing (a path, or an array of six face paths)");
    const json& input = f.at("input");
    if (input.is_string()) {
        e.inputs.push_back(input.get<std::string>());
    } else if (input.is_array() && input.size() == 6) {
        for (std::size_t k = 0; k < 6; ++k) {
            if (!input[k].is_string()) source.fail(f.where("input") + "/" + std::to_string(k), "expected a path, got " + detail::describe(input[k]));
            e.inputs.push_back(input[k].get<std::string>());
        }
    } else {
        source.fail(f.where("input"), "expected a path, or an array of six face paths, got " + detail::describe(input));
    }
    for (std::string& in : e.inputs) {
        if (in.empty() || in.find('\0') != std::string::npos) source.fail(f.where("input"), "expected a non-empty path");
        in = joined(base, in);
    }
    if (f.has("output")) {
        const std::string out = f.string("output");
        const fs::path p(out);
        bool escapes = out.empty() || p.is_absolute() || out.back() == '/' || out.find('\0') != std::string::npos;
        for (const fs::path& part : p) escapes = escapes || part == ".." || part == ".";
        if (escapes)
            source.fail(f.where("output"), "expected a relative file path inside " + std::string(flag(Option::output_dir)) + " (no \"..\", \".\" or leading \"/\"), got " +
                                               detail::describe(json(out)));
        e.output = out;
    }
    if (f.has("args")) {
        const json& args = f.at("args");
        if (!args.is_array()) source.fail(f.where("args"), "expected an array of strings (flags), got " + detail::describe(args));
        for (std::size_t k = 0; k < args.size(); ++k) {
            if (!args[k].is_string()) source.fail(f.where("args") + "/" + std::to_string(k), "expected a string, got " + detail::describe(args[k]));
            e.args.push_back(args[k].get<std::string>());
        }
    }
    f.reject_unknown("a map");
    return e;
}

// Inside "maps", an array's elements are `element` (counted, or read one at a time); an object (not
// an array of maps) is built for its message. Unknown keys are kept as names only, their values never
// built: they are refused all the same (Fields::reject_unknown).
detail::JsonRead manifest_part(const detail::JsonPath& p, detail::JsonTake element) {
    using detail::JsonTake;
    if (p.size() == 0) return {JsonTake::filter};
    const bool in_maps = p.key_is(0, "maps");
    if (p.size() == 1) return {p.is_index(0) || p.key_is(0, "format") ? JsonTake::build : in_maps ? JsonTake::filter : JsonTake::name_only};
    if (p.size() == 2) return p.is_index(1) ? detail::JsonRead{element, true} : detail::JsonRead{JsonTake::build};
    return {p.is_index(2) || p.key_is(2, "input") || p.key_is(2, "output") || p.key_is(2, "args") ? JsonTake::build : JsonTake::name_only};
}

}  // namespace

Manifest parse_manifest(const std::string& text, const std::string& path) {
    const detail::JsonSource source{"manifest", path};
    // First the structure and the top level, the maps counted; then each map in order.
    std::size_t count = 0;
    detail::JsonPlan<json> plan;
    plan.decide = [](const detail::JsonPath& p) { return manifest_part(p, detail::JsonTake::skip); };
    plan.element = [&](std::size_t, const json&) { ++count; };
    const json doc = detail::parse_strict<json>(text, source, plan);
    detail::Fields<json> top(doc, "", source);
    const std::string format = top.string("format");
    if (format != manifest_format) source.fail("/format", "expected \"" + std::string(manifest_format) + "\", got " + detail::describe(json(format)));
    if (!top.has("maps")) source.fail("/maps", "missing (an array of maps)");
    const json& maps = top.at("maps");
    top.reject_unknown("a manifest");
    if (!maps.is_array()) source.fail("/maps", "expected an array of maps, got " + detail::describe(maps));
    if (count == 0) source.fail("/maps", "no maps");
    if (count > max_manifest_maps) source.fail("/maps", std::to_string(count) + " maps; a manifest may list at most " + std::to_string(max_manifest_maps));

    const fs::path base = fs::path(path).parent_path();
    Manifest m;
    m.path = path;
    m.maps.reserve(count);
    plan.decide = [](const detail::JsonPath& p) { return manifest_part(p, detail::JsonTake::filter); };
    plan.element = [&](std::size_t i, const json& map) { m.maps.push_back(read_map(map, i, base, source)); };
    detail::parse_strict<json>(text, source, plan);
    return m;
}

Manifest read_manifest(const std::string& path) {
    return parse_manifest(detail::read_json_text(detail::JsonSource{"manifest", path}, max_manifest_bytes), path);
}

}  // namespace shprobe
