// shprobe — the `shprobe.sh/1` result document (DESIGN.md, "Output").
//
// One JSON document per bake, byte-identical for identical inputs and options: no timings, dates,
// thread counts or absolute paths that the user did not give. Keys keep a fixed order. Doubles are
// written as the shortest decimal that reads back to the same double (nlohmann::json's dtoa), so
// `radiance` and `irradiance` read back exactly.
//
// Top-level keys: format, generator, basis, frame, colorspace, source, options, radiance, irradiance,
// [window, unwindowed: only with a --window other than none], lights, diagnostics, [max_error: only with --max-error]. See man/shprobe.1, "RESULT FORMAT".
#pragma once

#include <shprobe/bake.h>

#include <nlohmann/json.hpp>

#include <functional>
#include <string>
#include <string_view>

namespace shprobe {

inline constexpr const char* result_format = "shprobe.sh/1";

// The whole document as a DOM (a million lights make a DOM of some 2 GiB: write_result streams them).
nlohmann::ordered_json to_json(const BakeResult& r);

// Every option that can change a bake's numbers, as the result's `options` object records it (the
// thread count and the callbacks cannot, and are left out). Two bakes of the same files with equal
// options_json give identical results: `--skip-unchanged` relies on it.
nlohmann::ordered_json options_json(const BakeOptions& o);

// The document as text: pretty_text(to_json(r)), byte for byte, made without the DOM of the lights:
// their entries are made and written one at a time.
std::string to_text(const BakeResult& r);

// The same text handed to `sink` a piece at a time (pieces of about 1 MiB), as it is made: memory for
// the document without its lights' entries, whatever their number.
using ResultSink = std::function<void(std::string_view piece)>;
void write_result(const BakeResult& r, const ResultSink& sink);

// A document in the result's layout: two-space indented, an array of scalars on one line ([r, g, b]),
// with a final newline.
std::string pretty_text(const nlohmann::ordered_json& document);

}  // namespace shprobe
