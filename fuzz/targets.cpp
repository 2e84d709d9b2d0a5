#include "targets.h"

#include <shprobe/bake.h>
#include <shprobe/compare.h>
#include <shprobe/error.h>
#include <shprobe/lights.h>
#include <shprobe/manifest.h>
#include <shprobe/result.h>
#include <shprobe/result_reader.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

namespace shprobe::fuzz {

namespace {

std::string as_text(const std::uint8_t* data, std::size_t size) {
    return size == 0 ? std::string() : std::string(reinterpret_cast<const char*>(data), size);
}

void require(bool ok, const std::string& what) {
    if (!ok) throw InvariantViolation(what);
}

// The answer to bad input: its message must be one clean line.
void require_clean(const Error& e) { require(is_clean_line(e.what()), std::string("a message is not one clean line: ") + e.what()); }

std::string utf8_encoding(char32_t c) {
    std::string s;
    if (c < 0x80) {
        s += static_cast<char>(c);
    } else if (c < 0x800) {
        s += static_cast<char>(0xc0 | (c >> 6));
        s += static_cast<char>(0x80 | (c & 0x3f));
    } else if (c < 0x10000) {
        s += static_cast<char>(0xe0 | (c >> 12));
        s += static_cast<char>(0x80 | ((c >> 6) & 0x3f));
        s += static_cast<char>(0x80 | (c & 0x3f));
    } else {
        s += static_cast<char>(0xf0 | (c >> 18));
        s += static_cast<char>(0x80 | ((c >> 12) & 0x3f));
        s += static_cast<char>(0x80 | ((c >> 6) & 0x3f));
        s += static_cast<char>(0x80 | (c & 0x3f));
    }
    return s;
}

bool starts_with(const std::uint8_t* data, std::size_t size, const char* magic, std::size_t n) {
    return size >= n && std::memcmp(data, magic, n) == 0;
}

// The extension a user's file of this content would carry: OpenImageIO tries the reader the extension
// names first (and the others only when it refuses), so the reader under test is the one a real file
// of this kind meets. Unknown content gets ".exr" (the most common map format).
const char* extension_for(const std::uint8_t* data, std::size_t size) {
    if (starts_with(data, size, "#?", 2)) return ".hdr";
    if (starts_with(data, size, "PF", 2) || starts_with(data, size, "Pf", 2)) return ".pfm";
    if (starts_with(data, size, "II*\0", 4) || starts_with(data, size, "MM\0*", 4)) return ".tif";
    return ".exr";
}

// One directory per process (libFuzzer runs one input at a time; parallel jobs are separate
// processes), removed when the process exits.
const std::filesystem::path& scratch_directory() {
    static const std::filesystem::path dir = [] {
        namespace fs = std::filesystem;
        const fs::path p = fs::temp_directory_path() / ("shprobe-fuzz-" + std::to_string(::getpid()));
        fs::create_directories(p);
        static const fs::path to_remove = p;
        std::atexit([] {
            std::error_code ec;
            fs::remove_all(to_remove, ec);
        });
        return p;
    }();
    return dir;
}

std::string write_scratch_file(const std::string& name, const std::uint8_t* data, std::size_t size) {
    const std::string path = (scratch_directory() / name).string();
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    if (!out) throw std::runtime_error("fuzz: cannot write " + path);
    return path;
}

// A result the library wrote must read back: a shprobe::Error here is a bug, not bad input.
void read_back(const BakeResult& r, int order) {
    try {
        const ResultDocument back = parse_result(to_text(r), "baked.json");
        require(back.order == order, "a baked result reads back with another order");
    } catch (const Error& e) {
        throw InvariantViolation(std::string("a baked result does not read back: ") + e.what());
    }
}

void bake_and_read_back(const std::string& path, Layout layout) {
    BakeOptions o;
    o.inputs = {path};
    o.layout = layout;
    o.order = 2;
    o.threads = 1;
    // Small bands: several per map, so band boundaries, tile and chunk alignment are exercised on
    // tiny files too.
    o.read.band_bytes = 4096;
    read_back(bake(o), o.order);
}

}  // namespace

bool is_clean_line(std::string_view message) {
    for (std::size_t i = 0; i < message.size();) {
        const unsigned char lead = static_cast<unsigned char>(message[i]);
        const std::size_t n = lead < 0x80 ? 1 : (lead >> 5) == 0x6 ? 2 : (lead >> 4) == 0xe ? 3 : (lead >> 3) == 0x1e ? 4 : 0;
        if (n == 0 || i + n > message.size()) return false;
        char32_t c = n == 1 ? lead : n == 2 ? lead & 0x1fu : n == 3 ? lead & 0x0fu : lead & 0x07u;
        for (std::size_t k = 1; k < n; ++k) c = (c << 6) | (static_cast<unsigned char>(message[i + k]) & 0x3fu);
        // The shortest encoding of a code point in range, and no surrogate.
        if (c > 0x10ffff || (c >= 0xd800 && c <= 0xdfff) || utf8_encoding(c) != message.substr(i, n)) return false;
        const bool control = c < 0x20 || (c >= 0x7f && c < 0xa0);
        const bool layout = c == 0x061c || c == 0x200e || c == 0x200f || (c >= 0x2028 && c <= 0x202e) || (c >= 0x2066 && c <= 0x2069) || c == 0xfeff;
        if (control || layout) return false;
        i += n;
    }
    return true;
}

int fuzz_lights(const std::uint8_t* data, std::size_t size) {
    try {
        parse_lights(as_text(data, size), "fuzz/lights.json");
    } catch (const Error& e) {
        require_clean(e);
        return 0;
    }
    // It parses: bake it alone (read_lights, ranking with one light kept, the closed forms, the
    // result writer), and the result must read back.
    const std::string path = write_scratch_file("lights.json", data, size);
    BakeOptions o;
    o.lights = path;
    o.keep = 1;
    o.order = 4;
    o.threads = 1;
    BakeResult r;
    try {
        r = bake(o);
    } catch (const Error& e) {
        require_clean(e);
        return 0;
    }
    read_back(r, o.order);
    return 0;
}

int fuzz_result(const std::uint8_t* data, std::size_t size) {
    ResultDocument doc;
    try {
        doc = parse_result(as_text(data, size), "fuzz/result.json");
    } catch (const Error& e) {
        require_clean(e);
        return 0;
    }
    for (const CompareMetric metric : {CompareMetric::coefficients, CompareMetric::irradiance}) {
        CompareOptions o;
        o.metric = metric;
        const Comparison c = compare(doc, doc, o);
        require(c.match, "a result does not match itself under metric " + to_string(metric) + ":\n" + to_table(c));
        to_table(c);
        to_json(c).dump();
    }
    return 0;
}

int fuzz_manifest(const std::uint8_t* data, std::size_t size) {
    Manifest m;
    try {
        m = parse_manifest(as_text(data, size), "fuzz/manifest.json");
    } catch (const Error& e) {
        require_clean(e);
        return 0;
    }
    for (const ManifestEntry& e : m.maps) {
        require(e.inputs.size() == 1 || e.inputs.size() == 6, e.pointer + ": neither one input nor six");
        if (!e.output) continue;
        const std::filesystem::path p(*e.output);
        require(!e.output->empty() && p.is_relative(), e.pointer + ": output is not a relative path");
        for (const auto& part : p) require(part != ".." && part != ".", e.pointer + ": output has a . or .. component");
    }
    return 0;
}

int fuzz_image(const std::uint8_t* data, std::size_t size) {
    const std::string path = write_scratch_file(std::string("input") + extension_for(data, size), data, size);
    int width = 0, height = 0;
    try {
        const auto source = ImageSource::open(path);
        width = source->info().width;
        height = source->info().height;
        bake_and_read_back(path, Layout::automatic);
    } catch (const Error& e) {
        require_clean(e);
    }
    if (width > 0 && width == height) {
        for (const Layout layout : {Layout::angular, Layout::mirrorball}) {
            try {
                bake_and_read_back(path, layout);
            } catch (const Error& e) {
                require_clean(e);
            }
        }
    }
    return 0;
}

}  // namespace shprobe::fuzz
