#include <shprobe/compare.h>

#include <shprobe/error.h>
#include <shprobe/options.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>

namespace shprobe {

namespace {

using json = nlohmann::ordered_json;

constexpr const char* channel_names[] = {"r", "g", "b"};
constexpr double y00 = 0.28209479177387814;  // 1 / (2√π)
// Directions whose expected irradiance is below this fraction of the mean are toleranced as if they
// were at it (see compare.h).
constexpr double irradiance_floor = 1e-3;

std::string value_text(const json& parent, const std::string& key) {
    return parent.is_object() && parent.contains(key) ? parent.at(key).dump() : "(absent)";
}

// |d| relative to a non-negative scale: 0 for no difference, +∞ against a zero scale.
double relative_to(double abs_difference, double scale) {
    if (abs_difference == 0) return 0;
    if (scale > 0) return abs_difference / scale;
    return std::numeric_limits<double>::infinity();
}

// Keeps the maximum; a NaN, once seen, stays (it must not hide behind a number).
void keep_max(double& m, double v) {
    if (!std::isnan(m) && !(v <= m)) m = v;
}

std::string format(const char* fmt, double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, fmt, v);
    return buf;
}
std::string exact(double v) { return format("%.17g", v); }
std::string brief(double v) { return format("%.3e", v); }

class MetadataComparer {
public:
    MetadataComparer(Comparison& out, const std::set<std::string>& ignore) : out_(out), ignore_(ignore) {}

