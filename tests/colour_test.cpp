// Colour management: input colour spaces, the working space, OCIO configurations, exposure and scale.
#include "support.h"

#include <shprobe/bake.h>
#include <shprobe/colour.h>
#include <shprobe/error.h>
#include <shprobe/sha256.h>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <fstream>

namespace shprobe {
namespace {

using test::Image;
using test::TempDir;
using M3 = std::array<double, 9>;

// ---- An independent derivation of the matrices (SMPTE RP 177 and Bradford), in double. ----

M3 mul(const M3& a, const M3& b) {
    M3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) r[3 * i + j] += a[3 * i + k] * b[3 * k + j];
    return r;
}

// Inverse by Gauss-Jordan elimination with partial pivoting (not the library's cofactor formula).
M3 inv(M3 m) {
    M3 r{1, 0, 0, 0, 1, 0, 0, 0, 1};
    for (int c = 0; c < 3; ++c) {
        int p = c;
        for (int i = c + 1; i < 3; ++i)
            if (std::abs(m[3 * i + c]) > std::abs(m[3 * p + c])) p = i;
        for (int j = 0; j < 3; ++j) {
            std::swap(m[3 * c + j], m[3 * p + j]);
            std::swap(r[3 * c + j], r[3 * p + j]);
        }
        const double d = m[3 * c + c];
        for (int j = 0; j < 3; ++j) {
            m[3 * c + j] /= d;
            r[3 * c + j] /= d;
        }
        for (int i = 0; i < 3; ++i) {
            if (i == c) continue;
            const double f = m[3 * i + c];
            for (int j = 0; j < 3; ++j) {
                m[3 * i + j] -= f * m[3 * c + j];
                r[3 * i + j] -= f * r[3 * c + j];
            }
        }
    }
    return r;
}

std::array<double, 3> xyz(double x, double y) { return {x / y, 1, (1 - x - y) / y}; }

M3 npm(const std::array<double, 8>& p) {
    const auto r = xyz(p[0], p[1]), g = xyz(p[2], p[3]), b = xyz(p[4], p[5]), w = xyz(p[6], p[7]);
    const M3 P{r[0], g[0], b[0], r[1], g[1], b[1], r[2], g[2], b[2]};
    const M3 Pi = inv(P);
    const std::array<double, 3> s{Pi[0] * w[0] + Pi[1] * w[1] + Pi[2] * w[2], Pi[3] * w[0] + Pi[4] * w[1] + Pi[5] * w[2],
                                  Pi[6] * w[0] + Pi[7] * w[1] + Pi[8] * w[2]};
    return mul(P, M3{s[0], 0, 0, 0, s[1], 0, 0, 0, s[2]});
}

M3 bradford(std::array<double, 2> from, std::array<double, 2> to) {
    const M3 B{0.8951, 0.2664, -0.1614, -0.7502, 1.7135, 0.0367, 0.0389, -0.0685, 1.0296};
    const auto ws = xyz(from[0], from[1]), wd = xyz(to[0], to[1]);
    std::array<double, 3> ls{}, ld{};
    for (int i = 0; i < 3; ++i) {
        ls[i] = B[3 * i] * ws[0] + B[3 * i + 1] * ws[1] + B[3 * i + 2] * ws[2];
        ld[i] = B[3 * i] * wd[0] + B[3 * i + 1] * wd[1] + B[3 * i + 2] * wd[2];
    }
    return mul(inv(B), mul(M3{ld[0] / ls[0], 0, 0, 0, ld[1] / ls[1], 0, 0, 0, ld[2] / ls[2]}, B));
}

const std::array<double, 8> ap1{0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767};
const std::array<double, 8> rec709{0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290};

// ACEScg → linear Rec.709: AP1 → XYZ (ACES white) → Bradford to D65 → XYZ → Rec.709.
M3 ap1_to_rec709() { return mul(inv(npm(rec709)), mul(bradford({0.32168, 0.33767}, {0.3127, 0.3290}), npm(ap1))); }

std::array<double, 3> times(const M3& m, const std::array<double, 3>& v) {
    return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2], m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

// The sRGB curve as OCIO's ExponentWithLinear (gamma 2.4, offset 0.055) defines it: the power segment
// ((v + a) / (1 + a))^g continued below its tangent point through the origin, v_b = a / (g − 1), so
// the slope is continuous (12.923, break 0.0392857: IEC 61966-2-1 rounds these to 12.92 and 0.04045).
double srgb_to_linear(double v) {
    const double g = 2.4, a = 0.055, vb = a / (g - 1);
    const double lb = std::pow((vb + a) / (1 + a), g);
    return v >= vb ? std::pow((v + a) / (1 + a), g) : v * lb / vb;
}

// ---- Writing inputs ----

void write_uint8(const std::string& path, int w, int h, const std::vector<unsigned char>& codes, const std::string& colorspace = "") {
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(w, h, 3, OIIO::TypeUInt8);
    if (!colorspace.empty()) spec.attribute("oiio:ColorSpace", colorspace);
    ASSERT_TRUE(out->open(path, spec) && out->write_image(OIIO::TypeUInt8, codes.data()) && out->close()) << out->geterror();
}

void write_exr(const std::string& path, const Image& im, const std::optional<std::array<double, 8>>& chromaticities = std::nullopt) {
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(im.width, im.height, im.channels, OIIO::TypeFloat);
    if (im.channels == 1) spec.channelnames = {"Y"};
    if (chromaticities) {
        float c[8];
        for (int i = 0; i < 8; ++i) c[i] = static_cast<float>((*chromaticities)[i]);
        spec.attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8), c);
    }
    ASSERT_TRUE(out->open(path, spec) && out->write_image(OIIO::TypeFloat, im.texels.data()) && out->close()) << out->geterror();
}

