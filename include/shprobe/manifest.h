// shprobe — a batch manifest: `shprobe.batch/1`, the maps of a batch with their own outputs and flags.
//
//     { "format": "shprobe.batch/1",
//       "maps": [ { "input": "skies/noon.exr" },
//                 { "input": "pisa/{face}.hdr", "output": "cubes/pisa.json", "args": ["--yaw", "90"] },
//                 { "input": ["px.hdr", "nx.hdr", "py.hdr", "ny.hdr", "pz.hdr", "nz.hdr"],
//                   "output": "six.json", "args": ["--layout", "faces"] } ] }
//
//  * input:  one path (a map, or a path with a {face} placeholder) or six face paths; relative paths
//            are relative to the manifest's directory (the result records the joined path).
//  * output: optional; the result's path inside --output-dir: relative, without "." or ".."
//            components (it cannot leave the directory); default: the name the command line gives.
//  * args:   optional; the flags of `shprobe bake` for this map (any flag a single map takes, not the
//            batch's own), applied over the command line's.
// Unknown keys, duplicate keys and more than max_manifest_maps maps are refused; every error is
// Error(bad_input): `manifest: "<file>": /maps/3/output: <what was expected>`.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace shprobe {

inline constexpr const char* manifest_format = "shprobe.batch/1";
inline constexpr std::size_t max_manifest_maps = 100000;
inline constexpr std::uintmax_t max_manifest_bytes = std::uintmax_t{64} << 20;

struct ManifestEntry {
    std::vector<std::string> inputs;    // one path or six, joined to the manifest's directory
    std::optional<std::string> output;  // relative to --output-dir
    std::vector<std::string> args;
    std::string pointer;  // "/maps/3", for messages
};

struct Manifest {
    std::string path;
    std::vector<ManifestEntry> maps;
};

// Parses a manifest; `path` names it in messages and anchors relative inputs.
Manifest parse_manifest(const std::string& text, const std::string& path);
Manifest read_manifest(const std::string& path);

}  // namespace shprobe
