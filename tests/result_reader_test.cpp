// Reading shprobe.sh/1 documents back: exact round trips, and every malformed input refused with a
// message naming the file, the JSON pointer (or line and column) and what was expected.
#include <shprobe/bake.h>
#include <shprobe/error.h>
#include <shprobe/result.h>
#include <shprobe/result_reader.h>

#include <gtest/gtest.h>

#include <unistd.h>
#include <bit>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>

#include "result_fixture.h"
#include "support.h"

namespace shprobe {
namespace {

using json = nlohmann::ordered_json;

std::string sample_text(int order = 2) { return to_text(test::sample_bake(order)); }

// The sample document, edited as JSON.
std::string edited(const std::function<void(json&)>& edit) {
    json j = json::parse(sample_text());
    edit(j);
    return j.dump(2);
}

// The sample document with one coefficient component replaced by raw text (not expressible as JSON).
std::string with_raw_component(const std::string& key, int index, int channel, const std::string& raw) {
    const std::string text =
        edited([&](json& j) { j[key][static_cast<std::size_t>(index)][static_cast<std::size_t>(channel)] = "@@"; });
    std::string out = text;
    out.replace(out.find("\"@@\""), 4, raw);
    return out;
}

std::string error_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input) << e.what();
        return e.what();
    }
    ADD_FAILURE() << "no error";
    return "";
}

bool valid_utf8_single_line(const std::string& s) {
    for (std::size_t i = 0; i < s.size(); ++i) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        if (c < 0x20) return false;
        if (c >= 0x80) {
            const std::size_t n = c >= 0xf0 ? 4 : c >= 0xe0 ? 3 : c >= 0xc2 ? 2 : 0;
            if (n == 0 || i + n > s.size()) return false;
            for (std::size_t k = 1; k < n; ++k)
                if ((static_cast<unsigned char>(s[i + k]) & 0xc0) != 0x80) return false;
            i += n - 1;
        }
    }
    return true;
}

// The message for `text`, which must start with the result prefix and be one valid line.
std::string parse_error(const std::string& text) {
    const std::string what = error_of([&] { parse_result(text, "r.json"); });
    EXPECT_EQ(what.rfind("result: \"r.json\": ", 0), 0u) << what;
    EXPECT_TRUE(valid_utf8_single_line(what)) << what;
    return what;
}

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE((haystack).find(needle), std::string::npos) << (haystack)

bool bit_identical(const SHCoefficients& a, const SHCoefficients& b) {
    if (a.order != b.order || a.values.size() != b.values.size()) return false;
    for (std::size_t i = 0; i < a.values.size(); ++i)
        for (std::size_t c = 0; c < 3; ++c)
            if (std::bit_cast<std::uint64_t>(a.values[i][c]) != std::bit_cast<std::uint64_t>(b.values[i][c])) return false;
    return true;
}

TEST(ResultReader, RoundTripIsBitIdentical) {
    for (int order : {0, 2, 8}) {
        const BakeResult r = test::sample_bake(order);
        const ResultDocument d = parse_result(to_text(r), "r.json");
        EXPECT_TRUE(bit_identical(d.radiance, r.radiance)) << "order " << order;
        EXPECT_TRUE(bit_identical(d.irradiance, r.irradiance)) << "order " << order;
        EXPECT_EQ(d.order, order);
    }
    // Values whose decimal form is awkward: shortest round-trip printing must bring back every bit,
    // including the sign of zero, subnormals and the extremes.
    BakeResult r = test::sample_bake(2);
    const double awkward[] = {0.1,
                              1.0 / 3,
                              -0.0,
                              0.0,
                              5e-324,
                              2.2250738585072014e-308,
                              std::numeric_limits<double>::max(),
                              -std::numeric_limits<double>::max(),
                              2.0,
                              1e22,
                              9007199254740993.0,
                              -123456789.123456789,
                              3.141592653589793,
                              std::nextafter(1.0, 2.0),
                              1e-300};
    std::size_t k = 0;
    for (auto& v : r.radiance.values)
        for (double& x : v) x = awkward[k++ % std::size(awkward)];
    for (auto& v : r.irradiance.values)
        for (double& x : v) x = -awkward[k++ % std::size(awkward)];
    const ResultDocument d = parse_result(to_text(r), "r.json");
    EXPECT_TRUE(bit_identical(d.radiance, r.radiance));
    EXPECT_TRUE(bit_identical(d.irradiance, r.irradiance));
    EXPECT_TRUE(std::signbit(d.radiance.values[0][2]));
}