    void values(const std::string& group, const std::string& field, bool equal, std::string expected, std::string actual) {
        if (equal) return;
        out_.metadata.push_back({field, std::move(expected), std::move(actual), ignore_.count(group) > 0});
    }
    // parent.key in both documents, compared as JSON values (an absent key differs from any value).
    void key(const std::string& group, const std::string& prefix, const json& e, const json& a, const std::string& key) {
        const bool he = e.is_object() && e.contains(key), ha = a.is_object() && a.contains(key);
        const bool equal = he == ha && (!he || e.at(key) == a.at(key));
        values(group, prefix + "." + key, equal, value_text(e, key), value_text(a, key));
    }

private:
    Comparison& out_;
    const std::set<std::string>& ignore_;
};

// The first `n` entries of an array (the whole value when it is not an array).
json leading(const json& v, std::size_t n) {
    if (!v.is_array()) return v;
    json out = json::array();
    for (std::size_t i = 0; i < std::min(n, v.size()); ++i) out.push_back(v[i]);
    return out;
}

// The ringing window (see compare.h, group "window").
void compare_window(const ResultDocument& e, const ResultDocument& a, Comparison& out, MetadataComparer& m) {
    const std::string en = e.window ? e.window->name : "none", an = a.window ? a.window->name : "none";
    m.values("window", "window.name", en == an, json(en).dump(), json(an).dump());
    if (en != an || !e.window) return;
    const ResultWindow& ew = *e.window;
    const ResultWindow& aw = *a.window;
    if (en == "sloan") {
        if (ew.parameter != aw.parameter)
            out.notes.push_back("window sloan: lambda differs (chosen from the map): expected " + shortest(ew.parameter) + ", actual " +
                                shortest(aw.parameter));
        return;
    }
    m.values("window", "window.parameter", ew.parameter == aw.parameter, json(ew.parameter).dump(), json(aw.parameter).dump());
    const std::size_t n = static_cast<std::size_t>(out.compared_order) + 1;
    const json fe = leading(json(ew.factors), n), fa = leading(json(aw.factors), n);
    m.values("window", "window.factors", fe == fa, fe.dump(), fa.dump());
}

void compare_metadata(const ResultDocument& e, const ResultDocument& a, Comparison& out) {
    MetadataComparer m(out, out.options.ignore);
    m.values("order", "order", e.order == a.order, std::to_string(e.order), std::to_string(a.order));
    for (const char* k :
         {"type", "normalization", "condon_shortley_phase", "ordering", "radiance_definition", "irradiance_definition"})
        m.key("basis", "basis", e.basis, a.basis, k);
    {
        const std::string k = "irradiance_factors";
        const bool he = e.basis.is_object() && e.basis.contains(k), ha = a.basis.is_object() && a.basis.contains(k);
        const std::size_t n = static_cast<std::size_t>(out.compared_order) + 1;
        const json fe = he ? leading(e.basis.at(k), n) : json(), fa = ha ? leading(a.basis.at(k), n) : json();
        m.values("basis", "basis." + k, he == ha && fe == fa, he ? fe.dump() : "(absent)", ha ? fa.dump() : "(absent)");
    }
    for (const char* k : {"yaw_degrees", "mirror_x", "up", "matrix"}) m.key("frame", "frame", e.frame, a.frame, k);
    m.key("colorspace", "colorspace", e.colorspace, a.colorspace, "name");
    compare_window(e, a, out, m);
}

void add_notes(const ResultDocument& e, const ResultDocument& a, Comparison& out) {
    if (e.order != a.order)
        out.notes.push_back("orders differ (expected " + std::to_string(e.order) + ", actual " + std::to_string(a.order) +
                            "): coefficients compared for l <= " + std::to_string(out.compared_order) + " only");
    if (e.generator_version != a.generator_version)
        out.notes.push_back("generator version differs: expected " + quote(e.generator_version) + ", actual " +
                            quote(a.generator_version));
    if (e.source_files.size() != a.source_files.size())
        out.notes.push_back("source files differ: expected " + std::to_string(e.source_files.size()) + " file(s), actual " +
                            std::to_string(a.source_files.size()));
    for (std::size_t i = 0; i < std::min(e.source_files.size(), a.source_files.size()); ++i) {
        const auto& [ep, eh] = e.source_files[i];
        const auto& [ap, ah] = a.source_files[i];
        const std::string which = "source file " + std::to_string(i);
        if (ep != ap) out.notes.push_back(which + ": path differs: expected " + quote(ep) + ", actual " + quote(ap));
        if (eh != ah)
            out.notes.push_back(which + " (" + quote(ap) + "): content differs: sha256 expected " + eh + ", actual " + ah);
    }
    if (e.lights_sha256 != a.lights_sha256)
        out.notes.push_back("lights file differs: sha256 expected " + e.lights_sha256.value_or("(none)") + ", actual " +
                            a.lights_sha256.value_or("(none)"));
}

void check_document(const ResultDocument& d, int order, const char* role) {
    const std::size_t n = static_cast<std::size_t>(coefficient_count(order));
    if (d.radiance.values.size() < n || d.irradiance.values.size() < n)
        throw Error(ExitCode::internal, std::string("compare: the ") + role + " document " + quote(d.path) +
                                            " holds fewer coefficients than its order " + std::to_string(d.order) + " needs");
}

void compare_coefficients(const ResultDocument& e, const ResultDocument& a, Comparison& out) {
    const CompareOptions& o = out.options;
    const int n = coefficient_count(out.compared_order);
    for (int i = 0; i < n; ++i) {
        const int l = static_cast<int>(std::sqrt(static_cast<double>(i)));
        for (std::size_t c = 0; c < 3; ++c) {
            const double ev = e.radiance.values[static_cast<std::size_t>(i)][c];
            const double av = a.radiance.values[static_cast<std::size_t>(i)][c];
            const double scale = std::abs(e.radiance.values[0][c]);
            const double tolerance = o.abs + o.rel * scale;
            const double d = av - ev;
            ++out.compared_values;
            keep_max(out.max_abs_difference, std::abs(d));
            keep_max(out.max_rel_difference, relative_to(std::abs(d), scale));
            if (std::abs(d) <= tolerance) continue;
            ++out.failed_values;
            out.coefficients.push_back({i, l, i - l * (l + 1), static_cast<int>(c), ev, av, d, tolerance});
        }
    }
}

// The power of two 2^k that brings a channel's largest irradiance coefficient (of both documents) down
// to where E(n) = Σ E_i Y_i(n) cannot overflow: a result may hold any finite number, and near the top
// of the double range E(n) would overflow to ±inf, inf − inf = NaN, and a document fail against itself.
// Scaling both reconstructions by 2^−k is exact (it changes no rounding, short of underflowing
// coefficients 2^1000 times smaller than the largest), and the test is homogeneous:
//     |Δ| ≤ abs + rel · max(|E|, f)   ⇔   |Δ 2^−k| ≤ abs 2^−k + rel · max(|E 2^−k|, f 2^−k),
// so the verdict is that of exact arithmetic; reported values are scaled back (and may show ±inf).
// k = 0 (nothing changes) unless a coefficient exceeds 2^900: never for a bake of 32-bit texels.
int overflow_guard_exponent(const ResultDocument& e, const ResultDocument& a, std::size_t n, std::size_t c) {
    double largest = 0;
    for (std::size_t i = 0; i < n; ++i)
        largest = std::max({largest, std::abs(e.irradiance.values[i][c]), std::abs(a.irradiance.values[i][c])});
    // |Y_lm| < 2.5 for l ≤ 32 and at most 33² terms: a sum of terms ≤ 2^−12 stays below 2^0.
    return largest > 0x1p900 ? std::ilogb(largest) + 13 : 0;
}

void compare_irradiance(const ResultDocument& e, const ResultDocument& a, Comparison& out) {
    const CompareOptions& o = out.options;
    const int order = out.compared_order;
    const std::size_t n = static_cast<std::size_t>(coefficient_count(order));
    const std::vector<Vec3> dirs = comparison_directions();
    std::array<int, 3> k{};
    std::array<double, 3> floor{}, abs{};
    for (std::size_t c = 0; c < 3; ++c) {
        k[c] = overflow_guard_exponent(e, a, n, c);
        floor[c] = irradiance_floor * std::abs(std::ldexp(e.irradiance.values[0][c], -k[c]) * y00);
        abs[c] = std::ldexp(o.abs, -k[c]);
    }
    std::vector<double> y(n);
    std::vector<DirectionDifference> failing;
    for (std::size_t d = 0; d < dirs.size(); ++d) {
        eval_basis(order, dirs[d], y.data());
        for (std::size_t c = 0; c < 3; ++c) {
            double ev = 0, av = 0;
            for (std::size_t i = 0; i < n; ++i) {
                ev += std::ldexp(e.irradiance.values[i][c], -k[c]) * y[i];
                av += std::ldexp(a.irradiance.values[i][c], -k[c]) * y[i];
            }
            const double diff = av - ev;
            const double scale = std::max(std::abs(ev), floor[c]);
            const double tolerance = abs[c] + o.rel * scale;
            const double relative = relative_to(std::abs(diff), scale);
            ++out.compared_values;
            keep_max(out.max_abs_difference, std::ldexp(std::abs(diff), k[c]));
            keep_max(out.max_rel_difference, relative);
            if (std::abs(diff) <= tolerance) continue;
            ++out.failed_values;
            failing.push_back({static_cast<int>(d), dirs[d], static_cast<int>(c), std::ldexp(ev, k[c]), std::ldexp(av, k[c]),
                               std::ldexp(diff, k[c]), std::ldexp(tolerance, k[c]), relative});
        }
    }
    const auto key = [](const DirectionDifference& x) {
        return std::isnan(x.relative) ? std::numeric_limits<double>::infinity() : x.relative;
    };
    const std::size_t rows = std::min(failing.size(), max_direction_rows);
    std::partial_sort(failing.begin(), failing.begin() + static_cast<std::ptrdiff_t>(rows), failing.end(),
                      [&](const DirectionDifference& p, const DirectionDifference& q) {
                          if (key(p) != key(q)) return key(p) > key(q);
                          if (p.index != q.index) return p.index < q.index;
                          return p.channel < q.channel;
                      });
    failing.resize(rows);
    out.directions = std::move(failing);
}


}  // namespace

