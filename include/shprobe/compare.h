// shprobe — comparing two results (`shprobe compare`, CI): does `actual` still match `expected`?
//
// Metadata. These fields are compared exactly (as JSON values: 90 and 90.0 are equal), reported by
// dotted name, and make the comparison fail unless `CompareOptions::ignore` holds the group name:
//     group "order"       order                        (basis.order)
//     group "basis"       basis.type, basis.normalization, basis.condon_shortley_phase, basis.ordering,
//                         basis.radiance_definition, basis.irradiance_definition, and
//                         basis.irradiance_factors over the common orders (l ≤ min order)
//     group "frame"       frame.yaw_degrees, frame.mirror_x, frame.up, frame.matrix
//     group "colorspace"  colorspace.name
//     group "window"      window.name (an absent window is "none"), and for hann, lanczos and gauss
//                         window.parameter (the option's value) and window.factors over the common
//                         orders. A sloan window's lambda is chosen from the map, so like a content
//                         hash it is reported as a note when it differs, not as a metadata difference.
// A field absent from one document differs from any value (it is shown as "(absent)").
// Generator versions, source file paths and content hashes (sha256) and the lights file hash are
// reported as notes only: a re-bake of an edited map is exactly what compare is for.
//
// Orders. Coefficients are compared over the common orders, l ≤ min(expected, actual) =
// `compared_order`; when the orders differ a note says so. Unless "order" is ignored the order
// difference itself fails the comparison.
//
// Metric `coefficients` (the default): radiance coefficients, index by index and channel by channel:
//     pass  ⇔  |actual − expected| ≤ abs + rel · |expected L00 of that channel|.
// Scaling by L00 (√(4π) × the mean radiance) keeps one `rel` meaningful for every coefficient, including
// the many that are near zero. The scale is the expected document's, so compare(a, b) and compare(b, a)
// may differ: `expected` is the reference. Every failing (index, l, m, channel) is listed, in index then channel
// order. The relative difference reported is |actual − expected| / |expected L00|.
//
// Metric `irradiance`: what a renderer shades with. E(n) = Σ_i E_i Y_i(n) is reconstructed from the
// irradiance coefficients of both documents (l ≤ compared_order) at every direction n of
// comparison_directions(); per channel,
//     pass  ⇔  |E_actual(n) − E_expected(n)| ≤ abs + rel · max(|E_expected(n)|, 1e-3 · Ē)
// with Ē = |E00 · Y00| the expected mean irradiance of the channel over the sphere. The floor: where the
// expected irradiance passes near zero (a dark hemisphere, or the ringing of a truncated bright light),
// |E(n)| → 0 would make a relative test demand agreement to the last bit; below 0.1 % of the mean the
// tolerance stays that of a direction at 0.1 % of the mean. The worst failing (direction, channel)
// pairs are listed, at most `max_direction_rows`, by relative difference (largest first; ties in
// direction then channel order); `failed_values` counts all of them. The sampled set is a check, not a
// bound: between samples the difference may be slightly larger.
//
// Both metrics: a NaN anywhere fails. max_abs_difference and max_rel_difference summarise everything
// measured (pass or fail); a relative difference against a zero scale is 0 for a zero difference and
// +∞ otherwise (written null in JSON).
//
// `match` = no metadata difference outside `ignore`, and no failing value.
#pragma once

#include <shprobe/directions.h>
#include <shprobe/result_reader.h>
#include <shprobe/sh.h>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <iosfwd>
#include <set>
#include <string>
#include <vector>

namespace shprobe {

inline constexpr const char* compare_format = "shprobe.compare/1";

enum class CompareMetric { coefficients, irradiance };
std::string to_string(CompareMetric m);

// The groups `ignore` accepts.
inline constexpr const char* compare_ignorable[] = {"order", "frame", "colorspace", "basis", "window"};

// The most failing directions a Comparison lists (the count of all of them is kept).
inline constexpr std::size_t max_direction_rows = 20;

// The number of directions in comparison_directions().
inline constexpr int comparison_direction_count = measurement_direction_count;

struct CompareOptions {
    CompareMetric metric = CompareMetric::coefficients;
    double abs = 0;                // ≥ 0, finite
    double rel = 1e-9;             // ≥ 0, finite
    std::set<std::string> ignore;  // of compare_ignorable
};

struct MetadataDifference {
    std::string field;             // "order", "frame.yaw_degrees", …
    std::string expected, actual;  // compact JSON, or "(absent)"
    bool ignored = false;
};

struct CoefficientDifference {
    int index = 0, l = 0, m = 0, channel = 0;                        // index = l(l+1)+m; channel 0, 1, 2 = r, g, b
    double expected = 0, actual = 0, difference = 0, tolerance = 0;  // difference = actual − expected
};

struct DirectionDifference {
    int index = 0;  // in comparison_directions()
    Vec3 direction;
    int channel = 0;
    double expected = 0, actual = 0;  // E(n)
    double difference = 0;            // actual − expected
    double tolerance = 0;
    double relative = 0;  // |difference| / max(|expected|, 1e-3 · Ē)
};

struct Comparison {
    bool match = true;
    CompareOptions options;  // as used
    std::string expected_path, actual_path;
    std::vector<MetadataDifference> metadata;         // every difference, ignored or not
    std::vector<CoefficientDifference> coefficients;  // metric coefficients: every failing value
    std::vector<DirectionDifference> directions;      // metric irradiance: the worst failing values
    std::size_t compared_values = 0;                  // (index or direction) × channel pairs measured
    std::size_t failed_values = 0;                    // of them, outside the tolerance
    double max_abs_difference = 0, max_rel_difference = 0;
    int compared_order = 0;
    std::vector<std::string> notes;  // non-failing observations: orders, generator versions, source hashes
};

// Throws Error(usage) for an unknown `ignore` name or a negative or non-finite tolerance, naming the
// option (options.h):
//     --ignore: unknown field "colour" (fields: order, frame, colorspace, basis, window)
//     --rel: expected a finite number >= 0, got -1e-09
// and Error(internal) for a document built in memory whose arrays are shorter than its order needs.
Comparison compare(const ResultDocument& expected, const ResultDocument& actual, const CompareOptions& options);

// Human-readable, for stdout: metadata differences, then the failing coefficients (index, l, m,
// channel, expected, actual, difference, tolerance) or directions, then notes, then one summary line
// starting "MATCH" or "MISMATCH". Expected and actual values are printed with %.17g (they read back
// exactly); differences and tolerances with %.3e.
std::string to_table(const Comparison& c);

// {"format": "shprobe.compare/1", "match", "metric", "tolerance": {"abs", "rel"}, "ignore", "expected",
//  "actual", "compared_order", "compared_values", "failed_values", "max_abs_difference",
//  "max_rel_difference", "metadata", "coefficients", "directions", "notes"}; keys in this order, so the
// same comparison gives the same bytes. Channels are written "r", "g", "b".
nlohmann::ordered_json to_json(const Comparison& c);

// The fixed directions of the irradiance metric: fibonacci_directions(comparison_direction_count)
// (directions.h, where the lattice and the choice of 4096 points are explained), the same lattice the
// ringing diagnostic (minimum_irradiance) scans and the reconstruction error is measured on.
std::vector<Vec3> comparison_directions();

std::ostream& operator<<(std::ostream& os, const Comparison& c);

}  // namespace shprobe
