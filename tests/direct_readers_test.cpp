// The direct Radiance and PFM readers: the resolution string's eight orientations, the three
// scanline encodings, the header's EXPOSURE and COLORCORR, PFM's byte orders, scale and grey maps,
// bands in any order, and the texels against OpenImageIO's own decode of the same file (the
// independent reference: bit for bit).
#include <shprobe/error.h>
#include <shprobe/image_source.h>

#include <OpenImageIO/imageio.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <random>

#include "pfm.h"
#include "radiance.h"
#include "support.h"

namespace shprobe {
namespace {

using radiance::Orientation;
using radiance::parse_resolution;

// Each orientation's stored position of the picture's top-left, top-right and bottom-left texels for
// a picture 3 wide and 2 high, read off the format's definition: the first axis is the slow one,
// + runs left to right (X) or bottom to top (Y).
TEST(RadianceOrientation, TheEightResolutionStringsPlaceTheCornersAsTheFormatSays) {
    struct Case {
        const char* line;
        std::pair<int, int> top_left, top_right, bottom_left;
    };
    const Case cases[] = {
        {"-Y 2 +X 3", {0, 0}, {0, 2}, {1, 0}},  // the standard: scanlines top to bottom, left to right
        {"-Y 2 -X 3", {0, 2}, {0, 0}, {1, 2}},  // mirrored left to right
        {"+Y 2 +X 3", {1, 0}, {1, 2}, {0, 0}},  // bottom scanline first
        {"+Y 2 -X 3", {1, 2}, {1, 0}, {0, 2}},  // turned half a turn
        {"+X 3 -Y 2", {0, 0}, {2, 0}, {0, 1}},  // scanlines are columns from the left, top to bottom
        {"+X 3 +Y 2", {0, 1}, {2, 1}, {0, 0}},
        {"-X 3 -Y 2", {2, 0}, {0, 0}, {2, 1}},
        {"-X 3 +Y 2", {2, 1}, {0, 1}, {2, 0}},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.line);
        const std::optional<Orientation> o = parse_resolution(std::string(c.line) + "\n");
        ASSERT_TRUE(o);
        EXPECT_EQ(o->width, 3);
        EXPECT_EQ(o->height, 2);
        EXPECT_EQ(o->standard(), std::string(c.line) == "-Y 2 +X 3");
        EXPECT_EQ(o->stored(0, 0), c.top_left);
        EXPECT_EQ(o->stored(0, 2), c.top_right);
        EXPECT_EQ(o->stored(1, 0), c.bottom_left);
        // Every stored texel is one picture texel.
        std::vector<int> seen(6, 0);
        for (int r = 0; r < 2; ++r)
            for (int x = 0; x < 3; ++x) {
                const auto [s, i] = o->stored(r, x);
                ASSERT_TRUE(s >= 0 && s < o->scanlines && i >= 0 && i < o->scanline_length);
                ++seen[static_cast<std::size_t>(s * o->scanline_length + i)];
            }
        EXPECT_EQ(seen, std::vector<int>(6, 1));
    }
}

TEST(RadianceOrientation, AnythingElseIsNotAResolutionLine) {
    for (const char* bad : {"", "-Y 2", "-Y 2 +Y 3", "-X 2 +X 3", "Y 2 +X 3", "-Y 2 +X", "-Y 2 +X 3 4", "-Y -2 +X 3", "-Y 2 +Z 3",
                            "-Y 99999999999 +X 3", "-Y 2+X 3", "-Y two +X 3"}) {
        SCOPED_TRACE(bad);
        EXPECT_FALSE(parse_resolution(bad));
    }
    EXPECT_TRUE(parse_resolution("-Y 2 +X 3\r\n"));
}

// RGBE texels of a test picture: mantissas 3-255 and a spread of exponents, some texels black. (A
// texel 1 1 1 n is a repeat in a flat scanline, and one starting 2 2 starts a run-length-encoded one:
// the format's own ambiguities, kept out of the picture.)
std::vector<std::uint8_t> picture_rgbe(int w, int h, unsigned seed) {
    std::mt19937 rng(seed);
    std::vector<std::uint8_t> p(4 * static_cast<std::size_t>(w) * h);
    for (std::size_t i = 0; i < p.size(); i += 4) {
        const bool black = rng() % 17 == 0;
        for (int c = 0; c < 3; ++c) p[i + c] = static_cast<std::uint8_t>(3 + rng() % 253);
        // Runs of equal texels now and then, so that run-length encoding has runs to make.
        if (i >= 4 && rng() % 3 == 0) std::copy(p.begin() + static_cast<std::ptrdiff_t>(i - 4), p.begin() + static_cast<std::ptrdiff_t>(i), p.begin() + static_cast<std::ptrdiff_t>(i));
        else p[i + 3] = black ? 0 : static_cast<std::uint8_t>(100 + rng() % 60);
    }
    return p;
}

enum class Encoding { flat, rle, old_rle };

// One scanline of RGBE texels encoded as the format allows (an encoder of the test's own).
std::string encode(const std::vector<std::uint8_t>& t, Encoding e) {
    const std::size_t n = t.size() / 4;
    std::string out;
    if (e == Encoding::flat) return std::string(t.begin(), t.end());
    if (e == Encoding::old_rle) {
        for (std::size_t i = 0; i < n;) {
            std::size_t run = 1;
            while (i + run < n && run < 256 && std::equal(t.begin() + 4 * i, t.begin() + 4 * i + 4, t.begin() + 4 * (i + run))) ++run;
            out.append(reinterpret_cast<const char*>(&t[4 * i]), 4);
            if (run > 1) out += std::string{'\x01', '\x01', '\x01', static_cast<char>(run - 1)};
            i += run;
        }
        return out;
    }
    out += std::string{'\x02', '\x02', static_cast<char>(n >> 8), static_cast<char>(n & 0xff)};
    for (int c = 0; c < 4; ++c) {
        for (std::size_t i = 0; i < n;) {
            std::size_t run = 1;
            while (i + run < n && run < 127 && t[4 * (i + run) + c] == t[4 * i + c]) ++run;
            if (run >= 3) {
                out += static_cast<char>(128 + run);
                out += static_cast<char>(t[4 * i + c]);
                i += run;
                continue;
            }
            std::size_t lit = 0;
            while (i + lit < n && lit < 128) {
                std::size_t r = 1;
                while (i + lit + r < n && r < 3 && t[4 * (i + lit + r) + c] == t[4 * (i + lit) + c]) ++r;
                if (r >= 3) break;
                ++lit;
            }
            out += static_cast<char>(lit);
            for (std::size_t k = 0; k < lit; ++k) out += static_cast<char>(t[4 * (i + k) + c]);
            i += lit;
        }
    }
    return out;
}

// The picture (w × h RGBE texels, top row first) written in the orientation `resolution`, its
// scanlines in encoding e.
std::string radiance_file(const std::vector<std::uint8_t>& picture, int w, int h, const std::string& resolution, Encoding e,
                          const std::string& header_lines = "") {
    const Orientation o = *parse_resolution(resolution);
    EXPECT_EQ(o.width, w);
    EXPECT_EQ(o.height, h);
    std::vector<std::vector<std::uint8_t>> stored(static_cast<std::size_t>(o.scanlines),
                                                  std::vector<std::uint8_t>(4 * static_cast<std::size_t>(o.scanline_length)));
    for (int r = 0; r < h; ++r)
        for (int x = 0; x < w; ++x) {
            const auto [s, i] = o.stored(r, x);
            std::copy_n(&picture[4 * (static_cast<std::size_t>(r) * w + x)], 4, &stored[static_cast<std::size_t>(s)][4 * static_cast<std::size_t>(i)]);
        }
    std::string file = "#?RADIANCE\n" + header_lines + "FORMAT=32-bit_rle_rgbe\n\n" + resolution + "\n";
    for (const auto& s : stored) file += encode(s, e);
    return file;
}

void write_bytes(const std::string& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary) << bytes;
}

