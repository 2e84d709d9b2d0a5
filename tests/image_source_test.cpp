// Reading files in bands: formats, channels, tiles, data windows and the memory bound.
#include <shprobe/bake.h>
#include <shprobe/error.h>
#include <shprobe/image_source.h>

#include <OpenImageIO/imageio.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>

#include "support.h"

namespace shprobe {
namespace {

test::Image smooth(int w, int h) {
    return test::latlong_image(w, h, [](const Vec3& d) { return RGB{1 + d.x, 2 + d.y * d.z, 1.5 - 0.5 * d.z}; });
}

// Reads every band and compares it with the image that was written.
void expect_reads_back(const std::string& path, const test::Image& im, double tolerance) {
    auto src = ImageSource::open(path);
    ASSERT_EQ(src->info().width, im.width);
    ASSERT_EQ(src->info().height, im.height);
    std::vector<float> buf;
    int rows_seen = 0;
    for (int k = 0; k < src->band_count(); ++k) {
        const RowBand b = src->read_band(k, buf);
        ASSERT_EQ(b.channels, 3);
        for (int r = 0; r < b.rows; ++r)
            for (int x = b.first_column; x < b.end_column; ++x)
                for (int c = 0; c < 3; ++c) {
                    const float got = b.data[r * b.row_stride + (x - b.first_column) * 3 + c];
                    ASSERT_NEAR(got, im.at(x, b.first_row + r, c), tolerance);
                }
        rows_seen += b.rows;
    }
    EXPECT_EQ(rows_seen, im.height);
}

TEST(ImageSource, ReadsScanlineTiledHalfAndFloatExr) {
    test::TempDir dir;
    const test::Image im = smooth(128, 64);
    test::write_image(dir.file("zip.exr"), im, {"float", "zip", 0, {}});
    test::write_image(dir.file("piz.exr"), im, {"float", "piz", 0, {}});
    test::write_image(dir.file("tiled.exr"), im, {"half", "zip", 32, {}});
    test::write_image(dir.file("none.exr"), im, {"half", "none", 0, {}});
    expect_reads_back(dir.file("zip.exr"), im, 0);
    expect_reads_back(dir.file("piz.exr"), im, 0);
    expect_reads_back(dir.file("tiled.exr"), im, 2e-3);  // half: 11 bits of mantissa on values ≤ 3
    expect_reads_back(dir.file("none.exr"), im, 2e-3);
}

// PFM as the format defines it (OpenImageIO 2.4 has no PFM writer): a text header, then little-endian
// floats with the *bottom* row first — so reading it back also proves the rows are turned right way up.
void write_pfm(const std::string& path, const test::Image& im) {
    std::ofstream f(path, std::ios::binary);
    f << "PF\n" << im.width << " " << im.height << "\n-1.0\n";
    for (int y = im.height - 1; y >= 0; --y)
        f.write(reinterpret_cast<const char*>(im.texels.data() + static_cast<std::size_t>(y) * im.width * 3),
                static_cast<std::streamsize>(im.width * 3 * sizeof(float)));
}

TEST(ImageSource, ReadsHdrPfmAndTiff) {
    test::TempDir dir;
    const test::Image im = smooth(64, 32);
    write_pfm(dir.file("m.pfm"), im);
    test::write_image(dir.file("m.tif"), im, {"float", "none", 0, {}});
    test::write_image(dir.file("m.hdr"), im);
    expect_reads_back(dir.file("m.pfm"), im, 0);
    expect_reads_back(dir.file("m.tif"), im, 0);
    expect_reads_back(dir.file("m.hdr"), im, 3 * 1.0 / 128);  // RGBE: 8-bit mantissa per texel
}

// Only R, G, B are read, whatever else the file holds and in whatever order it stores them.
TEST(ImageSource, PicksRgbByNameAndIgnoresOtherChannels) {
    test::TempDir dir;
    const test::Image rgb = smooth(64, 32);
    test::Image extra;
    extra.width = 64;
    extra.height = 32;
    extra.channels = 6;
    extra.texels.resize(64 * 32 * 6);
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 64; ++x) {
            test::Image& e = extra;
            e.at(x, y, 0) = 7;  // A
            e.at(x, y, 1) = rgb.at(x, y, 2);  // B
            e.at(x, y, 2) = rgb.at(x, y, 1);  // G
            e.at(x, y, 3) = rgb.at(x, y, 0);  // R
            e.at(x, y, 4) = -5;  // Z
            e.at(x, y, 5) = 9;   // N.x
        }
    test::write_image(dir.file("aovs.exr"), extra, {"float", "zip", 0, {"A", "B", "G", "R", "Z", "N.x"}});
    auto src = ImageSource::open(dir.file("aovs.exr"));
    EXPECT_EQ(src->info().channels_used, (std::vector<std::string>{"R", "G", "B"}));
    expect_reads_back(dir.file("aovs.exr"), rgb, 0);
}

TEST(ImageSource, BandsAreBoundedAndAligned) {
    test::TempDir dir;
    const test::Image im = smooth(512, 256);
    test::write_image(dir.file("t.exr"), im, {"half", "zip", 64, {}});
    ReadOptions o;
    o.band_bytes = 512 * 3 * 4 * 10;  // about 10 rows
    auto src = ImageSource::open(dir.file("t.exr"), o);
    EXPECT_EQ(src->band_rows() % 64, 0);  // whole rows of tiles
    EXPECT_EQ(src->band_rows(), 64);
    test::write_image(dir.file("z.exr"), im, {"float", "zip", 0, {}});
    auto src2 = ImageSource::open(dir.file("z.exr"), o);
    EXPECT_EQ(src2->band_rows() % 16, 0);  // whole ZIP chunks
    EXPECT_LE(src2->band_rows(), 16);
}

TEST(ImageSource, RefusesABandBeyondTheMemoryBound) {
    test::TempDir dir;
    test::write_image(dir.file("wide.exr"), smooth(1024, 512), {"float", "zip", 0, {}});
    ReadOptions o;
    o.max_band_bytes = 1 << 16;
    try {
        ImageSource::open(dir.file("wide.exr"), o);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        EXPECT_NE(std::string(e.what()).find("more than the bound"), std::string::npos) << e.what();
    }
}

// A data window smaller than the display window: texels outside are black.
TEST(ImageSource, DataWindowInsideDisplayWindow) {
    test::TempDir dir;
    const std::string path = dir.file("window.exr");
    {
        auto out = OIIO::ImageOutput::create(path);
        OIIO::ImageSpec spec(20, 10, 3, OIIO::TypeFloat);
        spec.x = 5;
        spec.y = 3;
        spec.full_x = 0;
        spec.full_y = 0;
        spec.full_width = 64;
        spec.full_height = 32;
        std::vector<float> px(20 * 10 * 3, 1.0f);
        ASSERT_TRUE(out->open(path, spec));
        ASSERT_TRUE(out->write_image(OIIO::TypeFloat, px.data()));
        ASSERT_TRUE(out->close());
    }
    test::Image full = test::constant_image(64, 32, 0.0f);
    for (int y = 3; y < 13; ++y)
        for (int x = 5; x < 25; ++x)
            for (int c = 0; c < 3; ++c) full.at(x, y, c) = 1;
    BakeOptions o;
    o.inputs = {path};
    o.threads = 1;
    const BakeResult r = bake(o);
    const SHCoefficients want = project_latlong(full.texels.data(), 64, 32, 2);
    for (std::size_t i = 0; i < want.values.size(); ++i) EXPECT_NEAR(r.radiance.values[i][0], want.values[i][0], 1e-15);
}

// The display window costs no bytes, so the texels-per-byte bound does not catch a huge one: an 8x4
// data window in a 2^28 x 2^27 display window would make the lat-long projector allocate tables for
// 2^28 columns, and std::bad_alloc escape as an internal error. The side bound refuses it.
TEST(ImageSource, RefusesADisplayWindowBeyondTheSideBound) {
    test::TempDir dir;
    const std::string path = dir.file("huge_display.exr");
    {
        auto out = OIIO::ImageOutput::create(path);
        OIIO::ImageSpec spec(8, 4, 3, OIIO::TypeFloat);
        spec.full_width = 1 << 28;
        spec.full_height = 1 << 27;
        std::vector<float> px(8 * 4 * 3, 1.0f);
        ASSERT_TRUE(out->open(path, spec));
        ASSERT_TRUE(out->write_image(OIIO::TypeFloat, px.data()));
        ASSERT_TRUE(out->close());
    }
    BakeOptions o;
    o.inputs = {path};
    o.threads = 1;
    try {
        bake(o);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        EXPECT_EQ(std::string(e.what()), "read: " + quote(path) +
                                             ": the display window 268435456x134217728 is larger than shprobe's bound of 262144 texels a side");
    }
}

// OpenEXR 3.1 allocates what a header attribute's size field claims before reading it: this 60-byte
// file makes it clear 1.6 GB and take seconds before failing. shprobe walks the header first and
// names the attribute.
TEST(ImageSource, RefusesAnOpenExrAttributeLargerThanTheFile) {
    test::TempDir dir;
    const std::string path = dir.file("claims.exr");
    std::string bytes("v/1\x01\x02\x00\x00\x00" "capDate\0string\0" "\x13\x00\x64\x61", 27);
    bytes.resize(60, 'x');
    std::ofstream(path, std::ios::binary) << bytes;
    try {
        ImageSource::open(path);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        EXPECT_EQ(std::string(e.what()),
                  "read: " + quote(path) + ": OpenEXR header attribute \"capDate\" (string) claims 1633943571 bytes; the file holds 60");
    }
    // A well-formed file passes the walk, multi-part flag or not (the samples are single-part).
    EXPECT_NO_THROW(ImageSource::open(std::string(SHPROBE_SOURCE_DIR) + "/testdata/sample_sky.exr"));
}

// OpenEXR 3.1 allocates its decompression buffers for the data window while it opens a file, before
// shprobe sees the spec: a 611-byte RLE file claiming a 117440513x1297 window asks for 2.4 GB. The
// window bounds are applied while walking the header, with the same messages.
TEST(ImageSource, RefusesAnOpenExrDataWindowBeforeOpenExrAllocatesForIt) {
    test::TempDir dir;
    const std::string path = dir.file("wide.exr");
    test::write_image(path, test::constant_image(8, 4, 1.0f), {"half", "rle", 0, {}});
    // Rewrite the dataWindow's xmax in place: the file keeps its 8x4 texels.
    std::string bytes = test::read_text_file(path);
    const std::size_t at = bytes.find(std::string("dataWindow\0box2i\0", 17));
    ASSERT_NE(at, std::string::npos);
    const std::int32_t xmax = 117440512;
    std::memcpy(&bytes[at + 17 + 4 + 8], &xmax, 4);
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
    try {
        ImageSource::open(path);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        EXPECT_EQ(std::string(e.what()), "read: " + quote(path) + ": 117440513x4 is larger than shprobe's bound of 262144 texels a side");
    }
    // Within the side bound but far beyond what the bytes could hold.
    const std::int32_t xmax2 = 200000, ymax = 200000;
    std::memcpy(&bytes[at + 17 + 4 + 8], &xmax2, 4);
    std::memcpy(&bytes[at + 17 + 4 + 12], &ymax, 4);
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
    try {
        ImageSource::open(path);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()), "read: " + quote(path) + ": header claims 200001x200001 texels; the file holds " +
                                             std::to_string(bytes.size()) + " bytes");
    }
}

}  // namespace
}  // namespace shprobe