std::string to_string(CompareMetric m) { return m == CompareMetric::irradiance ? "irradiance" : "coefficients"; }

std::vector<Vec3> comparison_directions() { return fibonacci_directions(comparison_direction_count); }

Comparison compare(const ResultDocument& expected, const ResultDocument& actual, const CompareOptions& options) {
    for (const std::string& f : options.ignore)
        if (std::find_if(std::begin(compare_ignorable), std::end(compare_ignorable), [&](const char* k) { return f == k; }) ==
            std::end(compare_ignorable))
            throw_usage(std::string(flag(Option::ignore)) + ": unknown field " + quote(f) + " (fields: order, frame, colorspace, basis, window)");
    check_tolerance(options.abs, Option::abs);
    check_tolerance(options.rel, Option::rel);

    Comparison out;
    out.options = options;
    out.expected_path = expected.path;
    out.actual_path = actual.path;
    out.compared_order = std::min(expected.order, actual.order);
    check_document(expected, out.compared_order, "expected");
    check_document(actual, out.compared_order, "actual");
    compare_metadata(expected, actual, out);
    add_notes(expected, actual, out);
    if (options.metric == CompareMetric::coefficients)
        compare_coefficients(expected, actual, out);
    else
        compare_irradiance(expected, actual, out);
    out.match = out.failed_values == 0 &&
                std::none_of(out.metadata.begin(), out.metadata.end(), [](const MetadataDifference& m) { return !m.ignored; });
    return out;
}

