#include <shprobe/colour.h>

#include <shprobe/error.h>
#include <shprobe/options.h>
#include <shprobe/sha256.h>

#include <OpenColorIO/OpenColorIO.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace OCIO = OCIO_NAMESPACE;

namespace shprobe {

struct ColourConfig::Impl {
    OCIO::ConstConfigRcPtr config;
    std::string path, sha256;
};

namespace detail {
struct ColourConfigAccess {
    static const OCIO::ConstConfigRcPtr& ocio(const ColourConfig& c) { return c.impl_->config; }
};
}  // namespace detail

namespace {

using M3 = std::array<double, 9>;  // row-major

M3 multiply(const M3& a, const M3& b) {
    M3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) r[static_cast<std::size_t>(3 * i + j)] += a[static_cast<std::size_t>(3 * i + k)] * b[static_cast<std::size_t>(3 * k + j)];
    return r;
}

M3 inverse(const M3& m) {
    const double a = m[0], b = m[1], c = m[2], d = m[3], e = m[4], f = m[5], g = m[6], h = m[7], i = m[8];
    const double A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
    const double det = a * A + b * B + c * C;
    return {A / det, -(b * i - c * h) / det, (b * f - c * e) / det, B / det, (a * i - c * g) / det, -(a * f - c * d) / det,
            C / det, -(a * h - b * g) / det, (a * e - b * d) / det};
}

std::array<double, 3> apply3(const M3& m, const std::array<double, 3>& v) {
    return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2], m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

std::array<double, 3> xyz_of(double x, double y) { return {x / y, 1.0, (1.0 - x - y) / y}; }

// RGB → CIE XYZ from the primaries and white (x, y of r, g, b, w): the columns are the primaries'
// XYZ, scaled so that RGB (1, 1, 1) is the white with Y = 1 (SMPTE RP 177).
M3 rgb_to_xyz(const std::array<double, 8>& p) {
    const auto r = xyz_of(p[0], p[1]), g = xyz_of(p[2], p[3]), b = xyz_of(p[4], p[5]), w = xyz_of(p[6], p[7]);
    const M3 columns{r[0], g[0], b[0], r[1], g[1], b[1], r[2], g[2], b[2]};
    const auto s = apply3(inverse(columns), w);
    return {r[0] * s[0], g[0] * s[1], b[0] * s[2], r[1] * s[0], g[1] * s[1], b[1] * s[2], r[2] * s[0], g[2] * s[1], b[2] * s[2]};
}

// Bradford chromatic adaptation of XYZ from white (x, y) `from` to `to` (Lam 1985, as OCIO uses it).
M3 bradford(double from_x, double from_y, double to_x, double to_y) {
    const M3 m{0.8951, 0.2664, -0.1614, -0.7502, 1.7135, 0.0367, 0.0389, -0.0685, 1.0296};
    const auto s = apply3(m, xyz_of(from_x, from_y)), d = apply3(m, xyz_of(to_x, to_y));
    const M3 scale{d[0] / s[0], 0, 0, 0, d[1] / s[1], 0, 0, 0, d[2] / s[2]};
    return multiply(inverse(m), multiply(scale, m));
}

constexpr std::array<double, 8> rec709_primaries{0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290};
constexpr std::array<double, 8> rec2020_primaries{0.708, 0.292, 0.170, 0.797, 0.131, 0.046, 0.3127, 0.3290};
constexpr std::array<double, 8> p3d65_primaries{0.680, 0.320, 0.265, 0.690, 0.150, 0.060, 0.3127, 0.3290};
constexpr std::array<double, 8> ap0_primaries{0.7347, 0.2653, 0.0, 1.0, 0.0001, -0.0770, 0.32168, 0.33767};
constexpr std::array<double, 8> ap1_primaries{0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767};

// RGB with these primaries → CIE XYZ with a D65 white (Bradford from the primaries' white).
M3 rgb_to_xyz_d65(const std::array<double, 8>& p) { return multiply(bradford(p[6], p[7], 0.3127, 0.3290), rgb_to_xyz(p)); }

OCIO::MatrixTransformRcPtr matrix_transform(const M3& m) {
    const double m44[16] = {m[0], m[1], m[2], 0, m[3], m[4], m[5], 0, m[6], m[7], m[8], 0, 0, 0, 0, 1};
    OCIO::MatrixTransformRcPtr t = OCIO::MatrixTransform::Create();
    t->setMatrix(m44);
    return t;
}

OCIO::BuiltinTransformRcPtr builtin(const char* style, OCIO::TransformDirection dir = OCIO::TRANSFORM_DIR_FORWARD) {
    OCIO::BuiltinTransformRcPtr t = OCIO::BuiltinTransform::Create();
    t->setStyle(style);
    t->setDirection(dir);
    return t;
}

OCIO::ExponentWithLinearTransformRcPtr srgb_curve(OCIO::TransformDirection dir) {
    OCIO::ExponentWithLinearTransformRcPtr t = OCIO::ExponentWithLinearTransform::Create();
    const double gamma[4] = {2.4, 2.4, 2.4, 1.0}, offset[4] = {0.055, 0.055, 0.055, 0.0};
    t->setGamma(gamma);
    t->setOffset(offset);
    t->setDirection(dir);
    return t;
}

// ACES2065-1 → linear RGB with D65-white primaries p: AP0 → XYZ D65 (OCIO's Bradford builtin) → RGB.
OCIO::GroupTransformRcPtr from_ap0_to_d65_rgb(const std::array<double, 8>& p) {
    OCIO::GroupTransformRcPtr g = OCIO::GroupTransform::Create();
    g->appendTransform(builtin("UTILITY - ACES-AP0_to_CIE-XYZ-D65_BFD"));
    g->appendTransform(matrix_transform(inverse(rgb_to_xyz(p))));
    return g;
}

OCIO::ColorSpaceRcPtr scene_space(const char* name, std::initializer_list<const char*> aliases, const char* family, const char* description) {
    OCIO::ColorSpaceRcPtr cs = OCIO::ColorSpace::Create(OCIO::REFERENCE_SPACE_SCENE);
    cs->setName(name);
    for (const char* a : aliases) cs->addAlias(a);
    cs->setFamily(family);
    cs->setDescription(description);
    return cs;
}

OCIO::ConstConfigRcPtr make_builtin_config() {
    OCIO::ConfigRcPtr c = OCIO::Config::Create();
    c->setMajorVersion(2);
    c->setMinorVersion(1);
    c->setName("shprobe-builtin");
    c->setDescription(builtin_config_name);

    c->addColorSpace(scene_space("ACES2065-1", {"aces2065_1", "ACES - ACES2065-1", "lin_ap0"}, "ACES", "The reference: ACES AP0 primaries, linear"));

    auto acescg = scene_space("ACEScg", {"ACES - ACEScg", "lin_ap1"}, "ACES", "ACES AP1 primaries, linear");
    acescg->setTransform(builtin("ACEScg_to_ACES2065-1"), OCIO::COLORSPACE_DIR_TO_REFERENCE);
    c->addColorSpace(acescg);

    // Linear Rec.709 through OCIO's own AP1 → Rec.709 builtin, so that ACEScg ↔ Rec.709 is exactly it.
    auto rec709 = scene_space("Linear Rec.709 (sRGB)", {"lin_rec709_srgb", "Utility - Linear - Rec.709", "lin_rec709", "lin_srgb", "Utility - Linear - sRGB"},
                              "Utility", "Linear Rec.709 primaries, D65 white");
    {
        OCIO::GroupTransformRcPtr g = OCIO::GroupTransform::Create();
        g->appendTransform(builtin("ACEScg_to_ACES2065-1", OCIO::TRANSFORM_DIR_INVERSE));
        g->appendTransform(builtin("UTILITY - ACES-AP1_to_LINEAR-REC709_BFD"));
        rec709->setTransform(g, OCIO::COLORSPACE_DIR_FROM_REFERENCE);
    }
    c->addColorSpace(rec709);

    auto rec2020 = scene_space("Linear Rec.2020", {"lin_rec2020", "Utility - Linear - Rec.2020"}, "Utility", "Linear Rec.2020 primaries, D65 white");
    rec2020->setTransform(from_ap0_to_d65_rgb(rec2020_primaries), OCIO::COLORSPACE_DIR_FROM_REFERENCE);
    c->addColorSpace(rec2020);

    auto p3 = scene_space("Linear P3-D65", {"lin_p3d65", "Utility - Linear - P3-D65"}, "Utility", "Linear P3 primaries, D65 white");
    p3->setTransform(from_ap0_to_d65_rgb(p3d65_primaries), OCIO::COLORSPACE_DIR_FROM_REFERENCE);
    c->addColorSpace(p3);

    auto srgb = scene_space("sRGB - Texture", {"srgb_tx", "Utility - sRGB - Texture", "srgb_texture", "Input - Generic - sRGB - Texture"}, "Utility",
                            "Rec.709 primaries, D65 white, the sRGB curve (gamma 2.4, offset 0.055)");
    {
        auto to_ref = OCIO::ColorSpaceTransform::Create();
        to_ref->setSrc("Linear Rec.709 (sRGB)");
        to_ref->setDst("ACES2065-1");
        OCIO::GroupTransformRcPtr g = OCIO::GroupTransform::Create();
        g->appendTransform(srgb_curve(OCIO::TRANSFORM_DIR_FORWARD));
        g->appendTransform(to_ref);
        srgb->setTransform(g, OCIO::COLORSPACE_DIR_TO_REFERENCE);
    }
    c->addColorSpace(srgb);

    auto raw = scene_space("Raw", {"Utility - Raw"}, "Utility", "Data: never converted");
    raw->setIsData(true);
    c->addColorSpace(raw);

    OCIO::ColorSpaceRcPtr display = OCIO::ColorSpace::Create(OCIO::REFERENCE_SPACE_DISPLAY);
    display->setName("sRGB - Display");
    display->addAlias("srgb_display");
    display->setFamily("Display");
    display->setDescription("sRGB display: Rec.709 primaries, the piecewise sRGB inverse EOTF");
    display->setTransform(builtin("DISPLAY - CIE-XYZ-D65_to_sRGB"), OCIO::COLORSPACE_DIR_FROM_REFERENCE);
    c->addColorSpace(display);

    auto untonemapped = OCIO::ViewTransform::Create(OCIO::REFERENCE_SPACE_SCENE);
    untonemapped->setName("Un-tone-mapped");
    untonemapped->setTransform(builtin("UTILITY - ACES-AP0_to_CIE-XYZ-D65_BFD"), OCIO::VIEWTRANSFORM_DIR_FROM_REFERENCE);
    c->addViewTransform(untonemapped);
    auto sdr = OCIO::ViewTransform::Create(OCIO::REFERENCE_SPACE_SCENE);
    sdr->setName("ACES 1.0 - SDR Video");
    sdr->setTransform(builtin("ACES-OUTPUT - ACES2065-1_to_CIE-XYZ-D65 - SDR-VIDEO_1.0"), OCIO::VIEWTRANSFORM_DIR_FROM_REFERENCE);
    c->addViewTransform(sdr);
    c->addDisplayView("sRGB - Display", "Un-tone-mapped", "Un-tone-mapped", "sRGB - Display", "", "", "");
    c->addDisplayView("sRGB - Display", "ACES 1.0 - SDR Video", "ACES 1.0 - SDR Video", "sRGB - Display", "", "", "");
    c->addDisplayView("sRGB - Display", "Raw", "Raw", "");

    c->setRole(OCIO::ROLE_SCENE_LINEAR, "Linear Rec.709 (sRGB)");
    c->setRole(OCIO::ROLE_RENDERING, "Linear Rec.709 (sRGB)");
    c->setRole(OCIO::ROLE_DEFAULT, "Linear Rec.709 (sRGB)");
    c->setRole(OCIO::ROLE_DATA, "Raw");
    c->setRole(OCIO::ROLE_REFERENCE, "ACES2065-1");
    c->setRole("aces_interchange", "ACES2065-1");
    c->validate();
    return c;
}

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
    return s;
}