BakeOptions options_for(const std::string& path) {
    BakeOptions o;
    o.inputs = {path};
    o.threads = 1;
    o.estimate_truncation = false;
    return o;
}

double largest(const SHCoefficients& c) {
    double m = 0;
    for (const RGB& v : c.values)
        for (double x : v) m = std::max(m, std::abs(x));
    return m;
}

// ---- The main cases: 8-bit sRGB input, ACEScg → Rec.709, unknown names, a non-linear working space ----

TEST(Colour, Srgb8BitMapBakesToItsLinearisedFloatTwin) {
    TempDir dir;
    const Image sky = test::sky(64, 32);
    std::vector<unsigned char> codes(sky.texels.size());
    Image twin = sky;
    for (std::size_t i = 0; i < codes.size(); ++i) {
        // Encode the sky (scaled into [0, 1]) as 8-bit sRGB; the twin holds the exact decoding of each code.
        const double lin = std::min(1.0, sky.texels[i] / 4.0);
        const double enc = lin <= 0.0031308 ? 12.92 * lin : 1.055 * std::pow(lin, 1 / 2.4) - 0.055;
        codes[i] = static_cast<unsigned char>(std::lround(enc * 255));
        twin.texels[i] = static_cast<float>(srgb_to_linear(codes[i] / 255.0));
    }
    write_uint8(dir.file("sky.png"), 64, 32, codes);
    write_exr(dir.file("twin.exr"), twin);

    std::vector<std::string> warnings;
    BakeOptions o = options_for(dir.file("sky.png"));
    o.warning = [&](const std::string& s) { warnings.push_back(s); };
    const BakeResult png = bake(o);
    const BakeResult exr = bake(options_for(dir.file("twin.exr")));
    ASSERT_EQ(warnings.size(), 2u);
    EXPECT_NE(warnings[0].find("assumed sRGB-encoded (uint8 png without colour metadata); use --input-colorspace to say otherwise"), std::string::npos)
        << warnings[0];
    // An 8-bit image clips: said once, naming the file and its texels (not for the float twin).
    EXPECT_EQ(warnings[1], quote(dir.file("sky.png")) + ": uint8 png: integer texels stop at their largest code, which clips a sun or a bright sky; "
                           "a low-dynamic-range image is rarely a lighting source (prefer OpenEXR or Radiance .hdr)");
    EXPECT_EQ(png.source.files[0].colour.name, "sRGB - Texture");
    EXPECT_EQ(exr.source.files[0].colour.name, "Linear Rec.709 (sRGB)");
    EXPECT_TRUE(exr.source.files[0].conversion.empty()) << "the twin is already in the working space: not touched";
    // OCIO decodes in float (powf) where the twin was decoded in double and rounded once: a few ulps
    // per texel, so the coefficients differ by a few 1e-8 of the largest: well within 1e-6 of it.
    constexpr double tolerance = 1e-6;
    EXPECT_LE(test::max_abs_difference(png.radiance, exr.radiance), tolerance * largest(exr.radiance));
    // And the test can fail: without the conversion the PNG's coefficients are far from the twin's.
    BakeOptions raw = options_for(dir.file("sky.png"));
    raw.colour.input_space = "Raw";
    EXPECT_GT(test::max_abs_difference(bake(raw).radiance, exr.radiance), 0.05 * largest(exr.radiance));
}

