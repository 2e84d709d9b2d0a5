// shprobe — analytical lights (`shprobe.lights/1`), projected in closed form and ranked.
//
// Every light is a radiance distribution L(ω) seen from the probe position, expressed on the SH basis
// exactly: all types are zonal about an axis a, so by the Funk–Hecke theorem
//     L_lm = 2π (∫_{−1}^{1} g(t) P_l(t) dt) · Y_lm(a)     for L(ω) = g(ω·a),
// with the Legendre integrals in closed form (delta, cap, step, constant).
//
// Types, fields and units (colours are linear RGB in the bake's colour space; `intensity` scales them;
// a light travels along `direction`, from the light into the scene, so it arrives from −direction):
//   directional  direction, color, intensity: the irradiance on a surface facing it (lux or W/m²).
//                L = E δ(ω − a), a = −direction: L_lm = E Y_lm(a).
//   point        position, color, intensity (candela, as glTF), and either range (glTF's window
//                (clamp(1 − (d/range)⁴, 0, 1))²; absent = none) or the seed's constant/linear/quadratic
//                (E = I / (constant + linear d + quadratic d²)); without them, E = I/d².
//                A delta toward the light.
//   spot         point's fields plus direction (where the spot points), inner_cone_angle and
//                outer_cone_angle (radians, glTF: 0 ≤ inner < outer ≤ π/2, defaults 0 and π/4): the
//                smooth glTF angular falloff at the probe.
//   sphere       position, radius, color, intensity (candela): a sphere of uniform radiance
//                L = I/(πR²); from outside it is a cap of half-angle asin(R/d) whose irradiance facing
//                it is exactly I/d² (like a point light of that intensity); from inside, a constant L.
//                Optional range (the glTF window, on d).
//   cone         direction, angle (half-angle, radians, 0 < angle ≤ π), color, intensity: uniform
//                radiance over a cone of directions around −direction whose irradiance on a surface
//                facing it is `intensity` when angle ≤ π/2 (L = E/(π sin² angle)); for wider cones
//                L = intensity/π. Shrinking it tends to the directional light of the same irradiance.
//   hemisphere   up, sky_color, ground_color, intensity: radiance sky above the plane ⊥ up, ground below.
//   ambient      color, intensity: constant radiance.
// Every light may carry "name" (a string, kept in the result) and "keep": true or "fold": true.
//
// Importance (the seed's): from the RGB a light delivers at the probe (the irradiance on a surface
// facing it: E for delta and cone lights, I/d² for spheres (π L inside), π·sky for hemispheres,
// π·color for ambient, all times intensity and attenuation),
//     C = max(|R−G|, |G−B|, |R−B|),  I = R + G + B,  score = c1·C + c2·I  (c1 = 0.7, c2 = 0.3).
#pragma once

#include <shprobe/sh.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace shprobe {

inline constexpr const char* lights_format = "shprobe.lights/1";

enum class LightType { directional, point, spot, sphere, cone, hemisphere, ambient };
std::string to_string(LightType t);

struct Light {
    LightType type = LightType::directional;
    std::string name;
    Vec3 direction{0, -1, 0};  // directional, spot, cone: where the light travels
    Vec3 position{};           // point, spot, sphere
    Vec3 up{0, 1, 0};          // hemisphere
    RGB color{1, 1, 1};
    RGB sky_color{1, 1, 1}, ground_color{0, 0, 0};
    double intensity = 1;
    double radius = 0;          // sphere
    double angle = 0;           // cone half-angle
    std::optional<double> range;
    std::optional<std::array<double, 3>> attenuation;  // constant, linear, quadratic
    double inner_cone_angle = 0, outer_cone_angle = 0.7853981633974483;
    bool pin_keep = false, pin_fold = false;
    int index = 0;              // position in the file
};

// What the ranking needs of a light at one probe position: 32 bytes.
struct LightAtProbe {
    RGB received{};  // received_rgb
    LightType type = LightType::directional;
    bool pin_keep = false, pin_fold = false;  // the light's "keep" and "fold"
};

// A checked shprobe.lights/1 document whose lights stay in its text: every pass over them
// (for_each_light) reads them from it again, in file order, one at a time. So a scene takes the memory
// of its text and of what is kept of each light (at_probe, 32 bytes; names), whatever the number of
// lights — a Light value is about 300 bytes, its JSON about 60 — and a pass costs one parse of the
// text (about a second for 64 MiB).
struct LightScene {
    std::string path;
    std::string sha256;  // of `text` (read_lights; empty from parse_lights)
    Vec3 probe_position{};
    std::size_t count = 0;  // lights in the file
    std::string text;       // the document as read
    // Per light in file order, at probe_position, as the lights were checked: ranking them there
    // takes no pass over the text.
    std::vector<LightAtProbe> at_probe;
    std::vector<std::pair<int, std::string>> names;  // (index, name) of the named lights, in file order
};

