// shprobe — fuzz targets: the bodies libFuzzer calls (fuzz/main.cpp) and the regression test replays
// (tests/fuzz_regressions_test.cpp).
//
// Contract of every target: it returns 0 for any input. shprobe::Error is the library's documented
// answer to bad input and is caught (its message must be one clean line: is_clean_line); anything else — another exception (a nlohmann::json type error,
// std::bad_alloc from an unbounded allocation), a crash, a sanitizer report, an input that runs past
// libFuzzer's -timeout — is a bug. Targets also check a few properties the library promises (a result
// compares equal to itself, a baked result reads back); a broken property throws InvariantViolation,
// which is not a shprobe::Error and so escapes like any other bug.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string_view>

namespace shprobe::fuzz {

struct InvariantViolation : std::logic_error {
    using std::logic_error::logic_error;
};

// True when `message` is one line that a terminal prints as it is (the rule of error.h): well-formed
// UTF-8 without control characters (C0, DEL, C1), line or paragraph separators, bidirectional
// controls or byte-order marks. Every target requires it of every shprobe::Error it catches. Decoded
// here by re-encoding each code point, independently of the library's own escaping.
bool is_clean_line(std::string_view message);

// parse_lights; when it parses, a lights-only bake of the file (order 4, one light kept), whose result
// must read back.
int fuzz_lights(const std::uint8_t* data, std::size_t size);
// parse_result; when it parses, compare the document with itself under both metrics (it must match)
// and render to_table and to_json.
int fuzz_result(const std::uint8_t* data, std::size_t size);
// parse_manifest; every output accepted must be a relative path without "." or ".." components.
int fuzz_manifest(const std::uint8_t* data, std::size_t size);
// The bytes as an image file (in a per-process temporary directory, its extension taken from the
// magic number so that OpenImageIO picks the reader as it would for a user's file), baked whole with
// threads = 1, order 2 and small bands: layout detection, the readers, the projectors; a square image
// is baked again as an angular probe and a mirror ball. A bake that succeeds is written as a result
// document, which must read back.
int fuzz_image(const std::uint8_t* data, std::size_t size);

struct Target {
    const char* name;  // also the directory name of its seeds and regressions
    int (*run)(const std::uint8_t*, std::size_t);
};
inline constexpr Target targets[] = {
    {"lights", fuzz_lights},
    {"result", fuzz_result},
    {"manifest", fuzz_manifest},
    {"image", fuzz_image},
};

}  // namespace shprobe::fuzz