TEST(Colour, AcescgToLinearRec709IsTheBradfordMatrix) {
    const M3 m = ap1_to_rec709();
    // The matrix as published with the ACES 1.3 configs (AP1 → Rec.709, Bradford), to 4 decimals: a
    // check of the derivation above.
    const M3 published{1.7051, -0.6218, -0.0833, -0.1303, 1.1408, -0.0105, -0.0240, -0.1290, 1.1530};
    for (int i = 0; i < 9; ++i) EXPECT_NEAR(m[i], published[i], 1e-4) << i;

    const ColourConfig config = ColourConfig::builtin();
    ColourOptions options;
    options.input_space = "ACEScg";
    const InputColour in = input_colour(config, ImageInfo{}, options);
    const ColourConversion conversion(config, in, "Linear Rec.709 (sRGB)");
    ASSERT_FALSE(conversion.is_identity());
    std::vector<std::array<double, 3>> colours = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}, {0.18, 0.5, 2.5}, {40, 3, 0.01}, {-0.2, 0.1, 0.3}};
    std::vector<float> texels;
    for (const auto& c : colours)
        for (double x : c) texels.push_back(static_cast<float>(x));
    conversion.apply(texels.data(), static_cast<int>(colours.size()), 1, texels.size());
    // OCIO composes its builtins in double and applies one float matrix: float rounding of the matrix
    // and of the products, a few 1e-8 and so below 1e-6 relative to the largest component.
    constexpr double tolerance = 1e-6;
    for (std::size_t k = 0; k < colours.size(); ++k) {
        const auto want = times(m, colours[k]);
        const double size = std::max({std::abs(colours[k][0]), std::abs(colours[k][1]), std::abs(colours[k][2])});
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(texels[3 * k + c], want[c], tolerance * size) << "colour " << k << " channel " << c;
    }
}

TEST(Colour, UnknownNamesFailWithTheList) {
    const std::string map = std::string(SHPROBE_SOURCE_DIR) + "/testdata/sample_sky.exr";
    for (const std::string flag : {"--colorspace", "--input-colorspace"}) {
        const test::ProcessResult r = test::run_shprobe({"bake", map, flag, "No Such Space", "-o", "-"});
        EXPECT_EQ(r.exit_code, 2) << r.err;
        EXPECT_TRUE(r.out.empty());
        EXPECT_EQ(r.err, "shprobe: usage: " + flag +
                             ": unknown colour space \"No Such Space\" (known: ACES2065-1, ACEScg, Linear Rec.709 (sRGB), Linear Rec.2020, "
                             "Linear P3-D65, sRGB - Texture, Raw, sRGB - Display)\n");
    }
    EXPECT_THROW(ColourConfig::builtin().resolve("nope", "--x"), Error);
    // Aliases and roles of the ACES configs are known names.
    EXPECT_EQ(ColourConfig::builtin().resolve("lin_rec709", "--x"), "Linear Rec.709 (sRGB)");
    EXPECT_EQ(ColourConfig::builtin().resolve("srgb_tx", "--x"), "sRGB - Texture");
    EXPECT_EQ(ColourConfig::builtin().resolve("lin_ap1", "--x"), "ACEScg");
    EXPECT_EQ(ColourConfig::builtin().resolve("scene_linear", "--x"), "Linear Rec.709 (sRGB)");
}

// ---- More ----

TEST(Colour, ANonLinearWorkingSpaceIsRefused) {
    try {
        resolve_working_space(ColourConfig::builtin(), "sRGB - Texture");
        FAIL();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::usage);
        EXPECT_EQ(std::string(e.what()).rfind("--colorspace: \"sRGB - Texture\" is not linear", 0), 0u) << e.what();
    }
    for (const char* linear : {"ACEScg", "ACES2065-1", "Linear Rec.2020", "Linear P3-D65", "Raw"})
        EXPECT_EQ(resolve_working_space(ColourConfig::builtin(), linear), linear);
}