std::string join(const std::vector<std::string>& names) {
    std::string s;
    for (const std::string& n : names) s += (s.empty() ? "" : ", ") + outside_text(n);  // names from a configuration file
    return s;
}

// The first of these names the configuration knows.
std::optional<std::string> find_any(const ColourConfig& config, std::initializer_list<const char*> names) {
    for (const char* n : names)
        if (auto found = config.find(n)) return found;
    return std::nullopt;
}

std::optional<std::string> linear_rec709(const ColourConfig& config) {
    return find_any(config, {"Linear Rec.709 (sRGB)", "lin_rec709_srgb", "lin_rec709", "lin_srgb", "Utility - Linear - sRGB", "linear_srgb"});
}
std::optional<std::string> srgb_texture(const ColourConfig& config) {
    return find_any(config, {"sRGB - Texture", "srgb_tx", "srgb_texture", "Utility - sRGB - Texture"});
}

std::string primaries_text(const std::array<double, 8>& p) {
    std::ostringstream s;
    s.precision(5);
    s << "r(" << p[0] << ", " << p[1] << ") g(" << p[2] << ", " << p[3] << ") b(" << p[4] << ", " << p[5] << ") w(" << p[6] << ", " << p[7] << ")";
    return s.str();
}

InputColour from_primaries(const ColourConfig& config, const std::array<double, 8>& p, double gamma, const std::string& origin) {
    InputColour in;
    in.origin = origin;
    const bool is709 = p == rec709_primaries;
    if (is709 && gamma == 1)
        if (auto name = linear_rec709(config)) {
            in.name = *name;
            return in;
        }
    if (is709 && gamma == 0)
        if (auto name = srgb_texture(config)) {
            in.name = *name;
            return in;
        }
    in.primaries = p;
    in.gamma = gamma;
    const std::string curve = gamma == 1 ? "linear" : gamma == 0 ? "sRGB curve" : "gamma " + std::to_string(gamma).substr(0, 4);
    in.name = curve + ", " + (is709 ? std::string("Rec.709 primaries") : "chromaticities " + primaries_text(p));
    return in;
}