std::vector<float> read_all(const std::string& path, const ReadOptions& options = {}, bool backwards = false) {
    auto src = ImageSource::open(path, options);
    const ImageInfo& info = src->info();
    std::vector<float> all(3 * static_cast<std::size_t>(info.width) * info.height);
    std::vector<float> buffer;
    for (int j = 0; j < src->band_count(); ++j) {
        const int k = backwards ? src->band_count() - 1 - j : j;
        const RowBand b = src->read_band(k, buffer);
        EXPECT_EQ(b.channels, 3);
        for (int r = 0; r < b.rows; ++r)
            std::copy_n(b.data + r * b.row_stride, 3 * static_cast<std::size_t>(info.width),
                        all.data() + 3 * static_cast<std::size_t>(b.first_row + r) * info.width);
    }
    return all;
}

// Reading the file fails with bad input and a message holding `message`.
void expect_refused(const std::string& path, const std::string& message) {
    try {
        read_all(path);
        ADD_FAILURE() << "read";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
}

// OpenImageIO's decode of the file (which reads the stored order as is).
std::vector<float> oiio_read(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << OIIO::geterror();
    const OIIO::ImageSpec& spec = in->spec();
    std::vector<float> all(3 * static_cast<std::size_t>(spec.width) * spec.height);
    EXPECT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeFloat, all.data()));
    return all;
}