TEST(Colour, ExposureAndScaleMultiplyTheCoefficientsExactly) {
    TempDir dir;
    test::write_image(dir.file("sky.exr"), test::sky(32, 16));
    const BakeResult plain = bake(options_for(dir.file("sky.exr")));
    BakeOptions o = options_for(dir.file("sky.exr"));
    o.colour.exposure = 1.5;
    o.colour.scale = 3;
    const BakeResult scaled = bake(o);
    const double factor = 3 * std::exp2(1.5);
    EXPECT_EQ(scaled.colour.factor, factor);
    for (std::size_t i = 0; i < plain.radiance.values.size(); ++i)
        for (int c = 0; c < 3; ++c) EXPECT_EQ(scaled.radiance.values[i][c], plain.radiance.values[i][c] * factor) << i << "," << c;
    o.colour.scale = 0;
    EXPECT_THROW(bake(o), Error);
}

// A factor that takes the coefficients beyond a double is refused, naming the flags and the file,
// rather than written as null coefficients; one that keeps them finite bakes with every number finite.
TEST(Colour, AFactorBeyondADoubleIsRefusedNamingItsFlags) {
    TempDir dir;
    test::write_image(dir.file("sky.exr"), test::sky(32, 16));
    const auto refused = [&](double scale, double exposure, const std::string& given) {
        BakeOptions o = options_for(dir.file("sky.exr"));
        o.colour.scale = scale;
        o.colour.exposure = exposure;
        try {
            bake(o);
            ADD_FAILURE() << given << ": no error";
        } catch (const Error& e) {
            const std::string what = e.what();
            EXPECT_EQ(e.code(), ExitCode::bad_input) << what;
            EXPECT_EQ(what.rfind("colour: " + quote(dir.file("sky.exr")) + ": a factor of ", 0), 0u) << what;
            EXPECT_NE(what.find("(" + given + ") takes the SH coefficients beyond the range of a double"), std::string::npos) << what;
        }
    };
    refused(1e308, 0, "--scale 1e+308");
    refused(1e300, 64, "--scale 1e+300, --exposure 64");  // the factor itself overflows
    BakeOptions o = options_for(dir.file("sky.exr"));
    o.colour.scale = 1e300;  // L00 about 2.4e300, its irradiance 7.6e300: finite (their squares are not)
    o.estimate_truncation = true;
    const BakeResult r = bake(o);
    for (const RGB& v : r.irradiance.values)
        for (double x : v) EXPECT_TRUE(std::isfinite(x));
    ASSERT_TRUE(r.truncation.has_value());
    for (double x : r.truncation->max_abs_bound) EXPECT_TRUE(std::isfinite(x));
    for (double x : r.truncation->relative_rms) EXPECT_TRUE(std::isfinite(x));
}