// OpenImageIO's names "Gamma2.2", "GammaCorrected1.8" → 2.2, 1.8.
std::optional<double> oiio_gamma(const std::string& name) {
    for (const char* prefix : {"GammaCorrected", "Gamma"}) {
        const std::string pre(prefix);
        if (name.rfind(pre, 0) != 0) continue;
        const std::string rest = name.substr(pre.size());
        char* end = nullptr;
        const double g = std::strtod(rest.c_str(), &end);
        if (!rest.empty() && *end == '\0' && std::isfinite(g) && g > 0 && g <= 10) return g;
    }
    return std::nullopt;
}

bool close_primaries(const std::array<float, 8>& a, const std::array<double, 8>& b) {
    for (std::size_t i = 0; i < 8; ++i)
        if (std::abs(static_cast<double>(a[i]) - b[i]) > 1e-4) return false;
    return true;
}

InputColour format_default(const ColourConfig& config, const ImageInfo& info) {
    const bool floating = info.pixel_type == "half" || info.pixel_type == "float" || info.pixel_type == "double";
    if (floating) return from_primaries(config, rec709_primaries, 1, "default: floating-point data without colour metadata is linear Rec.709");
    const std::string what = info.pixel_type + " " + info.format;
    InputColour in = from_primaries(config, rec709_primaries, 0, "default: integer data without colour metadata (" + what + ") is sRGB-encoded");
    in.warning = quote(info.path) + ": assumed sRGB-encoded (" + what + " without colour metadata); use " + flag(Option::input_colorspace) + " to say otherwise";
    return in;
}