TEST(RadianceReader, EveryEncodingAndOrientationGivesOpenImageIOsTexelsOfTheStandardFile) {
    test::TempDir dir;
    const int w = 40, h = 20;  // RLE needs 8..32767 texels a scanline; an x-major file's are 20 long
    const std::vector<std::uint8_t> picture = picture_rgbe(w, h, 7);
    const std::string standard = dir.file("standard.hdr");
    write_bytes(standard, radiance_file(picture, w, h, "-Y 20 +X 40", Encoding::flat));
    const std::vector<float> expected = oiio_read(standard);
    const char* orientations[] = {"-Y 20 +X 40", "-Y 20 -X 40", "+Y 20 +X 40", "+Y 20 -X 40",
                                  "+X 40 -Y 20", "+X 40 +Y 20", "-X 40 -Y 20", "-X 40 +Y 20"};
    for (const char* o : orientations)
        for (Encoding e : {Encoding::flat, Encoding::rle, Encoding::old_rle}) {
            SCOPED_TRACE(std::string(o) + " encoding " + std::to_string(static_cast<int>(e)));
            const std::string path = dir.file("m.hdr");
            write_bytes(path, radiance_file(picture, w, h, o, e));
            ReadOptions small;
            small.band_bytes = 3 * sizeof(float) * w * 3;  // bands of 3 rows: several, the last one short
            for (int threads : {1, 2}) {
                small.threads = threads;
                const std::vector<float> got = read_all(path, small);
                ASSERT_EQ(got.size(), expected.size());
                EXPECT_EQ(std::memcmp(got.data(), expected.data(), got.size() * sizeof(float)), 0);
                // Bands asked for in any order: the same texels.
                EXPECT_EQ(read_all(path, small, true), got);
            }
        }
}

TEST(RadianceReader, AMapWrittenByOpenImageIOReadsBackBitForBit) {
    test::TempDir dir;
    const std::string path = dir.file("sky.hdr");
    test::write_image(path, test::sky(300, 150));  // OpenImageIO writes run-length-encoded scanlines
    auto src = ImageSource::open(path);
    EXPECT_EQ(src->info().format, "hdr");
    EXPECT_EQ(src->info().pixel_type, "float");
    EXPECT_EQ(src->info().colorspace, "linear");
    const std::vector<float> want = oiio_read(path), got = read_all(path);
    ASSERT_EQ(got.size(), want.size());
    EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(float)), 0);
}

