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

Manifest parse_manifest(const std::string& text, const std::string& path) {
    const detail::JsonSource source{"manifest", path};
    const json doc = detail::parse_strict<json>(text, source);
    detail::Fields<json> top(doc, "", source);
    const std::string format = top.string("format");
    if (format != manifest_format) source.fail("/format", "expected \"" + std::string(manifest_format) + "\", got " + detail::describe(json(format)));
    if (!top.has("maps")) source.fail("/maps", "missing (an array of maps)");
    const json& maps = top.at("maps");
    top.reject_unknown("a manifest");
    if (!maps.is_array()) source.fail("/maps", "expected an array of maps, got " + detail::describe(maps));
    if (maps.empty()) source.fail("/maps", "no maps");
    if (maps.size() > max_manifest_maps)
        source.fail("/maps", std::to_string(maps.size()) + " maps; a manifest may list at most " + std::to_string(max_manifest_maps));

    const fs::path base = fs::path(path).parent_path();
    Manifest m;
    m.path = path;
    for (std::size_t i = 0; i < maps.size(); ++i) {
        const std::string pointer = "/maps/" + std::to_string(i);
        detail::Fields<json> f(maps[i], pointer, source);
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
        m.maps.push_back(std::move(e));
    }
    return m;
}

Manifest read_manifest(const std::string& path) {
    return parse_manifest(detail::read_json_text(detail::JsonSource{"manifest", path}, max_manifest_bytes), path);
}

}  // namespace shprobe
