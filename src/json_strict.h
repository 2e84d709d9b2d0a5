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
#include <string_view>
#include <vector>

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
// The most JSON values parse_strict holds at once: values built, and the keys of the objects still
// open (remembered to refuse duplicates). What a plan skips is read, not built, and an element a plan
// streams is dropped once handed over, so a valid document of any size within its reader's byte
// limit stays far below; a bomb (`"extra": [{}, {}, …]` under a key a reader keeps) is refused here
// at about 100 bytes a value (26 MiB), not built at 2 GiB.
inline constexpr std::size_t max_json_values = std::size_t{1} << 18;

// An open container as parse_strict walks it: enough to name the step into its current member.
struct JsonLevel {
    bool array = false;
    std::size_t count = 0;  // elements begun (arrays): the current one is count − 1
    std::string last_key;   // objects: the current member's key
};

// Where a value sits: one step per level below the root, each an object key or an array index.
// Valid only during the call it is passed to.
class JsonPath {
public:
    JsonPath(const JsonLevel* levels, std::size_t size) : levels_(levels), size_(size) {}
    std::size_t size() const { return size_; }
    bool is_index(std::size_t i) const { return levels_[i].array; }
    std::size_t index(std::size_t i) const { return levels_[i].count - 1; }
    const std::string& key(std::size_t i) const { return levels_[i].last_key; }
    // Step i is the object key k.
    bool key_is(std::size_t i, std::string_view k) const { return !levels_[i].array && levels_[i].last_key == k; }
    // The RFC 6901 pointer of the first n steps ("" for the root).
    std::string pointer(std::size_t n) const;
    std::string pointer() const { return pointer(size_); }

private:
    const JsonLevel* levels_;
    std::size_t size_;
};

// What parse_strict makes of a value, decided before the value is read.
enum class JsonTake {
    build,      // the value and everything inside it
    filter,     // a container whose members are decided one by one (a scalar: built)
    name_only,  // an object member kept as its key with a null value: the value is read, not built
    skip,       // read (syntax, duplicate keys, nesting), not built, not kept
};

struct JsonRead {
    JsonTake take = JsonTake::build;
    // An array element handed to JsonPlan::element once read, then dropped (the array stays empty).
    bool stream = false;
};

// Which parts of a document a reader keeps: `decide` is asked for the root and for every member of
// a filtered container (not inside what is built or skipped); `element` receives each streamed
// element with its index, in document order, and may throw to stop the parse. Without a plan
// everything is built.
template <class Json>
struct JsonPlan {
    std::function<JsonRead(const JsonPath&)> decide;
    std::function<void(std::size_t index, const Json& value)> element;
};

// Parses JSON, refusing duplicate keys (naming their pointer), nesting deeper than max_json_depth
// (naming the pointer of the first container too deep) and more than max_json_values held at once
// (naming the outermost value being built, or skipped, there), and reporting syntax errors by line
// and column and number overflow (1e999) by pointer. These hold for skipped parts too. Everything
// else nlohmann::json accepts is accepted, including a leading UTF-8 byte-order mark; invalid UTF-8
// inside strings is a syntax error. Json is nlohmann::json or nlohmann::ordered_json.
template <class Json>
Json parse_strict(const std::string& text, const JsonSource& source, const JsonPlan<Json>& plan = {});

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
    std::vector<std::string> used_;  // a handful: searched in order
};

// Reads a JSON file's text for `source`: refuses a directory, a file (or FIFO) of more than `max_bytes`
// and an unreadable file, each with `<subject>: "<path>": <why>` (Error(bad_input)). While it waits on a
// FIFO for a writer or for data, `cancelled` (when given) is asked every 50 ms: true stops with
// Error(interrupted).
std::string read_json_text(const JsonSource& source, std::uintmax_t max_bytes, const std::function<bool()>& cancelled = nullptr);

extern template std::string describe(const nlohmann::json&);
extern template std::string describe(const nlohmann::ordered_json&);
extern template nlohmann::json parse_strict(const std::string&, const JsonSource&, const JsonPlan<nlohmann::json>&);
extern template nlohmann::ordered_json parse_strict(const std::string&, const JsonSource&, const JsonPlan<nlohmann::ordered_json>&);
extern template class Fields<nlohmann::json>;
extern template class Fields<nlohmann::ordered_json>;

}  // namespace shprobe::detail