// Parses and checks a shprobe.lights/1 document. Throws Error(bad_input) naming the file and the JSON
// pointer (`/lights/3/intensity`) or line and column, with what was expected. Unknown keys, unknown
// types, duplicate keys, wrong types, non-finite numbers, zero-length vectors, negative intensities or
// radii, inner ≥ outer cone angles and point/spot lights at the probe's own position are errors.
// The structure is bounded as for every JSON input (nesting, values held at once: man/shprobe.1,
// LIMITS); an unknown key's value is read, never built. Errors come in the document's order of
// checks: syntax and structure anywhere, then format, probe_position, lights and the top level's
// unknown keys, then each light in file order.
LightScene parse_lights(std::string text, const std::string& path);
// The largest lights file read_lights reads (a wrong path to a huge file is refused, not slurped).
inline constexpr std::uintmax_t max_lights_bytes = std::uintmax_t{64} << 20;
// `cancelled`, when given, is asked while a FIFO is waited on (true: Error(interrupted)).
LightScene read_lights(const std::string& path, const std::function<bool()>& cancelled = nullptr);

// Every light of the scene, in file order, read from its text again (one parse of it per call).
void for_each_light(const LightScene& scene, const std::function<void(const Light&)>& visit);
// All of them at once, for small scenes (about 300 bytes a light).
std::vector<Light> all_lights(const LightScene& scene);

// What the light delivers at the probe (for ranking): RGB irradiance on a surface facing it.
RGB received_rgb(const Light& light, const Vec3& probe);
double importance(const RGB& received, double c1, double c2);

// The light's radiance coefficients, to `order`, in the canonical frame.
SHCoefficients project_light(const Light& light, const Vec3& probe, int order);

// A light's place in the selection at one probe position: what the ranking needs of it, and the
// outcome. 48 bytes, so that a million lights (or a light list per probe) rank without their Light
// values.
struct RankedLight {
    int index = 0;  // in the file
    int rank = 0;   // 1 = most important (select_lights)
    double score = 0;
    RGB received{};
    LightType type = LightType::directional;
    bool pin_keep = false, pin_fold = false;  // the light's "keep" and "fold"
    bool kept = false;                        // (select_lights)
};

LightAtProbe light_at_probe(const Light& light, const Vec3& probe);
// Light `index` seen as `at` describes it: its score (rank and kept are select_lights').
RankedLight score_light(const LightAtProbe& at, int index, double c1, double c2);
// Ranks lights (in file order) by score (ties: file order), then keeps the lights pinned with "keep"
// and, up to `keep` kept in all, the highest-ranked lights not pinned with "fold".
void select_lights(std::vector<RankedLight>& lights, int keep);
// score_light for every light of the scene at its probe_position (from at_probe), then select_lights.
std::vector<RankedLight> rank_lights(const LightScene& scene, double c1, double c2, int keep);

// The lights of a scene folded into SH coefficients: ranked (rank_lights), then every light not kept
// projected to base.order and added to `base`, light by light in file order (so the bits do not
// depend on anything but the scene and base): one pass over the text. The cost is
// O(lights · (order + 1)²) once, at bake time; what is stored is (order + 1)² coefficients whatever the
// number of lights, and what the result lists of each light (72 bytes a light, and the kept lights'
// JSON). Throws Error(bad_input) naming the file and /lights/N when a light's
// coefficients overflow a double, or the file when the lights together do.
struct FoldedLights {
    SHCoefficients coefficients;       // base + the folded lights
    std::vector<RankedLight> ranking;  // in file order
    std::vector<RGB> mean_irradiance;  // per light in file order: its folded contribution to the mean irradiance (0 when kept)
    std::vector<std::pair<int, std::string>> kept_json;  // (index, object) of the kept lights, in file order: compact, keys sorted
};
FoldedLights fold_lights(const LightScene& scene, SHCoefficients base, double c1, double c2, int keep);

// ∫_{cos α}^{1} P_l(t) dt for l = 0 … order, without cancellation for tiny caps (Gauss–Legendre on
// the cap, exact for the polynomial P_l, with 1 − cos α = 2 sin²(α/2)).
std::vector<double> cap_legendre_integrals(double alpha, int order);

}  // namespace shprobe
