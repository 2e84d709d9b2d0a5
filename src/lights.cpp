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
#include <numbers>
#include <sstream>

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

LightScene parse_lights(const std::string& text, const std::string& path) {
    const detail::JsonSource source{"lights", path};
    const json doc = detail::parse_strict<json>(text, source);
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
    for (std::size_t i = 0; i < lights.size(); ++i) {
        const std::string ptr = "/lights/" + std::to_string(i);
        Fields f(lights[i], ptr, source);
        Light l;
        l.index = static_cast<int>(i);
        l.source_json = lights[i].dump();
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
            if (length(minus(l.position, scene.probe_position)) == 0)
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
            fail(path, ptr + "/type", "unknown light type " + describe(json(type)) +
                                          " (known: directional, point, spot, sphere, cone, hemisphere, ambient)");
        }
        f.reject_unknown((type.find_first_of("aeiou") == 0 ? "an " : "a ") + type + " light");
        // Each number may be a finite double and their product not (color 1e300 times intensity
        // 1e300): such a light would fold infinities into the result, and JSON has none to write.
        const RGB received = received_rgb(l, scene.probe_position);
        bool finite = std::isfinite(received[0] + received[1] + received[2]);
        for (const RGB& v : project_light(l, scene.probe_position, 2).values) finite = finite && std::isfinite(v[0] + v[1] + v[2]);
        if (!finite) fail(path, ptr, "the light is too strong: what it delivers at the probe overflows a double");
        scene.lights.push_back(std::move(l));
    }
    return scene;
}

LightScene read_lights(const std::string& path, const std::function<bool()>& cancelled) {
    // The hash is of the bytes parsed, not of a second read: a pipe (`--lights <(make_lights)`, a named
    // FIFO) can be read only once.
    const std::string text = detail::read_json_text({"lights", path}, max_lights_bytes, cancelled);
    LightScene scene = parse_lights(text, path);
    Sha256 hash;
    hash.update(text.data(), text.size());
    scene.sha256 = Sha256::hex(hash.finish());
    return scene;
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

std::vector<RankedLight> rank_lights(const LightScene& scene, double c1, double c2, int keep) {
    std::vector<RankedLight> r;
    for (const Light& l : scene.lights) {
        RankedLight x;
        x.index = l.index;
        x.received = received_rgb(l, scene.probe_position);
        x.score = importance(x.received, c1, c2);
        r.push_back(x);
    }
    std::vector<std::size_t> order(r.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return r[a].score > r[b].score; });
    int kept = 0;
    for (std::size_t i = 0; i < order.size(); ++i) {
        r[order[i]].rank = static_cast<int>(i) + 1;
        if (scene.lights[order[i]].pin_keep) {
            r[order[i]].kept = true;
            ++kept;
        }
    }
    for (std::size_t i = 0; i < order.size() && kept < keep; ++i) {
        RankedLight& x = r[order[i]];
        if (x.kept || scene.lights[order[i]].pin_fold) continue;
        x.kept = true;
        ++kept;
    }
    return r;
}

FoldedLights fold_lights(const LightScene& scene, SHCoefficients base, double c1, double c2, int keep) {
    FoldedLights f;
    f.ranking = rank_lights(scene, c1, c2, keep);
    f.mean_irradiance.reserve(scene.lights.size());
    const double a0 = irradiance_factor(0), y00 = 0.5 / std::sqrt(pi);  // E_00 · Y00 is the mean irradiance
    for (const Light& l : scene.lights) {
        if (f.ranking[static_cast<std::size_t>(l.index)].kept) {
            f.mean_irradiance.push_back({0, 0, 0});
            continue;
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
    }
    for (const RGB& v : base.values)
        if (!std::isfinite(v[0] + v[1] + v[2])) throw_bad_input("lights: " + quote(scene.path) + ": the lights together overflow a double in the coefficients");
    f.coefficients = std::move(base);
    return f;
}

}  // namespace shprobe