TEST(ResultReader, ReadsTheMetadataAsWritten) {
    BakeResult r = test::sample_bake(3, FrameOptions{90, true, UpAxis::z});
    r.source.files[0].path = "ciel é.exr";
    r.colour.working = "ACEScg";
    const ResultDocument d = parse_result(to_text(r), "r.json");
    const json written = json::parse(to_text(r));
    EXPECT_EQ(d.path, "r.json");
    EXPECT_EQ(d.format, "shprobe.sh/1");
    EXPECT_EQ(d.generator_version, written["generator"]["version"]);
    EXPECT_EQ(d.basis, written["basis"]);
    EXPECT_EQ(d.frame, written["frame"]);
    EXPECT_EQ(d.frame["yaw_degrees"], 90.0);
    EXPECT_EQ(d.frame["up"], "z");
    EXPECT_EQ(d.colorspace["name"], "ACEScg");
    EXPECT_EQ(d.options, written["options"]);
    ASSERT_EQ(d.source_files.size(), 1u);
    EXPECT_EQ(d.source_files[0].first, "ciel é.exr");
    EXPECT_EQ(d.source_files[0].second, std::string(64, 'a'));
    EXPECT_FALSE(d.lights_sha256);

    const ResultDocument with_lights = parse_result(edited([](json& j) {
                                                        j["lights"]["file"] = {{"path", "l.json"}, {"sha256", "beef"}};
                                                    }),
                                                    "r.json");
    EXPECT_EQ(with_lights.lights_sha256, "beef");
    const ResultDocument without_options = parse_result(edited([](json& j) { j.erase("options"); }), "r.json");
    EXPECT_TRUE(without_options.options.is_null());
}

TEST(ResultReader, ToleratesUnknownKeysWithinVersion1) {
    const ResultDocument d = parse_result(edited([](json& j) {
                                              j["future_key"] = {{"anything", {1, 2, 3}}};
                                              j["basis"]["future"] = true;
                                              j["frame"]["future"] = "x";
                                              j.erase("diagnostics");
                                              j.erase("source");
                                              j.erase("lights");
                                          }),
                                          "r.json");
    EXPECT_TRUE(bit_identical(d.radiance, test::sample_bake(2).radiance));
    EXPECT_TRUE(d.source_files.empty());
}

TEST(ResultReader, FormatMustBeShprobeSh1) {
    EXPECT_EQ(parse_error(edited([](json& j) { j["format"] = "shprobe.sh/2"; })),
              R"(result: "r.json": /format: unsupported format version "shprobe.sh/2" (this shprobe reads "shprobe.sh/1"))");
    EXPECT_EQ(parse_error(edited([](json& j) { j["format"] = "shprobe.lights/1"; })),
              R"(result: "r.json": /format: not a shprobe result: expected "shprobe.sh/1", got "shprobe.lights/1")");
    EXPECT_EQ(parse_error(edited([](json& j) { j["format"] = 1; })),
              R"(result: "r.json": /format: not a shprobe result: expected "shprobe.sh/1", got 1)");
    EXPECT_EQ(parse_error(edited([](json& j) { j.erase("format"); })),
              R"(result: "r.json": /format: not a shprobe result: missing (expected "shprobe.sh/1"))");
    EXPECT_EQ(parse_error("[1, 2]"), R"(result: "r.json": /: not a shprobe result: expected a JSON object, got [1,2])");
    EXPECT_EQ(parse_error("\"shprobe.sh/1\""),
              R"(result: "r.json": /: not a shprobe result: expected a JSON object, got "shprobe.sh/1")");
    // A lights file is not a result.
    EXPECT_CONTAINS(parse_error(R"({"format": "shprobe.lights/1", "lights": []})"), "/format: not a shprobe result");
}