TEST(Colour, InputSpaceFromFlagMetadataChromaticitiesOrDefault) {
    const ColourConfig config = ColourConfig::builtin();
    ImageInfo info;
    info.path = "m.png";
    info.format = "png";
    info.pixel_type = "uint8";
    ColourOptions none;

    info.colorspace = "sRGB";
    InputColour in = input_colour(config, info, none);
    EXPECT_EQ(in.name, "sRGB - Texture");
    EXPECT_EQ(in.origin, "file metadata (oiio:ColorSpace \"sRGB\")");
    EXPECT_TRUE(in.warning.empty());

    info.colorspace_guessed = true;  // OpenImageIO's default for a PNG without colour chunks
    in = input_colour(config, info, none);
    EXPECT_EQ(in.name, "sRGB - Texture");
    EXPECT_NE(in.warning.find("assumed sRGB-encoded"), std::string::npos);

    info.colorspace_guessed = false;
    info.colorspace = "linear";
    EXPECT_EQ(input_colour(config, info, none).name, "Linear Rec.709 (sRGB)");
    info.colorspace = "ACEScg";
    EXPECT_EQ(input_colour(config, info, none).name, "ACEScg");
    info.colorspace = "Gamma2.2";
    in = input_colour(config, info, none);
    ASSERT_TRUE(in.primaries.has_value());
    EXPECT_EQ(in.gamma, 2.2);

    info.colorspace = "ArriLogC-Something";
    in = input_colour(config, info, none);
    EXPECT_EQ(in.name, "sRGB - Texture");
    EXPECT_NE(in.warning.find("colour space \"ArriLogC-Something\" (oiio:ColorSpace) is not in the OCIO configuration"), std::string::npos) << in.warning;
    EXPECT_NE(in.warning.find("assumed sRGB - Texture"), std::string::npos) << in.warning;

    ColourOptions flag;
    flag.input_space = "lin_ap0";
    in = input_colour(config, info, flag);
    EXPECT_EQ(in.name, "ACES2065-1");
    EXPECT_EQ(in.origin, "--input-colorspace");

    ImageInfo exr;
    exr.path = "m.exr";
    exr.format = "openexr";
    exr.pixel_type = "half";
    exr.colorspace = "Linear";
    exr.colorspace_guessed = true;
    in = input_colour(config, exr, none);
    EXPECT_EQ(in.name, "Linear Rec.709 (sRGB)");
    EXPECT_TRUE(in.warning.empty()) << "float data is linear Rec.709 by OpenEXR's own default";
    exr.chromaticities = std::array<float, 8>{0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f};
    in = input_colour(config, exr, none);
    EXPECT_EQ(in.name, "ACEScg");
    EXPECT_EQ(in.origin, "OpenEXR chromaticities attribute");
    exr.chromaticities = std::array<float, 8>{0.7347f, 0.2653f, 0.0f, 1.0f, 0.0001f, -0.077f, 0.32168f, 0.33767f};
    EXPECT_EQ(input_colour(config, exr, none).name, "ACES2065-1");
    exr.chromaticities = std::array<float, 8>{0.68f, 0.32f, 0.265f, 0.69f, 0.15f, 0.06f, 0.3127f, 0.329f};  // P3-D65: not in the table
    in = input_colour(config, exr, none);
    ASSERT_TRUE(in.primaries.has_value());
    EXPECT_EQ(in.name.rfind("linear, chromaticities r(0.68, 0.32)", 0), 0u) << in.name;
    // Those primaries by matrix give what the configuration's own Linear P3-D65 gives.
    const ColourConversion by_matrix(config, in, "ACEScg");
    ColourOptions p3;
    p3.input_space = "Linear P3-D65";
    const ColourConversion by_name(config, input_colour(config, exr, p3), "ACEScg");
    float a[6] = {0.9f, 0.2f, 0.05f, 0.1f, 0.7f, 3.0f}, b[6] = {0.9f, 0.2f, 0.05f, 0.1f, 0.7f, 3.0f};
    by_matrix.apply(a, 2, 1, 6);
    by_name.apply(b, 2, 1, 6);
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(a[i], b[i], 1e-5f) << i;
}

TEST(Colour, FilesStateTheirColourSpace) {
    TempDir dir;
    std::vector<unsigned char> codes(8 * 4 * 3, 128);
    write_uint8(dir.file("plain.png"), 8, 4, codes);
    write_uint8(dir.file("srgb.png"), 8, 4, codes, "sRGB");
    write_uint8(dir.file("linear.png"), 8, 4, codes, "linear");
    write_exr(dir.file("ap1.exr"), test::sky(32, 16), ap1);  // coloured: a grey would pass any white-preserving matrix
    const auto info = [&](const char* name) { return ImageSource::open(dir.file(name))->info(); };
    EXPECT_TRUE(info("plain.png").colorspace_guessed);
    EXPECT_FALSE(info("srgb.png").colorspace_guessed);
    EXPECT_FALSE(info("linear.png").colorspace_guessed);
    // OpenImageIO reports "Rec709" for every PFM, which cannot say: a guess, not a warning.
    {
        std::ofstream pfm(dir.file("plain.pfm"), std::ios::binary);
        pfm << "PF\n8 4\n-1.0\n";
        const std::vector<float> texels(8 * 4 * 3, 0.5f);
        pfm.write(reinterpret_cast<const char*>(texels.data()), static_cast<std::streamsize>(texels.size() * sizeof(float)));
    }
    EXPECT_TRUE(info("plain.pfm").colorspace_guessed) << info("plain.pfm").colorspace;
    const test::ProcessResult pfm = test::run_shprobe({"bake", dir.file("plain.pfm"), "-o", "-"});
    EXPECT_EQ(pfm.exit_code, 0) << pfm.err;
    EXPECT_EQ(pfm.err, "");
    const ImageInfo exr = info("ap1.exr");
    ASSERT_TRUE(exr.chromaticities.has_value());
    EXPECT_FLOAT_EQ((*exr.chromaticities)[0], 0.713f);

    // The bake of the AP1-tagged map is the matrix applied to the coefficients of the same numbers
    // read as Rec.709 (the projection is linear).
    BakeOptions tagged = options_for(dir.file("ap1.exr"));
    BakeOptions as_is = options_for(dir.file("ap1.exr"));
    as_is.colour.input_space = "Linear Rec.709 (sRGB)";
    const BakeResult converted = bake(tagged), untouched = bake(as_is);
    EXPECT_EQ(converted.source.files[0].colour.name, "ACEScg");
    const M3 m = ap1_to_rec709();
    for (std::size_t i = 0; i < untouched.radiance.values.size(); ++i) {
        const RGB& u = untouched.radiance.values[i];
        const auto want = times(m, {u[0], u[1], u[2]});
        // The texels are converted in float: a few 1e-8 of the largest coefficient, within 1e-6 of it.
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(converted.radiance.values[i][c], want[c], 1e-6 * largest(untouched.radiance)) << i;
    }
}