std::string describe_config(const ColourConfig& c) { return c.is_builtin() ? std::string(builtin_config_name) : quote(c.path()); }

OCIO::ConstCPUProcessorRcPtr cpu_processor(const OCIO::ConstConfigRcPtr& config, const OCIO::ConstTransformRcPtr& t) {
    return config->getProcessor(t)->getOptimizedCPUProcessor(OCIO::BIT_DEPTH_F32, OCIO::BIT_DEPTH_F32, OCIO::OPTIMIZATION_LOSSLESS);
}

// A working space must be linear: the SH of an encoded signal mean nothing. Checked on its transform to
// the reference: f(a·x + b·y) = a·f(x) + b·f(y) on a few colours, to 1e-5 relative.
bool is_linear(const OCIO::ConstConfigRcPtr& config, const std::string& name) {
    const char* ref = config->getColorSpace("aces_interchange") ? "aces_interchange" : nullptr;
    OCIO::ConstColorSpaceRcPtr cs = config->getColorSpace(name.c_str());
    if (!cs || cs->isData()) return true;
    OCIO::ConstCPUProcessorRcPtr p;
    try {
        if (ref) {
            auto t = OCIO::ColorSpaceTransform::Create();
            t->setSrc(name.c_str());
            t->setDst(ref);
            p = cpu_processor(config, t);
        } else {
            const OCIO::ConstTransformRcPtr t = cs->getTransform(OCIO::COLORSPACE_DIR_TO_REFERENCE);
            if (!t) return true;  // defined from the reference only: trust the configuration
            p = cpu_processor(config, t);
        }
    } catch (const OCIO::Exception&) {
        return true;
    }
    const float x[3] = {0.18f, 0.5f, 0.02f}, y[3] = {2.0f, 0.05f, 0.7f};
    float fx[3] = {x[0], x[1], x[2]}, fy[3] = {y[0], y[1], y[2]}, fz[3];
    for (int c = 0; c < 3; ++c) fz[c] = 3.0f * x[c] + 0.5f * y[c];
    p->applyRGB(fx);
    p->applyRGB(fy);
    p->applyRGB(fz);
    for (int c = 0; c < 3; ++c) {
        const double want = 3.0 * fx[c] + 0.5 * fy[c];
        if (std::abs(fz[c] - want) > 1e-5 * std::max(1.0, std::abs(want))) return false;
    }
    return true;
}

}  // namespace

