#include <shprobe/exports.h>

#include <shprobe/cube.h>
#include <shprobe/error.h>
#include <shprobe/version.h>

#include <nlohmann/json.hpp>

#include <charconv>
#include <limits>
#include <cmath>
#include <numbers>
#include <sstream>

namespace shprobe {

namespace {

using json = nlohmann::ordered_json;
using Coefficients9 = std::array<RGB, 9>;

constexpr double pi = std::numbers::pi;

// The constant factor of each order-2 basis function, by index: Y_i = k_i · poly_i(x, y, z) with
// poly = (1, y, z, x, xy, yz, 3z² − 1, xz, x² − y²).
std::array<double, 9> basis_constants() {
    const double k0 = std::sqrt(1 / (4 * pi)), k1 = std::sqrt(3 / (4 * pi)), k2 = std::sqrt(15 / (4 * pi)),
                 k3 = std::sqrt(5 / (16 * pi)), k4 = std::sqrt(15 / (16 * pi));
    return {k0, k1, k1, k1, k2, k2, k3, k2, k4};
}

constexpr std::array<int, 9> band_of = {0, 1, 1, 1, 2, 2, 2, 2, 2};
constexpr std::array<const char*, 9> lm_names = {"L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22"};

// A number an engine would read as an infinite float (every engine reads these as 32-bit floats).
struct BeyondFloat {
    double value;
};

// Without -0: a mirrored zero prints as 0, so outputs do not differ by the sign of nothing. Every
// number of an export passes through here, so that none is written beyond a float's range.
double tidy(double v) {
    if (!(std::abs(v) <= static_cast<double>(std::numeric_limits<float>::max()))) throw BeyondFloat{v};
    return v == 0 ? 0.0 : v;
}

// The shortest decimal that reads back to the same double, always with a '.' or an exponent so that
// shading languages read it as a floating-point literal.
std::string number(double v) {
    char buf[64];
    const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, tidy(v));
    std::string s(buf, ec == std::errc() ? end : buf);
    if (s.find_first_of(".e") == std::string::npos) s += ".0";
    return s;
}

// Comments and JSON strings carry the file name as given; control characters would break a comment.
std::string printable(const std::string& s) {
    std::string out;
    for (char c : s) out += (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) ? '?' : c;
    return out;
}

std::string colorspace_of(const ExportSource& src) { return src.colorspace.empty() ? "unspecified" : src.colorspace; }

// Checks the contract and returns L_i for i < 9.
Coefficients9 radiance_l2(ExportFormat format, const SHCoefficients& radiance) {
    if (radiance.order < 2 || radiance.values.size() < 9)
        throw_usage("export " + to_string(format) + ": needs coefficients of order 2 or more; these have order " +
                    std::to_string(radiance.order));
    Coefficients9 l{};
    static constexpr const char* channel[3] = {"red", "green", "blue"};
    for (std::size_t i = 0; i < 9; ++i)
        for (std::size_t c = 0; c < 3; ++c) {
            if (!std::isfinite(radiance.values[i][c]))
                throw_bad_input("export " + to_string(format) + ": radiance coefficient " + lm_names[i] + " (" + channel[c] +
                                ") is not finite");
            l[i][c] = radiance.values[i][c];
        }
    return l;
}

// e_i = Â_l L_i / π, the coefficients of E/π.
Coefficients9 irradiance_over_pi(const Coefficients9& l) {
    Coefficients9 e{};
    for (std::size_t i = 0; i < 9; ++i)
        for (std::size_t c = 0; c < 3; ++c) e[i][c] = irradiance_factor(band_of[i]) / pi * l[i][c];
    return e;
}

// k_i e_i: the coefficients of E/π on the unnormalised polynomials poly_i.
Coefficients9 prescaled(const Coefficients9& e) {
    const std::array<double, 9> k = basis_constants();
    Coefficients9 p{};
    for (std::size_t i = 0; i < 9; ++i)
        for (std::size_t c = 0; c < 3; ++c) p[i][c] = k[i] * e[i][c];
    return p;
}

json rgb_json(const RGB& v) { return json::array({tidy(v[0]), tidy(v[1]), tidy(v[2])}); }
json coefficients_json(const Coefficients9& c) {
    json a = json::array();
    for (const RGB& v : c) a.push_back(rgb_json(v));
    return a;
}

json source_json(const ExportSource& src) {
    return {{"result", printable(src.result_name)}, {"colorspace", printable(colorspace_of(src))}};
}

// The environment transforms, as the result's options record them (result.h).
json environment_json(const ExportSource& src) {
    json faces = json::object();
    for (std::size_t f = 0; f < 6; ++f) {
        const FaceTransform& t = src.face_transforms[f];
        if (!t.is_identity()) faces[cube_face_names[f]] = {{"rotate_cw", t.rotate_cw}, {"flip_x", t.flip_x}, {"flip_y", t.flip_y}};
    }
    return {{"yaw_degrees", tidy(src.yaw_degrees)},
            {"mirror_x", src.mirror_x},
            {"face_transforms", faces},
            {"note",
             "the environment as baked was turned by these (--yaw about +Y carrying +Z toward +X, then --mirror-x; the face "
             "transforms fix how cube faces were stored); \"frame\" is the engine's, whatever the result's --up"}};
}

// The same in words, for the exports that are comments and code.
std::string environment_text(const ExportSource& src) {
    char yaw[64];
    const auto [end, ec] = std::to_chars(yaw, yaw + sizeof yaw, tidy(src.yaw_degrees));
    std::string text = "yaw " + std::string(yaw, ec == std::errc() ? end : yaw) + " degrees, " + (src.mirror_x ? "mirrored in x" : "no mirror");
    std::string faces;
    for (std::size_t f = 0; f < 6; ++f) {
        const FaceTransform& t = src.face_transforms[f];
        if (t.is_identity()) continue;
        faces += (faces.empty() ? "" : ", ") + std::string(cube_face_names[f]);
        if (t.rotate_cw != 0) faces += " rotated " + std::to_string(t.rotate_cw) + " cw";
        if (t.flip_x || t.flip_y) faces += std::string(" flipped ") + (t.flip_x ? "x" : "") + (t.flip_y ? "y" : "");
    }
    return text + ", " + (faces.empty() ? "no face transforms" : "faces " + faces);
}

// The two lines every comment header carries: who made it, and what was turned.
std::string provenance_comment(const ExportSource& src) {
    return std::string("// Made by shprobe ") + version + ". Environment transforms applied: " + environment_text(src) + ".\n";
}

std::string dump(const json& doc) { return doc.dump(2) + "\n"; }

// ---- glsl / hlsl -------------------------------------------------------------------------------

struct PolynomialTerm {
    const char* name;
    const char* factor;  // GLSL and HLSL spell these the same
};
constexpr std::array<PolynomialTerm, 9> polynomial_terms = {{{"SHPROBE_C0", ""},
                                                             {"SHPROBE_CX", "n.x"},
                                                             {"SHPROBE_CY", "n.y"},
                                                             {"SHPROBE_CZ", "n.z"},
                                                             {"SHPROBE_CXY", "(n.x * n.y)"},
                                                             {"SHPROBE_CYZ", "(n.y * n.z)"},
                                                             {"SHPROBE_CXZ", "(n.x * n.z)"},
                                                             {"SHPROBE_CZZ", "(n.z * n.z)"},
                                                             {"SHPROBE_CXXYY", "(n.x * n.x - n.y * n.y)"}}};

// The nine monomial coefficients in the order of polynomial_terms, from k_i e_i: 3z² − 1 splits into the
// constant and the z² term.
Coefficients9 monomials(const Coefficients9& p) {
    Coefficients9 m{};
    for (std::size_t c = 0; c < 3; ++c) {
        m[0][c] = p[0][c] - p[6][c];
        m[1][c] = p[3][c];
        m[2][c] = p[1][c];
        m[3][c] = p[2][c];
        m[4][c] = p[4][c];
        m[5][c] = p[5][c];
        m[6][c] = p[7][c];
        m[7][c] = 3 * p[6][c];
        m[8][c] = p[8][c];
    }
    return m;
}

std::string shader_text(ExportFormat format, const Coefficients9& l, const ExportSource& src) {
    const bool hlsl = format == ExportFormat::hlsl;
    const std::string vec = hlsl ? "float3" : "vec3";
    const std::string qualifier = hlsl ? "static const " : "const ";
    const Coefficients9 m = monomials(prescaled(irradiance_over_pi(l)));
    std::ostringstream out;
    out << "// shprobe export (" << to_string(format) << "): order-2 spherical-harmonics irradiance as one polynomial.\n"
        << "// Source: " << printable(src.result_name)
        << " (shprobe.sh/1); colour space of the numbers: " << printable(colorspace_of(src)) << ".\n"
        << provenance_comment(src)
        << "//\n"
        << "// shprobe_irradiance_over_pi(n) returns E(n)/pi, the irradiance divided by pi: multiplied by the\n"
        << "// albedo it is the Lambertian outgoing radiance. E(n) = sum over l <= 2 of A_l L_lm Y_lm(n), with\n"
        << "// A = (pi, 2pi/3, pi/4) and L_lm the radiance coefficients (real orthonormal SH, no Condon-Shortley\n"
        << "// phase); a constant radiance of 1 gives E = pi, so the function returns 1.\n"
        << "//\n"
        << "// n must be a unit normal in shprobe's canonical frame: +Y up, +Z the centre of the lat-long map, +X\n"
        << "// to its right (a left-handed view), whatever the result's --up. Transform world normals into that\n"
        << "// frame first.\n"
        << "//\n"
        << "//   E(n)/pi = C0 + CX x + CY y + CZ z + CXY xy + CYZ yz + CXZ xz + CZZ z^2 + CXXYY (x^2 - y^2)\n"
        << "//\n"
        << "// with e_lm = A_l L_lm / pi and k = sqrt(1/4pi), sqrt(3/4pi), sqrt(15/4pi), sqrt(5/16pi), sqrt(15/16pi):\n"
        << "//   C0 = k0 e00 - k3 e20, CX = k1 e11, CY = k1 e1-1, CZ = k1 e10, CXY = k2 e2-2, CYZ = k2 e2-1,\n"
        << "//   CXZ = k2 e21, CZZ = 3 k3 e20, CXXYY = k4 e22   (valid for |n| = 1 only).\n"
        << "// Each constant is (red, green, blue).\n"
        << "\n";
    for (std::size_t i = 0; i < 9; ++i)
        out << qualifier << vec << " " << polynomial_terms[i].name << " = " << vec << "(" << number(m[i][0]) << ", "
            << number(m[i][1]) << ", " << number(m[i][2]) << ");\n";
    out << "\n"
        << vec << " shprobe_irradiance_over_pi(" << vec << " n) {\n"
        << "    return " << polynomial_terms[0].name;
    for (std::size_t i = 1; i < 9; ++i) out << "\n        + " << polynomial_terms[i].name << " * " << polynomial_terms[i].factor;
    out << ";\n}\n";
    return out.str();
}

// ---- gltf ----------------------------------------------------------------------------------------

// Babylon.js's basis (sphericalPolynomial.ts, SH3ylmBasisConstants) carries the Condon–Shortley phase:
// Y1−1, Y11, Y2−1 and Y21 are the negatives of shprobe's.
constexpr std::array<double, 9> condon_shortley_sign = {1, -1, 1, -1, 1, -1, 1, -1, 1};

std::string gltf_text(const Coefficients9& l, const ExportSource& src) {
    Coefficients9 c{};
    for (std::size_t i = 0; i < 9; ++i)
        for (std::size_t k = 0; k < 3; ++k) c[i][k] = condon_shortley_sign[i] * irradiance_factor(band_of[i]) * l[i][k];
    json extras = {
        {"generator", "shprobe"},
        {"generator_version", version},
        {"format", "shprobe.export.gltf/1"},
        {"source", source_json(src)},
        {"environment", environment_json(src)},
        {"description",
         "EXT_lights_image_based light: irradianceCoefficients are the order-2 SH irradiance coefficients E_i = A_l L_i "
         "(A = pi, 2pi/3, pi/4; not divided by pi), in the Condon-Shortley-signed real SH basis Babylon.js evaluates, "
         "index l(l+1)+m, each [r, g, b]."},
        {"reconstruction",
         "E(d) = sum_i c_i Y'_i(d), Y' = (k0, -k1 y, k1 z, -k1 x, k2 xy, -k2 yz, k3 (3z^2-1), -k2 xz, k4 (x^2-y^2)), "
         "k = sqrt(1/4pi), sqrt(3/4pi), sqrt(15/4pi), sqrt(5/16pi), sqrt(15/16pi); Babylon.js shades with E/pi times "
         "albedo."},
        {"frame",
         "d is in the extension's cube-map frame (the OpenGL cube-map table, which is shprobe's canonical frame). A glTF "
         "world normal n (right-handed, +Y up, +Z forward, -X right) is d = (-n.x, n.y, n.z), as Babylon.js's glTF loader "
         "maps glTF into its left-handed world. A light to the right of the lat-long centre arrives from glTF -X."},
        {"to_complete", "add specularImages and specularImageSize (required by EXT_lights_image_based)"}};
    json light = {{"name", "shprobe"},
                  {"intensity", 1.0},
                  {"rotation", json::array({0.0, 0.0, 0.0, 1.0})},
                  {"irradianceCoefficients", coefficients_json(c)},
                  {"extras", extras}};
    json doc = {{"extensionsUsed", json::array({"EXT_lights_image_based"})},
                {"extensions", {{"EXT_lights_image_based", {{"lights", json::array({light})}}}}}};
    return dump(doc);
}

// ---- three ---------------------------------------------------------------------------------------

std::string three_text(const Coefficients9& l, const ExportSource& src) {
    // three.js's world as it maps an equirectangular map (equirectUv: u = atan2(z, x)/2π + ½, v up) is
    // shprobe's with x and z exchanged. A function f(ω_shprobe) has, in three.js's frame, the coefficients
    // of f(z, y, x): y, yz, xz keep theirs, x ↔ z and xy ↔ yz exchange theirs, and on the sphere
    //     k3 (3x² − 1) = −½ Y20 + (√3/2) Y22,   k4 (z² − y²) = (√3/2) Y20 + ½ Y22.
    const double h = std::sqrt(3.0) / 2;
    Coefficients9 c{};
    for (std::size_t k = 0; k < 3; ++k) {
        c[0][k] = l[0][k];
        c[1][k] = l[1][k];
        c[2][k] = l[3][k];
        c[3][k] = l[2][k];
        c[4][k] = l[5][k];
        c[5][k] = l[4][k];
        c[6][k] = -0.5 * l[6][k] + h * l[8][k];
        c[7][k] = l[7][k];
        c[8][k] = h * l[6][k] + 0.5 * l[8][k];
    }
    json doc = {{"format", "shprobe.export.three/1"},
                {"generator", "shprobe"},
                {"generator_version", version},
                {"source", source_json(src)},
                {"environment", environment_json(src)},
                {"description",
                 "three.js SphericalHarmonics3 coefficients: order-2 SH RADIANCE coefficients (real orthonormal, no "
                 "Condon-Shortley phase, index l(l+1)+m: y, z, x, xy, yz, 3z^2-1, xz, x^2-y^2), each [r, g, b]."},
                {"load", "new THREE.LightProbe(new THREE.SphericalHarmonics3().fromArray(doc.coefficients.flat()))"},
                {"reconstruction",
                 "sh.getIrradianceAt(n) = E(n) = sum_i A_l c_i Y_i(n) (A = pi, 2pi/3, pi/4); three.js shades with E times "
                 "albedo/pi (BRDF_Lambert)."},
                {"frame",
                 "three.js world as it maps an equirectangular environment (EquirectangularReflectionMapping, equirectUv): "
                 "right-handed, +Y up, the lat-long centre at +X and the point to its right at +Z. n_three = (z, y, x) of "
                 "shprobe's (x, y, z). A CubeTexture of OpenGL-table faces is seen by three.js at (-x, y, z) instead "
                 "(LightProbeGenerator.fromCubeTexture): to match one, bake with a frame yaw of +90 degrees (shprobe's "
                 "yaw carries +Z toward +X)."},
                {"coefficients", coefficients_json(c)}};
    return dump(doc);
}

// ---- unity ---------------------------------------------------------------------------------------

std::string unity_text(const Coefficients9& l, const ExportSource& src) {
    const Coefficients9 p = prescaled(irradiance_over_pi(l));
    json doc = {{"format", "shprobe.export.unity/1"},
                {"generator", "shprobe"},
                {"generator_version", version},
                {"source", source_json(src)},
                {"environment", environment_json(src)},
                {"description",
                 "Unity shader constants unity_SHAr/g/b, unity_SHBr/g/b, unity_SHC as UnityCG.cginc's ShadeSH9 consumes "
                 "them. ShadeSH9(n) returns E(n)/pi (irradiance over pi; Unity multiplies it by albedo only)."},
                {"reconstruction",
                 "per channel: ShadeSH9(n) = dot(SHA, (x, y, z, 1)) + dot(SHB, (xy, yz, zz, zx)) + SHC.c (x^2 - y^2) for a "
                 "unit normal n; SHC.w is unused."},
                {"frame",
                 "Unity world as Unity samples a cube map: left-handed, +Y up, +Z forward, +X right, which is shprobe's "
                 "canonical frame unchanged. (Skybox/Panoramic puts a lat-long map's centre at +X: to match that material, bake "
                 "with a frame yaw of +90 degrees, shprobe's yaw carrying +Z toward +X.)"}};
    static constexpr const char* channel[3] = {"r", "g", "b"};
    for (std::size_t c = 0; c < 3; ++c)
        doc[std::string("unity_SHA") + channel[c]] =
            json::array({tidy(p[3][c]), tidy(p[1][c]), tidy(p[2][c]), tidy(p[0][c] - p[6][c])});
    for (std::size_t c = 0; c < 3; ++c)
        doc[std::string("unity_SHB") + channel[c]] =
            json::array({tidy(p[4][c]), tidy(p[5][c]), tidy(3 * p[6][c]), tidy(p[7][c])});
    doc["unity_SHC"] = json::array({tidy(p[8][0]), tidy(p[8][1]), tidy(p[8][2]), 1.0});
    return dump(doc);
}

// ---- filament ------------------------------------------------------------------------------------

// cmgen mirrors its cube map in x by default (CubemapUtils::mirrorCubemap: dst(N) = src(−N.x, N.y, N.z)):
// the functions odd in x change sign.
constexpr std::array<double, 9> mirror_x_sign = {1, 1, 1, -1, -1, 1, 1, -1, 1};

std::string filament_text(const Coefficients9& l, const ExportSource& src) {
    const Coefficients9 p = prescaled(irradiance_over_pi(l));
    std::ostringstream out;
    for (std::size_t i = 0; i < 9; ++i) {
        const double s = mirror_x_sign[i];
        out << "(" << number(s * p[i][0]) << ", " << number(s * p[i][1]) << ", " << number(s * p[i][2]) << "); // " << lm_names[i]
            << ", irradiance, pre-scaled base\n";
    }
    out << "// shprobe export (filament): the nine lines above in the style of cmgen --sh-shader's sh.txt.\n"
        << "// Source: " << printable(src.result_name)
        << " (shprobe.sh/1); colour space of the numbers: " << printable(colorspace_of(src)) << ".\n"
        << provenance_comment(src)
        << "// Filament's shader evaluates E(n)/pi, the irradiance over pi (times albedo: Lambertian radiance):\n"
        << "//   E/pi = sh0 + sh1 y + sh2 z + sh3 x + sh4 yx + sh5 yz + sh6 (3z^2 - 1) + sh7 zx + sh8 (x^2 - y^2)\n"
        << "// with sh_i = k_i A_l L_i / pi, A = (pi, 2pi/3, pi/4), k_0 = sqrt(1/4pi), k_1..3 = sqrt(3/4pi),\n"
        << "// k_4,5,7 = sqrt(15/4pi), k_6 = sqrt(5/16pi), k_8 = sqrt(15/16pi), L the radiance coefficients (real\n"
        << "// orthonormal SH; cmgen's computeIrradianceSH3Bands uses the unsigned polynomials above).\n"
        << "// Frame: cmgen's default, mirrored cube map: n = (-x, y, z) of shprobe's canonical frame (whatever the\n"
        << "// result's --up), so sh3, sh4 and sh7 are negated; for cmgen --no-mirror assets negate them back.\n";
    return out.str();
}

// ---- rh-matrix -----------------------------------------------------------------------------------

std::string rh_matrix_text(const Coefficients9& l, const ExportSource& src) {
    const std::array<double, 9> k = basis_constants();
    const double a0 = irradiance_factor(0), a1 = irradiance_factor(1), a2 = irradiance_factor(2);
    const double c1 = a2 * k[8], c2 = a1 * k[1] / 2, c3 = 3 * a2 * k[6], c4 = a0 * k[0], c5 = a2 * k[6];
    json matrices = json::object();
    static constexpr const char* channel[3] = {"r", "g", "b"};
    for (std::size_t c = 0; c < 3; ++c) {
        const double L00 = l[0][c], L1m1 = l[1][c], L10 = l[2][c], L11 = l[3][c], L2m2 = l[4][c], L2m1 = l[5][c], L20 = l[6][c],
                     L21 = l[7][c], L22 = l[8][c];
        const double m[4][4] = {{c1 * L22, c1 * L2m2, c1 * L21, c2 * L11},
                                {c1 * L2m2, -c1 * L22, c1 * L2m1, c2 * L1m1},
                                {c1 * L21, c1 * L2m1, c3 * L20, c2 * L10},
                                {c2 * L11, c2 * L1m1, c2 * L10, c4 * L00 - c5 * L20}};
        json rows = json::array();
        for (const auto& row : m) rows.push_back(json::array({tidy(row[0]), tidy(row[1]), tidy(row[2]), tidy(row[3])}));
        matrices[channel[c]] = rows;
    }
    json doc = {{"format", "shprobe.export.rh-matrix/1"},
                {"generator", "shprobe"},
                {"generator_version", version},
                {"source", source_json(src)},
                {"environment", environment_json(src)},
                {"description",
                 "Ramamoorthi & Hanrahan 2001, eq. 12: per channel a symmetric 4x4 matrix M with E(n) = n^T M n, "
                 "n = (x, y, z, 1) for a unit normal; E is the irradiance (a constant radiance of 1 gives pi)."},
                {"reconstruction",
                 "M = [[c1 L22, c1 L2-2, c1 L21, c2 L11], [c1 L2-2, -c1 L22, c1 L2-1, c2 L1-1], [c1 L21, c1 L2-1, c3 L20, "
                 "c2 L10], [c2 L11, c2 L1-1, c2 L10, c4 L00 - c5 L20]] with L the radiance coefficients."},
                {"constants",
                 {{"c1", c1},
                  {"c2", c2},
                  {"c3", c3},
                  {"c4", c4},
                  {"c5", c5},
                  {"definition",
                   "c1 = (pi/4) sqrt(15/16pi), c2 = (pi/3) sqrt(3/4pi), c3 = (3pi/4) sqrt(5/16pi), c4 = pi sqrt(1/4pi), "
                   "c5 = (pi/4) sqrt(5/16pi)"}}},
                {"frame",
                 "shprobe's canonical frame, which is prefilter.c's: +Y up, +Z the centre of the lat-long map, +X to its "
                 "right (a left-handed view), whatever the result's --up"},
                {"matrices", matrices}};
    return dump(doc);
}

// The text of an export of l (every number through tidy()).
std::string export_numbers(ExportFormat format, const Coefficients9& l, const ExportSource& source) {
    switch (format) {
        case ExportFormat::glsl:
        case ExportFormat::hlsl:
            return shader_text(format, l, source);
        case ExportFormat::gltf:
            return gltf_text(l, source);
        case ExportFormat::three:
            return three_text(l, source);
        case ExportFormat::unity:
            return unity_text(l, source);
        case ExportFormat::filament:
            return filament_text(l, source);
        case ExportFormat::rh_matrix:
            return rh_matrix_text(l, source);
    }
    throw Error(ExitCode::internal, "export: unknown format");
}

}  // namespace

