// shprobe — internal: strict JSON reading shared by the lights reader and the result reader.
//
// Every message has the shape
//     <subject>: "<file>": <JSON pointer>: <what was expected>        (a field)
//     <subject>: "<file>": parse error at line L, column C: …         (syntax)
// with <subject> naming the reader ("lights", "result"), so a user sees which kind of file failed.
// JSON pointers follow RFC 6901 (a key's "~" is written "~0", its "/" "~1"); control characters in
// keys are written \xNN so that a message stays on one line. The root is written "/".
#pragma once

#include <shprobe/sh.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <set>
#include <string>

namespace shprobe::detail {

// Where a JSON document came from, for messages.
struct JsonSource {
    std::string subject;  // "lights", "result"
    std::string path;     // as given

    // Throws Error(bad_input): `<subject>: "<path>": <pointer or "/">: <what>`.
    [[noreturn]] void fail(const std::string& pointer, const std::string& what) const;
};

// One reference token of a JSON pointer for an object key (RFC 6901, plus \xNN for control characters).
std::string pointer_token(const std::string& key);

// A value as it appears in a message: compact JSON, cut to 40 bytes (on a UTF-8 character boundary).
template <class Json>
std::string describe(const Json& j);

// A double as a message shows it (`<<` with the default precision: 0.5, 1e+10).
std::string number_text(double v);

// The deepest nesting parse_strict accepts (objects and arrays, the root counted as 1).
inline constexpr std::size_t max_json_depth = 64;

// Parses JSON, refusing duplicate keys (naming their pointer) and nesting deeper than max_json_depth
// (naming the pointer of the first container too deep), and reporting syntax errors by line and
// column and number overflow (1e999) by pointer. Everything else nlohmann::json accepts is accepted,
// including a leading UTF-8 byte-order mark; invalid UTF-8 inside strings is a syntax error.
// Json is nlohmann::json or nlohmann::ordered_json.
template <class Json>
Json parse_strict(const std::string& text, const JsonSource& source);

// Reads the fields of one JSON object, remembering which were used; leftovers are unknown fields.
// `obj` and `source` must outlive the Fields.
template <class Json>
class Fields {
public:
    Fields(const Json& obj, std::string pointer, const JsonSource& source);

    bool has(const std::string& key) const { return obj_.contains(key); }
    std::string where(const std::string& key) const { return pointer_ + "/" + pointer_token(key); }
    const std::string& pointer() const { return pointer_; }

    const Json& at(const std::string& key);
    // A finite number ≥ min (> min when min_exclusive); `fallback` when absent, else "missing".
    double number(const std::string& key, std::optional<double> fallback = std::nullopt, double min = -INFINITY,
                  bool min_exclusive = false);
    std::array<double, 3> triple(const std::string& key, std::optional<std::array<double, 3>> fallback = std::nullopt);
    // A triple normalised to unit length; [0, 0, 0] is refused.
    Vec3 direction(const std::string& key, std::optional<Vec3> fallback = std::nullopt);
    // A triple of components ≥ 0.
    RGB colour(const std::string& key, RGB fallback);
    // false when absent.
    bool boolean(const std::string& key);
    std::string string(const std::string& key, std::optional<std::string> fallback = std::nullopt);
    // Fails on the first key (in document order) that no accessor above asked for.
    void reject_unknown(const std::string& what) const;

private:
    const Json& obj_;
    std::string pointer_;
    const JsonSource& source_;
    std::set<std::string> used_;
};

// Reads a JSON file's text for `source`: refuses a directory, a file (or FIFO) of more than `max_bytes`
// and an unreadable file, each with `<subject>: "<path>": <why>` (Error(bad_input)). While it waits on a
// FIFO for a writer or for data, `cancelled` (when given) is asked every 50 ms: true stops with
// Error(interrupted).
std::string read_json_text(const JsonSource& source, std::uintmax_t max_bytes, const std::function<bool()>& cancelled = nullptr);

extern template std::string describe(const nlohmann::json&);
extern template std::string describe(const nlohmann::ordered_json&);
extern template nlohmann::json parse_strict(const std::string&, const JsonSource&);
extern template nlohmann::ordered_json parse_strict(const std::string&, const JsonSource&);
extern template class Fields<nlohmann::json>;
extern template class Fields<nlohmann::ordered_json>;

}  // namespace shprobe::detail