double ColourOptions::factor() const { return scale * std::exp2(exposure); }

ColourConfig ColourConfig::builtin() {
    static const ColourConfig config = [] {
        ColourConfig c;
        auto impl = std::make_shared<Impl>();
        impl->config = make_builtin_config();
        c.impl_ = impl;
        return c;
    }();
    return config;
}

ColourConfig ColourConfig::load(const std::string& path, const std::string& origin) {
    if (path.empty()) return builtin();
    auto impl = std::make_shared<Impl>();
    impl->path = path;
    try {
        impl->sha256 = sha256_file(path);
    } catch (const Error& e) {
        throw Error(ExitCode::bad_input, origin + ": " + e.what());
    }
    try {
        impl->config = OCIO::Config::CreateFromFile(path.c_str());
        impl->config->validate();
    } catch (const OCIO::Exception& e) {
        throw_bad_input(origin + ": " + quote(path) + ": not a valid OpenColorIO configuration: " + library_message(e.what()));
    }
    if (impl->config->getNumColorSpaces() == 0) throw_bad_input(origin + ": " + quote(path) + ": the OpenColorIO configuration has no colour spaces");
    ColourConfig c;
    c.impl_ = impl;
    return c;
}

bool ColourConfig::is_builtin() const { return impl_->path.empty(); }
std::string ColourConfig::path() const { return impl_->path; }
std::string ColourConfig::sha256() const { return impl_->sha256; }

std::vector<std::string> ColourConfig::colour_space_names() const {
    std::vector<std::string> names;
    for (int i = 0; i < impl_->config->getNumColorSpaces(); ++i) names.emplace_back(impl_->config->getColorSpaceNameByIndex(i));
    return names;
}

std::optional<std::string> ColourConfig::find(const std::string& name) const {
    if (name.empty()) return std::nullopt;
    OCIO::ConstColorSpaceRcPtr cs = impl_->config->getColorSpace(name.c_str());
    if (!cs) return std::nullopt;
    return std::string(cs->getName());
}

std::string ColourConfig::resolve(const std::string& name, const std::string& flag) const {
    if (auto found = find(name)) return *found;
    throw_usage(flag + ": unknown colour space " + quote(name) + " (known: " + join(colour_space_names()) + ")");
}