// Every layout's reading path converts: a cross, a strip, an angular probe and six face files, each
// as an 8-bit sRGB PNG and as its float twin, bake to the same coefficients.
TEST(Colour, EveryLayoutConvertsItsTexels) {
    TempDir dir;
    const auto codes_of = [](int w, int h) {
        std::vector<unsigned char> codes(static_cast<std::size_t>(w) * h * 3);
        for (std::size_t i = 0; i < codes.size(); ++i) codes[i] = static_cast<unsigned char>((i * 37 + i / 3 * 11) % 256);
        return codes;
    };
    const auto twin_of = [](int w, int h, const std::vector<unsigned char>& codes) {
        Image im;
        im.width = w;
        im.height = h;
        for (unsigned char c : codes) im.texels.push_back(static_cast<float>(srgb_to_linear(c / 255.0)));
        return im;
    };
    struct Case {
        const char* name;
        int w, h;
        Layout layout;
    };
    for (const Case& c : {Case{"vcross", 48, 64, Layout::vcross}, Case{"hstrip", 96, 16, Layout::hstrip}, Case{"angular", 32, 32, Layout::angular}}) {
        const auto codes = codes_of(c.w, c.h);
        write_uint8(dir.file(std::string(c.name) + ".png"), c.w, c.h, codes);
        write_exr(dir.file(std::string(c.name) + ".exr"), twin_of(c.w, c.h, codes));
        BakeOptions png = options_for(dir.file(std::string(c.name) + ".png")), exr = options_for(dir.file(std::string(c.name) + ".exr"));
        png.layout = exr.layout = c.layout;
        png.threads = 2;
        const BakeResult a = bake(png), b = bake(exr);
        EXPECT_FALSE(a.source.files[0].conversion.empty()) << c.name;
        EXPECT_LE(test::max_abs_difference(a.radiance, b.radiance), 1e-6 * largest(b.radiance)) << c.name;
    }
    for (const char* face : {"px", "nx", "py", "ny", "pz", "nz"}) {
        const auto codes = codes_of(8, 8);
        write_uint8(dir.file(std::string("png_") + face + ".png"), 8, 8, codes);
        write_exr(dir.file(std::string("exr_") + face + ".exr"), twin_of(8, 8, codes));
    }
    BakeOptions png = options_for(dir.file("png_{face}.png")), exr = options_for(dir.file("exr_{face}.exr"));
    const BakeResult a = bake(png), b = bake(exr);
    ASSERT_EQ(a.source.files.size(), 6u);
    for (const SourceFile& f : a.source.files) EXPECT_EQ(f.colour.name, "sRGB - Texture") << f.path;
    EXPECT_LE(test::max_abs_difference(a.radiance, b.radiance), 1e-6 * largest(b.radiance));
}

TEST(Colour, AGreyMapIsConvertedAsRGBWithEqualChannels) {
    TempDir dir;
    Image grey = test::latlong_image(32, 16, [](const Vec3& d) { return RGB{1 + d.y, 1 + d.y, 1 + d.y}; });
    Image one;
    one.width = 32;
    one.height = 16;
    one.channels = 1;
    for (std::size_t i = 0; i < grey.texels.size(); i += 3) one.texels.push_back(grey.texels[i]);
    write_exr(dir.file("grey.exr"), one);
    write_exr(dir.file("rgb.exr"), grey);
    BakeOptions a = options_for(dir.file("grey.exr")), b = options_for(dir.file("rgb.exr"));
    a.colour.input_space = b.colour.input_space = "Linear Rec.2020";
    const BakeResult ga = bake(a), gb = bake(b);
    EXPECT_EQ(test::max_abs_difference(ga.radiance, gb.radiance), 0.0);
}