std::optional<ExportFormat> parse_export_format(std::string_view name) {
    for (ExportFormat f : all_export_formats)
        if (name == to_string(f)) return f;
    return std::nullopt;
}

std::string to_string(ExportFormat format) {
    switch (format) {
        case ExportFormat::glsl:
            return "glsl";
        case ExportFormat::hlsl:
            return "hlsl";
        case ExportFormat::gltf:
            return "gltf";
        case ExportFormat::three:
            return "three";
        case ExportFormat::unity:
            return "unity";
        case ExportFormat::filament:
            return "filament";
        case ExportFormat::rh_matrix:
            return "rh-matrix";
    }
    return "unknown";
}

std::string default_export_suffix(ExportFormat format) {
    switch (format) {
        case ExportFormat::glsl:
            return ".glsl";
        case ExportFormat::hlsl:
            return ".hlsl";
        case ExportFormat::gltf:
            return ".gltf.json";
        case ExportFormat::three:
            return ".three.json";
        case ExportFormat::unity:
            return ".unity.json";
        case ExportFormat::filament:
            return ".filament.txt";
        case ExportFormat::rh_matrix:
            return ".rh.json";
    }
    return ".txt";
}

std::string export_text(ExportFormat format, const SHCoefficients& radiance, const ExportSource& source) {
    const Coefficients9 l = radiance_l2(format, radiance);
    try {
        return export_numbers(format, l, source);
    } catch (const BeyondFloat& b) {
        char buf[64];
        const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, b.value);
        throw_output_failed("export " + to_string(format) + ": " + std::string(buf, ec == std::errc() ? end : buf) +
                            " is beyond a float's range (3.4028235e+38" +
                            "), the engine's type for these numbers; the export cannot be written");
    }
}

}  // namespace shprobe
