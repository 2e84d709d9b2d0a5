#include <shprobe/lights.h>

#include <shprobe/error.h>
#include <shprobe/sha256.h>

#include "json_strict.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <numbers>
#include <sstream>
#include <string_view>

namespace shprobe {

namespace {

using json = nlohmann::json;
constexpr double pi = std::numbers::pi;

[[noreturn]] void fail(const std::string& path, const std::string& pointer, const std::string& what) {
    detail::JsonSource{"lights", path}.fail(pointer, what);
}

using detail::describe;
using detail::number_text;
using Fields = detail::Fields<json>;

double distance_falloff(const Light& l, double d) {
    if (l.attenuation) {
        const auto& a = *l.attenuation;
        return 1.0 / (a[0] + a[1] * d + a[2] * d * d);
    }
    double w = 1.0;
    if (l.range) {
        const double r = d / *l.range;
        w = std::clamp(1 - r * r * r * r, 0.0, 1.0);
        w *= w;
    }
    return w / (d * d);
}

double spot_falloff(const Light& l, const Vec3& toward_probe) {
    const double cd = l.direction.x * toward_probe.x + l.direction.y * toward_probe.y + l.direction.z * toward_probe.z;
    const double scale = 1.0 / std::max(0.001, std::cos(l.inner_cone_angle) - std::cos(l.outer_cone_angle));
    const double offset = -std::cos(l.outer_cone_angle) * scale;
    const double a = std::clamp(cd * scale + offset, 0.0, 1.0);
    return a * a;
}

RGB scaled(const RGB& c, double k) { return {c[0] * k, c[1] * k, c[2] * k}; }

// A zonal radiance g(ω·a) given by its Legendre integrals λ_l / 2π = ∫ g P_l, per channel.
SHCoefficients zonal(const Vec3& axis, const std::vector<RGB>& legendre_integrals, int order) {
    SHCoefficients out(order);
    const std::vector<double> y = eval_basis(order, axis);
    for (int l = 0; l <= order; ++l)
        for (int m = -l; m <= l; ++m)
            for (int c = 0; c < 3; ++c)
                out.at(l, m)[static_cast<std::size_t>(c)] = 2 * pi * legendre_integrals[static_cast<std::size_t>(l)][static_cast<std::size_t>(c)] *
                                                             y[static_cast<std::size_t>(sh_index(l, m))];
    return out;
}

Vec3 minus(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
double length(const Vec3& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }

// Cap half-angle and whether the probe is inside, for a sphere light.
std::pair<double, bool> sphere_cap(const Light& l, const Vec3& probe) {
    const double d = length(minus(l.position, probe));
    if (d <= l.radius) return {pi, true};
    return {std::asin(l.radius / d), false};
}

}  // namespace

std::string to_string(LightType t) {
    switch (t) {
        case LightType::directional: return "directional";
        case LightType::point: return "point";
        case LightType::spot: return "spot";
        case LightType::sphere: return "sphere";
        case LightType::cone: return "cone";
        case LightType::hemisphere: return "hemisphere";
        case LightType::ambient: return "ambient";
    }
    return "directional";
}

std::vector<double> cap_legendre_integrals(double alpha, int order) {
    std::vector<double> out(static_cast<std::size_t>(order + 1));
    const double one_minus_c = 2 * std::sin(alpha / 2) * std::sin(alpha / 2);  // 1 − cos α, without cancellation
    const GaussLegendre gl = gauss_legendre(order / 2 + 1);
    for (std::size_t i = 0; i < gl.nodes.size(); ++i) {
        const double t = 1 - one_minus_c * (1 - gl.nodes[i]) / 2;
        const double w = gl.weights[i] * one_minus_c / 2;
        double p0 = 1, p1 = t;
        out[0] += w;
        if (order >= 1) out[1] += w * t;
        for (int l = 2; l <= order; ++l) {
            const double p2 = ((2.0 * l - 1) * t * p1 - (l - 1.0) * p0) / l;
            p0 = p1;
            p1 = p2;
            out[static_cast<std::size_t>(l)] += w * p2;
        }
    }
    return out;
}

namespace {

// Every key some light type reads. A light's other keys are kept as names only, their values never
// built: they are refused all the same, after the fields its type reads (Fields::reject_unknown).
bool light_field(const std::string& key) {
    static constexpr std::array<std::string_view, 19> fields = {"angle",     "color", "constant",         "direction",        "fold",     "ground_color", "inner_cone_angle",
                                                                "intensity", "keep",  "linear",           "name",             "outer_cone_angle", "position",
                                                                "quadratic", "radius", "range",           "sky_color",        "type",     "up"};
    return std::binary_search(fields.begin(), fields.end(), std::string_view(key));
}

// One light object (lights[i]), checked, as a Light. `validating`: also refuse a light too strong
// for a double (parse_lights; a later pass reads what was checked).
Light read_light(const json& object, std::size_t i, const Vec3& probe_position, const detail::JsonSource& source, bool validating) {
    const std::string& path = source.path;
    const std::string ptr = "/lights/" + std::to_string(i);
    Fields f(object, ptr, source);
    Light l;
    l.index = static_cast<int>(i);
    const std::string type = f.string("type");
    l.name = f.string("name", std::string());
    l.pin_keep = f.boolean("keep");
    l.pin_fold = f.boolean("fold");
    if (l.pin_keep && l.pin_fold) fail(path, ptr + "/fold", "a light cannot be pinned both keep and fold");
    auto falloff = [&] {
        if (f.has("range") && (f.has("constant") || f.has("linear") || f.has("quadratic")))
            fail(path, ptr + "/range", "give either range (glTF) or constant/linear/quadratic (attenuation), not both");
        if (f.has("range")) l.range = f.number("range", std::nullopt, 0, true);
        if (f.has("constant") || f.has("linear") || f.has("quadratic")) {
            const double c = f.number("constant", 0.0, 0), li = f.number("linear", 0.0, 0), q = f.number("quadratic", 0.0, 0);
            if (c == 0 && li == 0 && q == 0) fail(path, ptr + "/constant", "constant, linear and quadratic cannot all be 0");
            l.attenuation = std::array<double, 3>{c, li, q};
        }
    };
    if (type == "directional") {
        l.type = LightType::directional;
        l.direction = f.direction("direction");
        l.color = f.colour("color", {1, 1, 1});
        l.intensity = f.number("intensity", 1.0, 0);
    } else if (type == "point" || type == "spot") {
        l.type = type == "point" ? LightType::point : LightType::spot;
        const auto p = f.triple("position");
        l.position = {p[0], p[1], p[2]};
        l.color = f.colour("color", {1, 1, 1});
        l.intensity = f.number("intensity", 1.0, 0);
        falloff();
        if (l.type == LightType::spot) {
            l.direction = f.direction("direction", Vec3{0, 0, -1});
            l.inner_cone_angle = f.number("inner_cone_angle", 0.0, 0);
            l.outer_cone_angle = f.number("outer_cone_angle", pi / 4, 0, true);
            if (l.outer_cone_angle > pi / 2) fail(path, ptr + "/outer_cone_angle", "expected at most pi/2 (glTF)");
            if (l.inner_cone_angle >= l.outer_cone_angle)
                fail(path, ptr + "/inner_cone_angle", "must be smaller than outer_cone_angle (" + number_text(l.outer_cone_angle) + ")");
        }
        if (length(minus(l.position, probe_position)) == 0)
            fail(path, ptr + "/position", "a " + type + " light at the probe's own position has no direction");
    } else if (type == "sphere") {
        l.type = LightType::sphere;
        const auto p = f.triple("position");
        l.position = {p[0], p[1], p[2]};
        l.radius = f.number("radius", std::nullopt, 0, true);
        l.color = f.colour("color", {1, 1, 1});
        l.intensity = f.number("intensity", 1.0, 0);
        if (f.has("range")) l.range = f.number("range", std::nullopt, 0, true);
    } else if (type == "cone") {
        l.type = LightType::cone;
        l.direction = f.direction("direction");
        l.angle = f.number("angle", std::nullopt, 0, true);
        if (l.angle > pi) fail(path, ptr + "/angle", "expected a half-angle of at most pi");
        l.color = f.colour("color", {1, 1, 1});
        l.intensity = f.number("intensity", 1.0, 0);
    } else if (type == "hemisphere") {
        l.type = LightType::hemisphere;
        l.up = f.direction("up", Vec3{0, 1, 0});
        l.sky_color = f.colour("sky_color", {1, 1, 1});
        l.ground_color = f.colour("ground_color", {0, 0, 0});
        l.intensity = f.number("intensity", 1.0, 0);
    } else if (type == "ambient") {
        l.type = LightType::ambient;
        l.color = f.colour("color", {1, 1, 1});
        l.intensity = f.number("intensity", 1.0, 0);
    } else {
        fail(path, ptr + "/type", "unknown light type " + describe(json(type)) + " (known: directional, point, spot, sphere, cone, hemisphere, ambient)");
    }
    f.reject_unknown((type.find_first_of("aeiou") == 0 ? "an " : "a ") + type + " light");
    if (!validating) return l;
    // Each number may be a finite double and their product not (color 1e300 times intensity
    // 1e300): such a light would fold infinities into the result, and JSON has none to write.
    const RGB received = received_rgb(l, probe_position);
    bool finite = std::isfinite(received[0] + received[1] + received[2]);
    for (const RGB& v : project_light(l, probe_position, 2).values) finite = finite && std::isfinite(v[0] + v[1] + v[2]);
    if (!finite) fail(path, ptr, "the light is too strong: what it delivers at the probe overflows a double");
    return l;
}

// Every light of a checked scene in file order, with its JSON object (the keys of a valid light are
// all built, so the object is the light as given): one parse of the text, each light dropped once
// visited.
void read_lights_in_order(const LightScene& scene, const std::function<void(const Light&, const json&)>& visit, bool validating = false) {
    const detail::JsonSource source{"lights", scene.path};
    detail::JsonPlan<json> plan;
    plan.decide = [](const detail::JsonPath& p) -> detail::JsonRead {
        const bool in_lights = p.size() >= 1 && p.key_is(0, "lights");
        if (p.size() == 0) return {detail::JsonTake::filter};
        if (p.size() == 1) return {in_lights ? detail::JsonTake::filter : detail::JsonTake::skip};
        if (p.size() == 2) return {detail::JsonTake::filter, p.is_index(1)};
        return {p.is_index(2) || light_field(p.key(2)) ? detail::JsonTake::build : detail::JsonTake::name_only};
    };
    plan.element = [&](std::size_t i, const json& object) { visit(read_light(object, i, scene.probe_position, source, validating), object); };
    detail::parse_strict<json>(scene.text, source, plan);
}

}  // namespace

LightScene parse_lights(std::string text, const std::string& path) {
    const detail::JsonSource source{"lights", path};
    // First the document's structure and its top level, the lights counted but not built; then each
    // light checked in file order (read_lights_in_order), which needs probe_position wherever it is.
    std::size_t count = 0;
    detail::JsonPlan<json> plan;
    plan.decide = [](const detail::JsonPath& p) -> detail::JsonRead {
        if (p.size() == 0) return {detail::JsonTake::filter};
        if (p.size() == 1) {
            if (p.is_index(0) || p.key_is(0, "format") || p.key_is(0, "probe_position")) return {detail::JsonTake::build};
            return {p.key_is(0, "lights") ? detail::JsonTake::filter : detail::JsonTake::name_only};
        }
        // Inside "lights": the lights of an array are counted, an object (not an array of lights) is built for its message.
        if (p.is_index(1)) return {detail::JsonTake::skip, true};
        return {detail::JsonTake::build};
    };
    plan.element = [&](std::size_t, const json&) { ++count; };
    const json doc = detail::parse_strict<json>(text, source, plan);
    Fields top(doc, "", source);
    LightScene scene;
    scene.path = path;
    const std::string format = top.string("format");
    if (format != lights_format) fail(path, "/format", "expected \"" + std::string(lights_format) + "\", got " + describe(json(format)));
    const auto probe = top.triple("probe_position", std::array<double, 3>{0, 0, 0});
    scene.probe_position = {probe[0], probe[1], probe[2]};
    if (!top.has("lights")) fail(path, "/lights", "missing (an array of lights)");
    const json& lights = top.at("lights");
    if (!lights.is_array()) fail(path, "/lights", "expected an array of lights, got " + describe(lights));
    top.reject_unknown("a shprobe.lights/1 document (known: format, probe_position, lights)");
    scene.count = count;
    scene.text = std::move(text);
    scene.at_probe.reserve(count);
    read_lights_in_order(
        scene,
        [&](const Light& l, const json&) {
            scene.at_probe.push_back(light_at_probe(l, scene.probe_position));
            if (!l.name.empty()) scene.names.emplace_back(l.index, l.name);
        },
        true);
    return scene;
}

LightScene read_lights(const std::string& path, const std::function<bool()>& cancelled) {
    // The hash is of the bytes parsed, not of a second read: a pipe (`--lights <(make_lights)`, a named
    // FIFO) can be read only once.
    std::string text = detail::read_json_text({"lights", path}, max_lights_bytes, cancelled);
    Sha256 hash;
    hash.update(text.data(), text.size());
    const std::string sha256 = Sha256::hex(hash.finish());
    LightScene scene = parse_lights(std::move(text), path);
    scene.sha256 = sha256;
    return scene;
}

void for_each_light(const LightScene& scene, const std::function<void(const Light&)>& visit) {
    read_lights_in_order(scene, [&](const Light& l, const json&) { visit(l); });
}

std::vector<Light> all_lights(const LightScene& scene) {
    std::vector<Light> out;
    out.reserve(scene.count);
    for_each_light(scene, [&](const Light& l) { out.push_back(l); });
    return out;
}

RGB received_rgb(const Light& l, const Vec3& probe) {
    switch (l.type) {
        case LightType::directional:
        case LightType::cone: return scaled(l.color, l.intensity);
        case LightType::point:
        case LightType::spot: {
            const Vec3 to_light = minus(l.position, probe);
            const double d = length(to_light);
            double k = l.intensity * distance_falloff(l, d);
            if (l.type == LightType::spot) k *= spot_falloff(l, {-to_light.x / d, -to_light.y / d, -to_light.z / d});
            return scaled(l.color, k);
        }
        case LightType::sphere: {
            const double d = length(minus(l.position, probe));
            const double radiance = l.intensity / (pi * l.radius * l.radius);
            double window = 1;
            if (l.range) {
                const double r = d / *l.range;
                window = std::clamp(1 - r * r * r * r, 0.0, 1.0);
                window *= window;
            }
            return scaled(l.color, window * (d <= l.radius ? pi * radiance : l.intensity / (d * d)));
        }
        case LightType::hemisphere: return scaled(l.sky_color, pi * l.intensity);
        case LightType::ambient: return scaled(l.color, pi * l.intensity);
    }
    return {0, 0, 0};
}

double importance(const RGB& r, double c1, double c2) {
    const double chroma = std::max({std::abs(r[0] - r[1]), std::abs(r[1] - r[2]), std::abs(r[0] - r[2])});
    return c1 * chroma + c2 * (r[0] + r[1] + r[2]);
}

SHCoefficients project_light(const Light& l, const Vec3& probe, int order) {
    std::vector<RGB> lambda(static_cast<std::size_t>(order + 1), RGB{0, 0, 0});
    Vec3 axis{0, 0, 1};
    auto delta = [&](const Vec3& a, const RGB& e) {
        // ∫ δ(t − 1) P_l(t) dt over the sphere's zonal measure: L_lm = E Y_lm(a) ⇔ 2π λ_l = E.
        axis = a;
        for (RGB& v : lambda) v = scaled(e, 1 / (2 * pi));
    };
    auto cap = [&](const Vec3& a, double alpha, const RGB& radiance) {
        axis = a;
        const std::vector<double> c = cap_legendre_integrals(alpha, order);
        for (int i = 0; i <= order; ++i) lambda[static_cast<std::size_t>(i)] = scaled(radiance, c[static_cast<std::size_t>(i)]);
    };
    switch (l.type) {
        case LightType::directional: delta({-l.direction.x, -l.direction.y, -l.direction.z}, received_rgb(l, probe)); break;
        case LightType::point:
        case LightType::spot: delta(normalized(minus(l.position, probe)), received_rgb(l, probe)); break;
        case LightType::sphere: {
            const auto [alpha, inside] = sphere_cap(l, probe);
            const Vec3 to = minus(l.position, probe);
            double window = 1;
            if (l.range) {
                const double r = length(to) / *l.range;
                window = std::clamp(1 - r * r * r * r, 0.0, 1.0);
                window *= window;
            }
            const RGB radiance = scaled(l.color, window * l.intensity / (pi * l.radius * l.radius));
            cap(inside ? Vec3{0, 0, 1} : normalized(to), alpha, radiance);
            break;
        }
        case LightType::cone: {
            const double s = std::sin(std::min(l.angle, pi / 2));
            cap({-l.direction.x, -l.direction.y, -l.direction.z}, l.angle, scaled(l.color, l.intensity / (pi * s * s)));
            break;
        }
        case LightType::hemisphere: {
            axis = l.up;
            const std::vector<double> half = cap_legendre_integrals(pi / 2, order);  // ∫_0^1 P_l
            for (int i = 0; i <= order; ++i) {
                const double sign = i % 2 == 0 ? 1.0 : -1.0;
                for (int c = 0; c < 3; ++c)
                    lambda[static_cast<std::size_t>(i)][static_cast<std::size_t>(c)] =
                        l.intensity * (l.sky_color[static_cast<std::size_t>(c)] + sign * l.ground_color[static_cast<std::size_t>(c)]) *
                        half[static_cast<std::size_t>(i)];
            }
            break;
        }
        case LightType::ambient: cap({0, 0, 1}, pi, scaled(l.color, l.intensity)); break;
    }
    return zonal(axis, lambda, order);
}

LightAtProbe light_at_probe(const Light& light, const Vec3& probe) { return {received_rgb(light, probe), light.type, light.pin_keep, light.pin_fold}; }

RankedLight score_light(const LightAtProbe& at, int index, double c1, double c2) {
    RankedLight x;
    x.index = index;
    x.received = at.received;
    x.score = importance(at.received, c1, c2);
    x.type = at.type;
    x.pin_keep = at.pin_keep;
    x.pin_fold = at.pin_fold;
    return x;
}

void select_lights(std::vector<RankedLight>& r, int keep) {
    std::vector<std::size_t> order(r.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return r[a].score > r[b].score; });
    int kept = 0;
    for (std::size_t i = 0; i < order.size(); ++i) {
        RankedLight& x = r[order[i]];
        x.rank = static_cast<int>(i) + 1;
        x.kept = x.pin_keep;
        if (x.kept) ++kept;
    }
    for (std::size_t i = 0; i < order.size() && kept < keep; ++i) {
        RankedLight& x = r[order[i]];
        if (x.kept || x.pin_fold) continue;
        x.kept = true;
        ++kept;
    }
}

std::vector<RankedLight> rank_lights(const LightScene& scene, double c1, double c2, int keep) {
    std::vector<RankedLight> r;
    r.reserve(scene.at_probe.size());
    for (std::size_t i = 0; i < scene.at_probe.size(); ++i) r.push_back(score_light(scene.at_probe[i], static_cast<int>(i), c1, c2));
    select_lights(r, keep);
    return r;
}

FoldedLights fold_lights(const LightScene& scene, SHCoefficients base, double c1, double c2, int keep) {
    FoldedLights f;
    f.ranking = rank_lights(scene, c1, c2, keep);
    f.mean_irradiance.reserve(scene.count);
    const double a0 = irradiance_factor(0), y00 = 0.5 / std::sqrt(pi);  // E_00 · Y00 is the mean irradiance
    read_lights_in_order(scene, [&](const Light& l, const json& object) {
        if (f.ranking[static_cast<std::size_t>(l.index)].kept) {
            f.mean_irradiance.push_back({0, 0, 0});
            f.kept_json.emplace_back(l.index, object.dump());
            return;
        }
        const SHCoefficients c = project_light(l, scene.probe_position, base.order);
        // Finite fields can still overflow (an intensity near 1e308, a point light 1e-200 away): a
        // result with a non-finite coefficient would be written as null and never read back.
        for (const RGB& v : c.values)
            if (!std::isfinite(v[0] + v[1] + v[2]))
                throw_bad_input("lights: " + quote(scene.path) + ": /lights/" + std::to_string(l.index) +
                                ": the SH coefficients (radiance, or irradiance = A_l * radiance) overflow a double; an intensity or "
                                "colour is too large, or a light too close to the probe");
        for (std::size_t i = 0; i < c.values.size(); ++i)
            for (std::size_t ch = 0; ch < 3; ++ch) base.values[i][ch] += c.values[i][ch];
        f.mean_irradiance.push_back({a0 * c.values[0][0] * y00, a0 * c.values[0][1] * y00, a0 * c.values[0][2] * y00});
    });
    for (const RGB& v : base.values)
        if (!std::isfinite(v[0] + v[1] + v[2])) throw_bad_input("lights: " + quote(scene.path) + ": the lights together overflow a double in the coefficients");
    f.coefficients = std::move(base);
    return f;
}

}  // namespace shprobe