// A small configuration: a reference space and one that is twice it; the default working space is
// found by its alias lin_rec709.
const char* small_config = R"(ocio_profile_version: 2

roles:
  default: lin
  scene_linear: lin

displays:
  screen:
    - !<View> {name: Raw, colorspace: lin}

colorspaces:
  - !<ColorSpace>
    name: lin
    aliases: [lin_rec709]
    family: ""
    isdata: false

  - !<ColorSpace>
    name: twice
    isdata: false
    to_scene_reference: !<MatrixTransform> {matrix: [2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1]}
)";

TEST(Colour, AConfigFileFromTheFlagOrOCIO) {
    TempDir dir;
    test::write_image(dir.file("sky.exr"), test::sky(32, 16));
    {
        std::ofstream(dir.file("small.ocio")) << small_config;
    }
    const auto bake_cli = [&](std::vector<std::string> args) {
        args.insert(args.begin(), {"bake", dir.file("sky.exr"), "-o", "-"});
        return test::run_shprobe(args);
    };
    const test::ProcessResult plain = bake_cli({"--ocio-config", dir.file("small.ocio")});
    const test::ProcessResult twice = bake_cli({"--ocio-config", dir.file("small.ocio"), "--input-colorspace", "twice"});
    ASSERT_EQ(plain.exit_code, 0) << plain.err;
    ASSERT_EQ(twice.exit_code, 0) << twice.err;
    const nlohmann::json p = nlohmann::json::parse(plain.out), t = nlohmann::json::parse(twice.out);
    EXPECT_EQ(p["colorspace"]["name"], "lin");
    EXPECT_EQ(p["colorspace"]["config"]["origin"], "--ocio-config");
    EXPECT_EQ(p["colorspace"]["config"]["path"], dir.file("small.ocio"));
    EXPECT_EQ(p["colorspace"]["config"]["sha256"], sha256_file(dir.file("small.ocio")));
    EXPECT_EQ(t["colorspace"]["input"]["name"], "twice");
    // Doubling a float is exact, and so is the projection of doubled texels.
    for (std::size_t i = 0; i < 9; ++i)
        for (std::size_t c = 0; c < 3; ++c) EXPECT_EQ(t["radiance"][i][c].get<double>(), 2 * p["radiance"][i][c].get<double>());

    const test::ProcessResult unknown = bake_cli({"--ocio-config", dir.file("small.ocio"), "--colorspace", "ACEScg"});
    EXPECT_EQ(unknown.exit_code, 2);
    EXPECT_EQ(unknown.err, "shprobe: usage: --colorspace: unknown colour space \"ACEScg\" (known: lin, twice)\n");

    ::setenv("OCIO", dir.file("small.ocio").c_str(), 1);
    const test::ProcessResult env = bake_cli({"--input-colorspace", "twice"});
    ::setenv("OCIO", "", 1);
    const test::ProcessResult empty = bake_cli({});
    ::setenv("OCIO", dir.file("missing.ocio").c_str(), 1);
    const test::ProcessResult missing = bake_cli({});
    {
        std::ofstream(dir.file("bad.ocio")) << "ocio_profile_version: 2\ncolorspaces: 7\n";
    }
    ::setenv("OCIO", dir.file("bad.ocio").c_str(), 1);
    const test::ProcessResult bad = bake_cli({});
    ::unsetenv("OCIO");
    ASSERT_EQ(env.exit_code, 0) << env.err;
    const nlohmann::json e = nlohmann::json::parse(env.out);
    EXPECT_EQ(e["colorspace"]["config"]["origin"], "$OCIO");
    EXPECT_EQ(e["radiance"], t["radiance"]);
    ASSERT_EQ(empty.exit_code, 0) << empty.err;
    EXPECT_EQ(nlohmann::json::parse(empty.out)["colorspace"]["config"]["origin"], "built-in") << "an empty $OCIO is unset";
    EXPECT_EQ(missing.exit_code, 3);
    EXPECT_EQ(missing.err.rfind("shprobe: $OCIO: read: \"" + dir.file("missing.ocio") + "\": ", 0), 0u) << missing.err;
    EXPECT_EQ(bad.exit_code, 3);
    EXPECT_EQ(bad.err.rfind("shprobe: $OCIO: \"" + dir.file("bad.ocio") + "\": not a valid OpenColorIO configuration: ", 0), 0u) << bad.err;
    EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << "one line";
}