TEST(ResultReader, OrderMustBeAnIntegerInRange) {
    for (const json& bad :
         {json(33), json(-1), json(2.0), json("2"), json(nullptr), json(std::numeric_limits<std::uint64_t>::max())})
        EXPECT_EQ(parse_error(edited([&](json& j) { j["basis"]["order"] = bad; })),
                  "result: \"r.json\": /basis/order: expected an integer 0..32, got " + bad.dump());
    EXPECT_EQ(parse_error(edited([](json& j) { j["basis"].erase("order"); })),
              R"(result: "r.json": /basis/order: missing (an integer 0..32))");
    EXPECT_EQ(parse_error(edited([](json& j) { j["basis"]["count"] = 8; })),
              R"(result: "r.json": /basis/count: expected 9 ((order+1)^2 for order 2), got 8)");
    // 32 is the largest order: a document of that order reads (the arrays must then hold 1089 entries).
    const ResultDocument d = parse_result(sample_text(32), "r.json");
    EXPECT_EQ(d.radiance.values.size(), 1089u);
}

TEST(ResultReader, CoefficientArraysMustBeComplete) {
    EXPECT_EQ(parse_error(edited([](json& j) { j["radiance"].erase(8); })),
              R"(result: "r.json": /radiance: expected an array of 9 coefficients [r, g, b] (order 2), got 8 entries)");
    EXPECT_EQ(parse_error(edited([](json& j) {
                  j["irradiance"].push_back({1, 2, 3});
              })),
              R"(result: "r.json": /irradiance: expected an array of 9 coefficients [r, g, b] (order 2), got 10 entries)");
    EXPECT_EQ(parse_error(edited([](json& j) {
                  j["radiance"] = {{"0", 1}};
              })),
              R"(result: "r.json": /radiance: expected an array of 9 coefficients [r, g, b] (order 2), got {"0":1})");
    EXPECT_EQ(parse_error(edited([](json& j) { j.erase("irradiance"); })),
              R"(result: "r.json": /irradiance: missing (an array of 9 coefficients [r, g, b] (order 2)))");
    EXPECT_EQ(parse_error(edited([](json& j) {
                  j["irradiance"][3] = {1, 2};
              })),
              R"(result: "r.json": /irradiance/3: expected an array of 3 numbers [r, g, b], got [1,2])");
    EXPECT_EQ(parse_error(edited([](json& j) { j["radiance"][0] = 4; })),
              R"(result: "r.json": /radiance/0: expected an array of 3 numbers [r, g, b], got 4)");
}

TEST(ResultReader, CoefficientsMustBeFiniteNumbers) {
    EXPECT_EQ(parse_error(edited([](json& j) { j["radiance"][4][1] = "x"; })),
              R"(result: "r.json": /radiance/4/1: expected a finite number, got "x")");
    // nlohmann::json writes a NaN or an infinity as null.
    EXPECT_EQ(parse_error(edited([](json& j) { j["irradiance"][8][2] = nullptr; })),
              R"(result: "r.json": /irradiance/8/2: expected a finite number, got null)");
    EXPECT_EQ(parse_error(edited([](json& j) { j["radiance"][0][0] = true; })),
              R"(result: "r.json": /radiance/0/0: expected a finite number, got true)");
    EXPECT_EQ(parse_error(with_raw_component("radiance", 4, 1, "1e999")),
              R"(result: "r.json": /radiance/4/1: number overflow parsing '1e999')");
    EXPECT_EQ(parse_error(with_raw_component("irradiance", 0, 2, "-1e400")),
              R"(result: "r.json": /irradiance/0/2: number overflow parsing '-1e400')");
    const std::string nan = parse_error(with_raw_component("radiance", 4, 1, "NaN"));
    EXPECT_CONTAINS(nan, "result: \"r.json\": parse error at line ");
    EXPECT_CONTAINS(nan, "invalid literal");
    EXPECT_CONTAINS(parse_error(with_raw_component("radiance", 4, 1, "Infinity")), "parse error at line ");
}