TEST(RadianceReader, ExposureAndColorcorrAreDividedOutAndRecorded) {
    test::TempDir dir;
    const int w = 16, h = 8;
    const std::vector<std::uint8_t> picture = picture_rgbe(w, h, 3);
    write_bytes(dir.file("plain.hdr"), radiance_file(picture, w, h, "-Y 8 +X 16", Encoding::rle));
    write_bytes(dir.file("exposed.hdr"),
                radiance_file(picture, w, h, "-Y 8 +X 16", Encoding::rle, "EXPOSURE=2\nCOLORCORR=1 0.5 4\nEXPOSURE=4\n"));
    const std::vector<float> plain = read_all(dir.file("plain.hdr")), exposed = read_all(dir.file("exposed.hdr"));
    // Each channel divided by 2·4 and by its COLORCORR factor: exact in float (powers of two).
    const float divide[3] = {8, 4, 32};
    for (std::size_t i = 0; i < plain.size(); ++i) ASSERT_EQ(exposed[i], plain[i] / divide[i % 3]) << i;
    auto src = ImageSource::open(dir.file("exposed.hdr"));
    EXPECT_EQ(src->info().decode_scale, (std::array<double, 3>{0.125, 0.25, 1.0 / 32}));
    EXPECT_EQ(src->info().decode_scale_origin, "EXPOSURE=2, COLORCORR=1 0.5 4, EXPOSURE=4");
    // The result says so.
    const test::ProcessResult r = test::run_shprobe({"bake", dir.file("exposed.hdr"), "-o", dir.file("e.json"), "--layout", "latlong"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json file = test::read_json_file(dir.file("e.json")).at("source").at("files").at(0);
    EXPECT_EQ(file.at("decode_scale").at("from"), "EXPOSURE=2, COLORCORR=1 0.5 4, EXPOSURE=4");
    EXPECT_EQ(file.at("decode_scale").at("rgb"), nlohmann::json::parse("[0.125, 0.25, 0.03125]"));
}

TEST(RadianceReader, BadHeadersAndScanlinesAreRefusedNamingWhere) {
    test::TempDir dir;
    const std::vector<std::uint8_t> picture = picture_rgbe(16, 8, 5);
    const std::string good = radiance_file(picture, 16, 8, "-Y 8 +X 16", Encoding::rle);
    struct Case {
        std::string name, bytes, message;
    };
    const std::vector<Case> cases = {
        {"truncated", good.substr(0, good.size() - 20), "rows 0-7: scanline 7: truncated: the file ends at byte " + std::to_string(good.size() - 20)},
        {"xyze", "#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 8 +X 16\n", "FORMAT=32-bit_rle_xyze (CIE XYZ texels) is not read"},
        {"other format", "#?RADIANCE\nFORMAT=rgb\n\n-Y 8 +X 16\n", "\"FORMAT=rgb\" is not a format shprobe reads"},
        {"endless header", "#?RADIANCE\n" + std::string(70000, 'x'), "header: no end within its first 64 KiB"},
        {"bad colorcorr", "#?RADIANCE\nCOLORCORR=1 1\n\n-Y 8 +X 16\n", "\"COLORCORR=1 1\": COLORCORR must be three positive numbers"},
        {"no signature", std::string("#!RADIANCE\n\n-Y 8 +X 16\n"), ""},  // not a Radiance file: OpenImageIO's
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const std::string path = dir.file("bad.hdr");
        write_bytes(path, c.bytes);
        if (c.message.empty()) {
            EXPECT_FALSE(radiance::is_radiance_file(path));
            continue;
        }
        expect_refused(path, c.message);
    }
}

// A PFM file of the given texels (picture rows top first), stored bottom up in the byte order the
// scale's sign says.
std::string pfm_file(const std::vector<float>& picture, int w, int h, int channels, const std::string& scale, const std::string& header_gap = "\n") {
    const bool little = scale[0] == '-';
    std::string out = std::string(channels == 3 ? "PF" : "Pf") + header_gap + std::to_string(w) + " " + std::to_string(h) + header_gap + scale + "\n";
    for (int r = h - 1; r >= 0; --r)
        for (int i = 0; i < w * channels; ++i) {
            std::uint32_t u;
            std::memcpy(&u, &picture[static_cast<std::size_t>(r) * w * channels + i], 4);
            for (int b = 0; b < 4; ++b) out += static_cast<char>(little ? (u >> (8 * b)) & 0xff : (u >> (8 * (3 - b))) & 0xff);
        }
    return out;
}

std::vector<float> random_floats(std::size_t n, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 40.0f);
    std::vector<float> v(n);
    for (float& x : v) x = u(rng);
    return v;
}

TEST(PfmReader, BothByteOrdersRgbAndGreyGiveOpenImageIOsTexels) {
    test::TempDir dir;
    const int w = 24, h = 13;
    for (int channels : {3, 1}) {
        const std::vector<float> picture = random_floats(static_cast<std::size_t>(w) * h * channels, 11u + channels);
        for (const char* scale : {"-1.0", "1.0", "-2.5", "4"}) {
            SCOPED_TRACE(std::to_string(channels) + " channels, scale " + scale);
            const std::string path = dir.file("m.pfm");
            write_bytes(path, pfm_file(picture, w, h, channels, scale, std::string(scale) == "4" ? "\n# a comment\n" : "\n"));
            ASSERT_TRUE(pfm::is_pfm_file(path));
            std::vector<float> want(picture.size());
            {
                auto in = OIIO::ImageInput::open(path);
                ASSERT_TRUE(in) << OIIO::geterror();
                ASSERT_EQ(in->spec().nchannels, channels);
                ASSERT_TRUE(in->read_image(0, 0, 0, channels, OIIO::TypeFloat, want.data()));
            }
            ReadOptions small;
            small.band_bytes = sizeof(float) * channels * w * 4;
            for (int threads : {1, 2}) {
                small.threads = threads;
                auto src = ImageSource::open(path, small);
                EXPECT_EQ(src->info().format, "pnm");
                EXPECT_EQ(src->info().channels_used.size(), static_cast<std::size_t>(channels));
                std::vector<float> got(picture.size()), buffer;
                for (int j = 0; j < src->band_count(); ++j) {
                    const int k = threads == 1 ? j : src->band_count() - 1 - j;  // any order
                    const RowBand b = src->read_band(k, buffer);
                    ASSERT_EQ(b.channels, channels);
                    for (int r = 0; r < b.rows; ++r)
                        std::copy_n(b.data + r * b.row_stride, static_cast<std::size_t>(w) * channels,
                                    got.data() + static_cast<std::size_t>(b.first_row + r) * w * channels);
                }
                EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(float)), 0);
                // |scale| is applied, as OpenImageIO applies it, and recorded.
                const float s = std::fabs(std::stof(scale));
                EXPECT_EQ(got[5], s * picture[5]);
                EXPECT_EQ(src->info().decode_scale_origin.empty(), s == 1.0f);
            }
        }
    }
}