TEST(Colour, TheResultRecordsEverythingAndDoesNotDependOnThreads) {
    TempDir dir;
    const Image sky = test::sky(64, 32);
    std::vector<unsigned char> codes(sky.texels.size());
    for (std::size_t i = 0; i < codes.size(); ++i) codes[i] = static_cast<unsigned char>(std::lround(std::min(1.0f, sky.texels[i] / 4) * 255));
    write_uint8(dir.file("sky.png"), 64, 32, codes);
    std::string outs[2];
    for (int threads = 1; threads <= 2; ++threads) {
        const test::ProcessResult r = test::run_shprobe({"bake", dir.file("sky.png"), "--colorspace", "ACEScg", "--exposure", "-1", "--scale", "2.5",
                                                         "--threads", std::to_string(threads), "-o", "-"});
        ASSERT_EQ(r.exit_code, 0) << r.err;
        EXPECT_NE(r.err.find("warning: \"" + dir.file("sky.png") + "\": assumed sRGB-encoded (uint8 png without colour metadata)"), std::string::npos) << r.err;
        outs[threads - 1] = r.out;
    }
    EXPECT_EQ(outs[0], outs[1]);
    const nlohmann::json j = nlohmann::json::parse(outs[0]);
    const nlohmann::json& cs = j["colorspace"];
    EXPECT_EQ(cs["name"], "ACEScg");
    EXPECT_EQ(cs["origin"], "--colorspace");
    EXPECT_EQ(cs["converted"], true);
    EXPECT_EQ(cs["input"]["name"], "sRGB - Texture");
    EXPECT_EQ(cs["input"]["origin"], "default: integer data without colour metadata (uint8 png) is sRGB-encoded");
    EXPECT_NE(cs["input"]["transform"].get<std::string>().find("sRGB - Texture -> ACEScg"), std::string::npos);
    EXPECT_EQ(cs["exposure"], -1.0);
    EXPECT_EQ(cs["scale"], 2.5);
    EXPECT_EQ(cs["factor"], 1.25);
    EXPECT_EQ(cs["config"]["origin"], "built-in");
    EXPECT_EQ(cs["config"]["ocio_version"], ocio_version());
    EXPECT_EQ(j["source"]["files"][0]["colorspace"]["name"], "sRGB - Texture");
    const nlohmann::json& opt = j["options"]["colour"];
    EXPECT_EQ(opt["colorspace"], "ACEScg");
    EXPECT_EQ(opt["input_colorspace"], nullptr);
    EXPECT_EQ(opt["exposure"], -1.0);
    EXPECT_EQ(opt["scale"], 2.5);
}

TEST(Colour, DisplayProcessorIsTheSrgbCurveOfExposedLinearRec709Clamped) {
    const DisplayProcessor d(ColourConfig::builtin(), "Linear Rec.709 (sRGB)", 1.0);
    EXPECT_EQ(d.display(), "sRGB - Display");
    EXPECT_EQ(d.view(), "Un-tone-mapped");
    float px[12] = {0.09f, 0.09f, 0.09f, 0.25f, 0.01f, 0.002f, 3.0f, -1.0f, 0.5f, 0, 0, 0};
    const float in[12] = {0.09f, 0.09f, 0.09f, 0.25f, 0.01f, 0.002f, 3.0f, -1.0f, 0.5f, 0, 0, 0};
    d.apply(px, 4);
    // The inverse of the curve above (continuous sRGB), of 2^1 · x, in [0, 1].
    const auto encode = [](double lin) {
        const double g = 2.4, a = 0.055, vb = a / (g - 1), lb = std::pow((vb + a) / (1 + a), g);
        const double v = lin >= lb ? (1 + a) * std::pow(lin, 1 / g) - a : lin * vb / lb;
        return std::clamp(v, 0.0, 1.0);
    };
    // Through ACES2065-1 and CIE XYZ and back in float: 2e-5 of a code value (1/255 is 4e-3; float rounding is a few 1e-8).
    for (int i = 0; i < 12; ++i) EXPECT_NEAR(px[i], encode(2.0 * in[i]), 2e-5) << i;
    EXPECT_THROW(DisplayProcessor(ColourConfig::builtin(), "Linear Rec.709 (sRGB)", 0, "sRGB - Display", "Nope"), Error);
}

}  // namespace
}  // namespace shprobe