InputColour input_colour(const ColourConfig& config, const ImageInfo& info, const ColourOptions& options) {
    if (!options.input_space.empty()) return {config.resolve(options.input_space, flag(Option::input_colorspace)), flag(Option::input_colorspace), "", std::nullopt, 1};
    const std::string& meta = info.colorspace;
    std::string unknown_warning;
    if (!meta.empty() && !info.colorspace_guessed) {
        const std::string origin = "file metadata (oiio:ColorSpace " + quote(meta) + ")";
        const std::string l = lower(meta);
        const bool generic_linear = l == "linear" || l == "scene_linear";
        // "Linear" says the encoding, not the primaries: chromaticities, when present, say those.
        if (!(generic_linear && info.chromaticities)) {
            if (auto name = config.find(meta)) return {*name, origin, "", std::nullopt, 1};
            if (generic_linear || l == "lin_srgb" || l == "lin_rec709") return from_primaries(config, rec709_primaries, 1, origin);
            if (l == "srgb") return from_primaries(config, rec709_primaries, 0, origin);
            if (auto g = oiio_gamma(meta)) return from_primaries(config, rec709_primaries, *g == 1.0 ? 1 : *g, origin);
            unknown_warning = quote(info.path) + ": colour space " + quote(meta) + " (oiio:ColorSpace) is not in the OCIO configuration (" +
                              describe_config(config) + ")";
        }
    }
    InputColour in;
    if (info.chromaticities) {
        const std::array<float, 8>& c = *info.chromaticities;
        const std::string origin = "OpenEXR chromaticities attribute";
        struct Known {
            const std::array<double, 8>* primaries;
            const char* name;
        };
        const Known known[] = {{&rec709_primaries, nullptr}, {&ap0_primaries, "ACES2065-1"}, {&ap1_primaries, "ACEScg"}, {&rec2020_primaries, "Linear Rec.2020"}};
        bool matched = false;
        for (const Known& k : known) {
            if (!close_primaries(c, *k.primaries)) continue;
            matched = true;
            if (!k.name) {
                in = from_primaries(config, rec709_primaries, 1, origin);
            } else if (auto name = config.find(k.name)) {
                in = {*name, origin, "", std::nullopt, 1};
            } else {
                in = from_primaries(config, *k.primaries, 1, origin);
            }
            break;
        }
        if (!matched) {
            std::array<double, 8> p{};
            for (std::size_t i = 0; i < 8; ++i) p[i] = c[i];
            in = from_primaries(config, p, 1, origin);
        }
    } else {
        in = format_default(config, info);
    }
    if (!unknown_warning.empty()) {
        in.warning = unknown_warning + "; assumed " + in.name + "; use " + flag(Option::input_colorspace) + " to say otherwise";
        in.origin = "assumed: oiio:ColorSpace " + quote(meta) + " is unknown; " + in.origin;
    }
    return in;
}

ColourConversion::ColourConversion(const ColourConfig& config, const InputColour& input, const std::string& working) {
    const OCIO::ConstConfigRcPtr& c = detail::ColourConfigAccess::ocio(config);
    OCIO::ConstTransformRcPtr transform;
    if (!input.primaries) {
        if (input.name == working) return;
        auto t = OCIO::ColorSpaceTransform::Create();
        t->setSrc(input.name.c_str());
        t->setDst(working.c_str());
        transform = t;
        description_ = "ColorSpaceTransform " + input.name + " -> " + working;
    } else {
        // Decode, RGB → XYZ D65 (Bradford), XYZ D65 → ACES2065-1 by OCIO's builtin, then the
        // configuration's own aces_interchange → working transform.
        const char* interchange = c->getColorSpace("aces_interchange") ? "aces_interchange" : c->getColorSpace("ACES2065-1") ? "ACES2065-1" : nullptr;
        if (!interchange)
            throw_bad_input("colour: " + input.origin + " gives " + input.name + ", but the OCIO configuration " + describe_config(config) +
                            " has no aces_interchange role (nor an ACES2065-1 space) to convert it from; use " + flag(Option::input_colorspace));
        OCIO::GroupTransformRcPtr g = OCIO::GroupTransform::Create();
        if (input.gamma == 0) {
            g->appendTransform(srgb_curve(OCIO::TRANSFORM_DIR_FORWARD));
        } else if (input.gamma != 1) {
            OCIO::ExponentTransformRcPtr e = OCIO::ExponentTransform::Create();
            const double v[4] = {input.gamma, input.gamma, input.gamma, 1.0};
            e->setValue(v);
            g->appendTransform(e);
        }
        g->appendTransform(matrix_transform(rgb_to_xyz_d65(*input.primaries)));
        g->appendTransform(builtin("UTILITY - ACES-AP0_to_CIE-XYZ-D65_BFD", OCIO::TRANSFORM_DIR_INVERSE));
        auto t = OCIO::ColorSpaceTransform::Create();
        t->setSrc(interchange);
        t->setDst(working.c_str());
        g->appendTransform(t);
        transform = g;
        description_ = "(" + input.name + ") -> CIE XYZ D65 (Bradford) -> ACES2065-1 -> " + working;
    }
    OCIO::ConstCPUProcessorRcPtr p;
    try {
        p = cpu_processor(c, transform);
    } catch (const OCIO::Exception& e) {
        throw_bad_input("colour: cannot convert " + input.name + " to " + working + ": " + library_message(e.what()));
    }
    description_ = "OCIO " + ocio_version() + " " + description_ + ", 32-bit float CPU processor, OPTIMIZATION_LOSSLESS";
    if (p->isNoOp()) return;
    processor_ = p;
}