std::string to_table(const Comparison& c) {
    std::string out;
    const auto line = [&](const std::string& s) { out += s + "\n"; };
    char buf[512];
    if (!c.metadata.empty()) {
        std::size_t width = 0;
        for (const MetadataDifference& m : c.metadata) width = std::max(width, m.field.size());
        line("metadata differences:");
        for (const MetadataDifference& m : c.metadata)
            line("  " + m.field + std::string(width - m.field.size(), ' ') + "  expected " + m.expected + "  actual " + m.actual +
                 (m.ignored ? "  (ignored)" : ""));
    }
    const std::string tolerance = "abs " + shortest(c.options.abs) + ", rel " + shortest(c.options.rel);
    if (!c.coefficients.empty()) {
        line("radiance coefficients outside |actual - expected| <= abs + rel * |expected L00| (" + tolerance + "):");
        std::snprintf(buf, sizeof buf, "  %5s %3s %4s %7s %24s %24s %11s %11s", "index", "l", "m", "channel", "expected",
                      "actual", "difference", "tolerance");
        line(buf);
        for (const CoefficientDifference& d : c.coefficients) {
            std::snprintf(buf, sizeof buf, "  %5d %3d %4d %7s %24s %24s %11s %11s", d.index, d.l, d.m, channel_names[d.channel],
                          exact(d.expected).c_str(), exact(d.actual).c_str(), brief(d.difference).c_str(),
                          brief(d.tolerance).c_str());
            line(buf);
        }
    }
    if (!c.directions.empty()) {
        line("irradiance outside |E_actual - E_expected| <= abs + rel * max(|E_expected|, 1e-3 * mean) (" + tolerance +
             "), worst " + std::to_string(c.directions.size()) + " of " + std::to_string(c.failed_values) + ":");
        std::snprintf(buf, sizeof buf, "  %4s %-30s %7s %24s %24s %11s %11s %11s", "n", "direction", "channel", "expected",
                      "actual", "difference", "tolerance", "relative");
        line(buf);
        for (const DirectionDifference& d : c.directions) {
            char dir[64];
            std::snprintf(dir, sizeof dir, "(%+.6f, %+.6f, %+.6f)", d.direction.x, d.direction.y, d.direction.z);
            std::snprintf(buf, sizeof buf, "  %4d %-30s %7s %24s %24s %11s %11s %11s", d.index, dir, channel_names[d.channel],
                          exact(d.expected).c_str(), exact(d.actual).c_str(), brief(d.difference).c_str(),
                          brief(d.tolerance).c_str(), brief(d.relative).c_str());
            line(buf);
        }
    }
    for (const std::string& n : c.notes) line("note: " + n);

    std::size_t failing_metadata = 0, ignored_metadata = 0;
    for (const MetadataDifference& m : c.metadata) (m.ignored ? ignored_metadata : failing_metadata) += 1;
    const std::string what = c.options.metric == CompareMetric::coefficients
                                 ? "radiance coefficients"
                                 : "irradiance at " + std::to_string(comparison_direction_count) + " directions";
    const auto count = [](std::size_t n, const std::string& noun) {
        return std::to_string(n) + " " + noun + (n == 1 ? "" : "s");
    };
    std::string summary = c.match ? "MATCH: " + std::to_string(c.compared_values) + " values within tolerance"
                                  : "MISMATCH: " + std::to_string(c.failed_values) + " of " + std::to_string(c.compared_values) +
                                        " values outside tolerance";
    if (!c.match && failing_metadata) summary += "; " + count(failing_metadata, "metadata difference");
    if (ignored_metadata) summary += "; " + count(ignored_metadata, "metadata difference") + " ignored";
    summary += " (" + what + ", l <= " + std::to_string(c.compared_order) + ", " + tolerance + "); max |difference| " +
               brief(c.max_abs_difference) + ", max relative " + brief(c.max_rel_difference);
    line(summary);
    return out;
}