TEST(ResultReader, MetadataMustHaveItsTypes) {
    EXPECT_EQ(parse_error(edited([](json& j) { j.erase("basis"); })), R"(result: "r.json": /basis: missing (an object))");
    EXPECT_EQ(parse_error(edited([](json& j) { j["frame"] = "canonical"; })),
              R"(result: "r.json": /frame: expected an object, got "canonical")");
    EXPECT_EQ(parse_error(edited([](json& j) { j["colorspace"] = json::array(); })),
              R"(result: "r.json": /colorspace: expected an object, got [])");
    EXPECT_EQ(parse_error(edited([](json& j) { j["generator"]["version"] = 1; })),
              R"(result: "r.json": /generator/version: expected a string, got 1)");
    EXPECT_EQ(parse_error(edited([](json& j) { j["source"]["files"][0].erase("sha256"); })),
              R"(result: "r.json": /source/files/0/sha256: missing (a string))");
    EXPECT_EQ(parse_error(edited([](json& j) { j["source"]["files"] = 3; })),
              R"(result: "r.json": /source/files: expected an array of files, got 3)");
    EXPECT_EQ(parse_error(edited([](json& j) {
                  j["lights"]["file"] = {{"sha256", 7}};
              })),
              R"(result: "r.json": /lights/file/sha256: expected a string, got 7)");
    EXPECT_EQ(parse_error(edited([](json& j) { j["options"] = nullptr; })),
              R"(result: "r.json": /options: expected an object, got null)");
}

TEST(ResultReader, SyntaxDuplicatesAndNesting) {
    const std::string text = sample_text();
    EXPECT_CONTAINS(parse_error(text.substr(0, text.size() / 2)), "result: \"r.json\": parse error at line ");
    EXPECT_CONTAINS(parse_error(""), "parse error at line 1, column 1");
    std::string dup = text;
    dup.replace(dup.find("\"order\": 2,"), 11, "\"order\": 2, \"order\": 3,");
    EXPECT_EQ(parse_error(dup), R"(result: "r.json": /basis/order: duplicate key)");
    // Keys are written as RFC 6901 reference tokens, control characters as \xNN (one line).
    EXPECT_EQ(parse_error(R"({"a/b~": 1, "a/b~": 2})"), R"(result: "r.json": /a~1b~0: duplicate key)");
    EXPECT_EQ(parse_error("{\"x\\ny\": 1, \"x\\ny\": 2}"), R"(result: "r.json": /x\x0ay: duplicate key)");

    // The root is level 1: 63 arrays inside "x" are 64 levels, accepted (unknown keys are tolerated);
    // 64 arrays are refused at the pointer of the innermost.
    const auto nested = [&](int arrays) {
        return "{\"x\": " + std::string(static_cast<std::size_t>(arrays), '[') +
               std::string(static_cast<std::size_t>(arrays), ']') + "," + text.substr(1);
    };
    EXPECT_NO_THROW(parse_result(nested(63), "r.json"));
    std::string pointer = "/x";
    for (int i = 0; i < 63; ++i) pointer += "/0";
    EXPECT_EQ(parse_error(nested(64)), "result: \"r.json\": " + pointer + ": nested more than 64 levels deep");
    EXPECT_CONTAINS(parse_error(nested(100000)), "nested more than 64 levels deep");
}