void ColourConversion::apply(float* rgb, int width, int height, std::size_t row_stride) const {
    if (!processor_ || width <= 0 || height <= 0) return;
    const auto& p = *static_cast<const OCIO::CPUProcessor*>(processor_.get());
    OCIO::PackedImageDesc desc(rgb, width, height, 3, OCIO::BIT_DEPTH_F32, sizeof(float), static_cast<std::ptrdiff_t>(3 * sizeof(float)),
                               static_cast<std::ptrdiff_t>(row_stride * sizeof(float)));
    p.apply(desc);
}

DisplayProcessor::DisplayProcessor(const ColourConfig& config, const std::string& working_space, double exposure_ev, const std::string& display,
                                   const std::string& view) {
    const OCIO::ConstConfigRcPtr& c = detail::ColourConfigAccess::ocio(config);
    const std::string src = config.resolve(working_space, flag(Option::colorspace));
    std::vector<std::string> displays;
    for (int i = 0; i < c->getNumDisplays(); ++i) displays.emplace_back(c->getDisplay(i));
    display_ = display.empty() ? std::string(c->getDefaultDisplay()) : display;
    if (std::find(displays.begin(), displays.end(), display_) == displays.end())
        throw_usage("display: unknown display " + quote(display_) + " (known: " + join(displays) + ")");
    std::vector<std::string> views;
    for (int i = 0; i < c->getNumViews(display_.c_str()); ++i) views.emplace_back(c->getView(display_.c_str(), i));
    view_ = view.empty() ? std::string(c->getDefaultView(display_.c_str())) : view;
    if (std::find(views.begin(), views.end(), view_) == views.end())
        throw_usage("display: unknown view " + quote(view_) + " of " + quote(display_) + " (known: " + join(views) + ")");
    if (!std::isfinite(exposure_ev)) throw_usage("exposure: must be a finite number of stops");
    OCIO::GroupTransformRcPtr g = OCIO::GroupTransform::Create();
    const double k = std::exp2(exposure_ev);
    g->appendTransform(matrix_transform({k, 0, 0, 0, k, 0, 0, 0, k}));
    auto dv = OCIO::DisplayViewTransform::Create();
    dv->setSrc(src.c_str());
    dv->setDisplay(display_.c_str());
    dv->setView(view_.c_str());
    g->appendTransform(dv);
    auto clamp = OCIO::RangeTransform::Create();
    clamp->setStyle(OCIO::RANGE_CLAMP);
    clamp->setMinInValue(0);
    clamp->setMinOutValue(0);
    clamp->setMaxInValue(1);
    clamp->setMaxOutValue(1);
    g->appendTransform(clamp);
    try {
        processor_ = cpu_processor(c, g);
    } catch (const OCIO::Exception& e) {
        throw_bad_input("display: cannot make the " + display_ + " / " + view_ + " transform: " + library_message(e.what()));
    }
}

void DisplayProcessor::apply(float* rgb, std::size_t pixel_count) const {
    const auto& p = *static_cast<const OCIO::CPUProcessor*>(processor_.get());
    // OCIO's image descriptions take a long width: one row of every pixel, split so each fits.
    constexpr std::size_t chunk = std::size_t{1} << 24;
    for (std::size_t done = 0; done < pixel_count; done += chunk) {
        const std::size_t n = std::min(chunk, pixel_count - done);
        OCIO::PackedImageDesc desc(rgb + 3 * done, static_cast<long>(n), 1, 3);
        p.apply(desc);
    }
}

std::string ocio_version() { return OCIO::GetVersion(); }

std::string resolve_working_space(const ColourConfig& config, const std::string& requested) {
    std::string name;
    if (requested.empty()) {
        const auto found = linear_rec709(config);
        if (!found)
            throw_usage(std::string(flag(Option::colorspace)) + ": the OCIO configuration " + describe_config(config) +
                        " has no linear Rec.709 space (lin_rec709); name the working space (known: " + join(config.colour_space_names()) + ")");
        name = *found;
    } else {
        name = config.resolve(requested, flag(Option::colorspace));
    }
    if (!working_space_is_linear(config, name))
        throw_usage(std::string(flag(Option::colorspace)) + ": " + quote(name) + " is not linear; coefficients are computed in a linear working space (known: " +
                    join(config.colour_space_names()) + ")");
    return name;
}

bool working_space_is_linear(const ColourConfig& config, const std::string& name) {
    return is_linear(detail::ColourConfigAccess::ocio(config), name);
}

}  // namespace shprobe