TEST(PfmReader, BadHeadersAreRefusedNamingTheField) {
    test::TempDir dir;
    const std::vector<float> picture = random_floats(8 * 4 * 3, 2);
    const std::string good = pfm_file(picture, 8, 4, 3, "-1.0");
    struct Case {
        std::string name, bytes, message;
    };
    const std::vector<Case> cases = {
        {"zero scale", pfm_file(picture, 8, 4, 3, "0"), "header: the scale \"0\" is not a non-zero number"},
        {"nan scale", pfm_file(picture, 8, 4, 3, "nan"), "header: the scale \"nan\" is not a non-zero number"},
        {"bad width", "PF\n8x 4\n-1\n", "header: the width \"8x\" is not a size"},
        {"no scale", "PF\n8 4\n", "header: the file ends (at byte 7) inside the header, at its scale"},
        {"endless header", "PF\n8 4\n" + std::string(5000, '#'), "header: no scale within its first 4096 bytes"},
        {"truncated", good.substr(0, good.size() - 4), "rows 0-3: truncated: the file ends at byte " + std::to_string(good.size() - 4)},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const std::string path = dir.file("bad.pfm");
        write_bytes(path, c.bytes);
        expect_refused(path, c.message);
    }
}

}  // namespace
}  // namespace shprobe
