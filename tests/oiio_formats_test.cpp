// The formats read through the OpenImageIO module: each one on the list read from a real file written
// by OpenImageIO, every other one refused by name (whatever the file is called), and nothing that a
// library under OpenImageIO prints reaching the console beside shprobe's own line.
#include "support.h"

#include <shprobe/error.h>
#include <shprobe/image_source.h>

#include <OpenImageIO/imageio.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace shprobe {
namespace {

const std::string formats_read = "shprobe reads OpenEXR, Radiance .hdr, PFM, TIFF, PNG and JPEG";

// A 16×8 RGB image in `type`, written by OpenImageIO's own writer for the file's extension.
void write_with_oiio(const std::string& path, OIIO::TypeDesc type) {
    const int w = 16, h = 8;
    std::vector<float> px(static_cast<std::size_t>(w * h * 3));
    for (std::size_t i = 0; i < px.size(); ++i) px[i] = static_cast<float>((i * 37) % 101) / 100.0f;
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out) << OIIO::geterror();
    ASSERT_TRUE(out->open(path, OIIO::ImageSpec(w, h, 3, type))) << out->geterror();
    ASSERT_TRUE(out->write_image(OIIO::TypeFloat, px.data())) << out->geterror();
    ASSERT_TRUE(out->close());
}

// Every texel of `path` as ImageSource reads it, and as OpenImageIO's own reader gives it.
void expect_texels_of_openimageio(const std::string& path) {
    std::vector<float> want;
    {
        auto in = OIIO::ImageInput::open(path);
        ASSERT_TRUE(in) << OIIO::geterror();
        want.resize(static_cast<std::size_t>(in->spec().image_pixels()) * 3);
        ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeFloat, want.data()));
    }
    auto src = ImageSource::open(path);
    std::vector<float> got(want.size()), buffer;
    for (int k = 0; k < src->band_count(); ++k) {
        const RowBand b = src->read_band(k, buffer);
        ASSERT_EQ(b.channels, 3);
        for (int r = 0; r < b.rows; ++r)
            std::copy_n(b.data + r * b.row_stride, 16 * 3, got.data() + static_cast<std::size_t>(b.first_row + r) * 16 * 3);
    }
    EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(float)), 0);
}

TEST(OiioModule, ReadsEachFormatOfTheList) {
    test::TempDir dir;
    struct Case {
        const char* file;
        OIIO::TypeDesc type;
        const char* format;
    };
    for (const Case& c : {Case{"sky.tif", OIIO::TypeFloat, "tiff"}, Case{"sky16.tif", OIIO::TypeUInt16, "tiff"},
                          Case{"sky.png", OIIO::TypeUInt8, "png"}, Case{"sky.jpg", OIIO::TypeUInt8, "jpeg"}}) {
        SCOPED_TRACE(c.file);
        const std::string path = dir.file(c.file);
        write_with_oiio(path, c.type);
        EXPECT_EQ(ImageSource::open(path)->info().format, c.format);
        expect_texels_of_openimageio(path);
        const test::ProcessResult r = test::run_shprobe({"bake", path, "-o", dir.file("r.json"), "-q"});
        EXPECT_EQ(r.exit_code, 0) << r.err;
        EXPECT_EQ(r.out, "");
    }
    // The name decides nothing: a TIFF called .bmp is read as a TIFF.
    write_with_oiio(dir.file("tiff.tif"), OIIO::TypeFloat);
    std::filesystem::rename(dir.file("tiff.tif"), dir.file("tiff.bmp"));
    EXPECT_EQ(ImageSource::open(dir.file("tiff.bmp"))->info().format, "tiff");
}

// Files OpenImageIO would read in formats off the list are refused by the name of the format, in
// one line with exit 3, also under another format's extension.
TEST(OiioModule, RefusesOtherFormatsByName) {
    test::TempDir dir;
    struct Case {
        const char* written;
        const char* named;
        const char* format;
    };
    for (const Case& c : {Case{"a.bmp", "a.bmp", "BMP"}, Case{"b.bmp", "b.png", "BMP"}, Case{"c.tga", "c.tga", "Targa"},
                          Case{"d.ppm", "d.ppm", "PNM"}, Case{"e.tga", "e.jpg", "Targa"}}) {
        SCOPED_TRACE(c.named);
        write_with_oiio(dir.file(c.written), OIIO::TypeUInt8);
        if (std::string(c.written) != c.named) std::filesystem::rename(dir.file(c.written), dir.file(c.named));
        const std::string path = dir.file(c.named);
        const test::ProcessResult r = test::run_shprobe({"bake", path, "-o", dir.file("r.json")});
        EXPECT_EQ(r.exit_code, 3);
        EXPECT_EQ(r.err, "shprobe: read: " + quote(path) + ": " + c.format + " files are not read (" + formats_read + ")\n");
        EXPECT_EQ(r.out, "");
        EXPECT_FALSE(std::filesystem::exists(dir.file("r.json")));
    }
}

std::string be32(std::uint32_t v) {
    return {static_cast<char>(v >> 24), static_cast<char>((v >> 16) & 0xff), static_cast<char>((v >> 8) & 0xff), static_cast<char>(v & 0xff)};
}

// The PNG chunk CRC (ISO 3309, as the PNG specification's sample code computes it), written here.
std::uint32_t png_crc(const std::string& bytes) {
    std::uint32_t c = 0xffffffffu;
    for (unsigned char b : bytes) {
        c ^= b;
        for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xedb88320u ^ (c >> 1) : c >> 1;
    }
    return c ^ 0xffffffffu;
}

std::string chunk(const std::string& type, const std::string& data) {
    return be32(static_cast<std::uint32_t>(data.size())) + type + data + be32(png_crc(type + data));
}

// A PNG whose every chunk and CRC is valid but whose zlib stream is not (libpng prints its error on
// stderr itself): one line on stderr, shprobe's, and nothing on stdout.
TEST(OiioModule, ACorruptZlibStreamInAPngWithValidCrcsIsOneLine) {
    test::TempDir dir;
    // The CRC of "IEND" is known: 0xAE426082.
    ASSERT_EQ(png_crc("IEND"), 0xae426082u);
    const std::string ihdr = be32(16) + be32(8) + std::string("\x08\x02\x00\x00\x00", 5);
    for (const std::string& idat : {std::string("\x78\x9c", 2) + std::string(16, '\xff'),        // deflate block type 3
                                    std::string("\x78\x9c\x63\x00\x00\x00\x01\x00\x01", 9),       // a valid stream that ends early
                                    std::string("\x78\x01", 2) + std::string(30, '\x00')}) {     // a bad zlib header check
        const std::string path = dir.file("bad.png");
        std::ofstream(path, std::ios::binary) << std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IDAT", idat) + chunk("IEND", "");
        const test::ProcessResult r = test::run_shprobe({"bake", path, "-o", dir.file("r.json"), "-q"});
        EXPECT_EQ(r.exit_code, 3) << r.err;
        EXPECT_EQ(r.err.rfind("shprobe: read: " + quote(path) + ": ", 0), 0u) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
        EXPECT_EQ(r.err.find("\n"), r.err.size() - 1) << r.err;
        EXPECT_EQ(r.out, "");
        EXPECT_FALSE(std::filesystem::exists(dir.file("r.json")));
    }
}

}  // namespace
}  // namespace shprobe