json to_json(const Comparison& c) {
    json j;
    j["format"] = compare_format;
    j["match"] = c.match;
    j["metric"] = to_string(c.options.metric);
    j["tolerance"] = {{"abs", c.options.abs}, {"rel", c.options.rel}};
    j["ignore"] = json::array();
    for (const std::string& s : c.options.ignore) j["ignore"].push_back(s);
    j["expected"] = {{"path", c.expected_path}};
    j["actual"] = {{"path", c.actual_path}};
    j["compared_order"] = c.compared_order;
    j["compared_values"] = c.compared_values;
    j["failed_values"] = c.failed_values;
    j["max_abs_difference"] = c.max_abs_difference;
    j["max_rel_difference"] = c.max_rel_difference;
    json metadata = json::array();
    for (const MetadataDifference& m : c.metadata)
        metadata.push_back({{"field", m.field}, {"expected", m.expected}, {"actual", m.actual}, {"ignored", m.ignored}});
    j["metadata"] = metadata;
    json coefficients = json::array();
    for (const CoefficientDifference& d : c.coefficients)
        coefficients.push_back({{"index", d.index},
                                {"l", d.l},
                                {"m", d.m},
                                {"channel", channel_names[d.channel]},
                                {"expected", d.expected},
                                {"actual", d.actual},
                                {"difference", d.difference},
                                {"tolerance", d.tolerance}});
    j["coefficients"] = coefficients;
    json directions = json::array();
    for (const DirectionDifference& d : c.directions)
        directions.push_back({{"index", d.index},
                              {"direction", {d.direction.x, d.direction.y, d.direction.z}},
                              {"channel", channel_names[d.channel]},
                              {"expected", d.expected},
                              {"actual", d.actual},
                              {"difference", d.difference},
                              {"tolerance", d.tolerance},
                              {"relative", d.relative}});
    j["directions"] = directions;
    j["notes"] = c.notes;
    return j;
}

std::ostream& operator<<(std::ostream& os, const Comparison& c) { return os << to_table(c); }

}  // namespace shprobe