TEST(ResultReader, ByteOrderMarkAndUtf8) {
    const std::string text = sample_text();
    // A leading UTF-8 BOM is skipped: the same document.
    const ResultDocument d = parse_result("\xEF\xBB\xBF" + text, "r.json");
    EXPECT_TRUE(bit_identical(d.radiance, test::sample_bake(2).radiance));
    // Anywhere else it is not JSON; nor is a UTF-16 BOM, nor a lone byte that is not UTF-8.
    EXPECT_CONTAINS(parse_error("{\xEF\xBB\xBF" + text.substr(1)), "parse error at line 1, column 2");
    EXPECT_CONTAINS(parse_error("\xFE\xFF" + text), "parse error at line 1, column 1");
    EXPECT_CONTAINS(parse_error("\xEF\xBB" + text), "parse error at line 1");
    // Invalid UTF-8 inside a string: refused, and the message quotes the byte as \xNN.
    std::string bad = edited([](json& j) { j["generator"]["version"] = "@@"; });
    bad.replace(bad.find("@@"), 2, "0.1\xff");
    const std::string what = parse_error(bad);
    EXPECT_CONTAINS(what, "ill-formed UTF-8 byte");
    EXPECT_CONTAINS(what, "\\xff");
    // Well-formed UTF-8 is kept as is.
    const ResultDocument u = parse_result(edited([](json& j) { j["generator"]["version"] = "0.1 — ciel"; }), "r.json");
    EXPECT_EQ(u.generator_version, "0.1 — ciel");
}

TEST(ResultReader, ReadsFilesAndRefusesWhatIsNotOne) {
    test::TempDir dir;
    const std::string ok = dir.file("expected.json");
    std::ofstream(ok, std::ios::binary) << sample_text();
    const ResultDocument d = read_result(ok);
    EXPECT_EQ(d.path, ok);
    EXPECT_TRUE(bit_identical(d.radiance, test::sample_bake(2).radiance));

    EXPECT_EQ(error_of([&] { read_result(dir.path().string()); }),
              "result: " + quote(dir.path().string()) + ": is a directory, not a result file");
    const std::string missing = dir.file("missing.json");
    EXPECT_EQ(error_of([&] { read_result(missing); }), "result: " + quote(missing) + ": cannot open: No such file or directory");
    // A sparse file one byte over the limit: refused from its size, without reading 64 MiB.
    const std::string huge = dir.file("huge.json");
    std::ofstream(huge).close();
    std::filesystem::resize_file(huge, max_result_bytes + 1);
    EXPECT_EQ(error_of([&] { read_result(huge); }),
              "result: " + quote(huge) + ": 67108865 bytes; a result file may hold at most 67108864 (64 MiB)");
    // Errors in the text name the file as given.
    const std::string bad = dir.file("bad.json");
    std::ofstream(bad) << "{";
    EXPECT_CONTAINS(error_of([&] { read_result(bad); }), "result: " + quote(bad) + ": parse error at line 1, column 2");
}

// An unreadable result (permissions) is tested through the CLI, as an unprivileged user:
// Pipeline.CompareRefusesWhatIsNotAResult.

}  // namespace
}  // namespace shprobe

namespace shprobe {
namespace {

// A file's strings reach the result (here a channel name that is the lone byte 0xC9, not UTF-8):
// the result is still valid JSON, with U+FFFD for the bad byte, and reads back (nlohmann's own dump
// throws "incomplete UTF-8 string" on such a byte, which would fail the bake as an internal error).
TEST(ResultWriter, BytesThatAreNotUtf8BecomeReplacementCharacters) {
    test::TempDir tmp;
    const std::string map = (tmp.path() / "odd_channel.exr").string();
    test::WriteOptions w;
    w.channel_names = {"R", "G", "B", "\xC9"};
    test::write_image(map, test::constant_image(8, 4, 1.0f, 4), w);
    BakeOptions o;
    o.inputs = {map};
    const std::string text = to_text(bake(o));
    EXPECT_NE(text.find("\"\xEF\xBF\xBD\""), std::string::npos) << text;
    EXPECT_EQ(text.find('\xC9'), std::string::npos);
    EXPECT_NO_THROW(parse_result(text, "odd_channel.json"));
}

}  // namespace
}  // namespace shprobe
