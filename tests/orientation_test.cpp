// The TIFF/EXIF Orientation tag through the OpenImageIO module: mirrors applied exactly, transposes
// refused. Files are written with OpenImageIO's TIFF writer, the tag set as an attribute.
#include <shprobe/error.h>
#include <shprobe/image_source.h>

#include <OpenImageIO/imageio.h>

#include <gtest/gtest.h>

#include <filesystem>

#include "support.h"

namespace shprobe {
namespace {

// Writes `image` as a float TIFF (tiled when tile > 0) carrying the Orientation tag (none when 0).
void write_oriented_tiff(const std::string& path, const test::Image& image, int orientation, int tile) {
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(image.width, image.height, image.channels, OIIO::TypeFloat);
    if (tile > 0) spec.tile_width = spec.tile_height = tile;
    if (orientation > 0) spec.attribute("Orientation", orientation);
    ASSERT_TRUE(out && out->open(path, spec) && out->write_image(OIIO::TypeFloat, image.texels.data()) && out->close()) << path;
}

// The picture that the stored image with orientation 1-4 describes, by the tag's definition (TIFF 6.0:
// 2 = row 0 at the top, column 0 at the right; 3 = at the bottom and the right; 4 = at the bottom and the left).
test::Image picture_of(const test::Image& stored, int orientation) {
    test::Image p = stored;
    const bool columns = orientation == 2 || orientation == 3, rows = orientation == 3 || orientation == 4;
    for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x)
            for (int c = 0; c < p.channels; ++c)
                p.at(x, y, c) = stored.at(columns ? p.width - 1 - x : x, rows ? p.height - 1 - y : y, c);
    return p;
}

// A map no mirror leaves alone: every texel distinct.
test::Image asymmetric(int width, int height) {
    test::Image im{width, height, 3, {}};
    im.texels.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3);
    for (std::size_t i = 0; i < im.texels.size(); ++i) im.texels[i] = 0.25f + static_cast<float>((i * 7919) % 1009) / 101.0f;
    return im;
}

// Every texel of the file, read band by band, top row first.
std::vector<float> read_all(const std::string& path, std::size_t band_bytes) {
    ReadOptions o;
    o.band_bytes = band_bytes;
    auto src = ImageSource::open(path, o);
    std::vector<float> all, buf;
    for (int k = 0; k < src->band_count(); ++k) {
        const RowBand b = src->read_band(k, buf);
        for (int r = 0; r < b.rows; ++r)
            all.insert(all.end(), b.data + static_cast<std::size_t>(r) * b.row_stride,
                       b.data + static_cast<std::size_t>(r) * b.row_stride + static_cast<std::size_t>(b.end_column - b.first_column) * 3);
    }
    return all;
}

TEST(OiioModule, MirroringOrientationsAreAppliedExactlyInEveryBand) {
    test::TempDir dir;
    const test::Image stored = asymmetric(64, 48);
    for (int tile : {0, 16})
        for (int o = 1; o <= 4; ++o) {
            SCOPED_TRACE("orientation " + std::to_string(o) + ", tile " + std::to_string(tile));
            const std::string path = dir.file("o" + std::to_string(o) + "t" + std::to_string(tile) + ".tif");
            write_oriented_tiff(path, stored, o, tile);
            // 5 rows a band (16 when tiled): the bands do not split the image evenly.
            const std::vector<float> texels = read_all(path, 64 * 3 * sizeof(float) * 5);
            EXPECT_EQ(texels, picture_of(stored, o).texels);  // bit for bit: a mirror moves texels, nothing else
            EXPECT_EQ(ImageSource::open(path)->info().orientation, o);
        }
}

// A bake of the tagged file equals a bake of the picture, untagged, coefficient for coefficient; the
// result records the orientation applied and -v names it.
TEST(OiioModule, AnOrientedTiffBakesLikeItsUprightPicture) {
    test::TempDir dir;
    const test::Image stored = asymmetric(64, 32);
    write_oriented_tiff(dir.file("upright.tif"), picture_of(stored, 4), 0, 0);
    write_oriented_tiff(dir.file("tagged.tif"), stored, 4, 0);
    const test::ProcessResult a = test::run_shprobe({"bake", dir.file("upright.tif"), "-o", dir.file("a.json"), "-q"});
    const test::ProcessResult b = test::run_shprobe({"bake", dir.file("tagged.tif"), "-o", dir.file("b.json"), "-v"});
    ASSERT_EQ(a.exit_code, 0) << a.err;
    ASSERT_EQ(b.exit_code, 0) << b.err;
    const nlohmann::json ja = test::read_json_file(dir.file("a.json")), jb = test::read_json_file(dir.file("b.json"));
    EXPECT_EQ(ja["radiance"], jb["radiance"]);
    EXPECT_FALSE(ja["source"]["files"][0].contains("orientation"));
    EXPECT_EQ(jb["source"]["files"][0]["orientation"], 4);
    EXPECT_NE(b.err.find("read: " + quote(dir.file("tagged.tif")) + ": Orientation 4 applied (rows mirrored)\n"), std::string::npos) << b.err;
}

TEST(OiioModule, TransposingOrientationsAreRefusedNamingTheTag) {
    test::TempDir dir;
    for (int o = 5; o <= 8; ++o) {
        const std::string path = dir.file("o" + std::to_string(o) + ".tif");
        write_oriented_tiff(path, asymmetric(16, 8), o, 0);
        const test::ProcessResult r = test::run_shprobe({"bake", path, "-o", dir.file("r.json")});
        EXPECT_EQ(r.exit_code, static_cast<int>(ExitCode::bad_input)) << r.err;
        EXPECT_EQ(r.err.rfind("shprobe: read: " + quote(path) + ": the Orientation tag is " + std::to_string(o) + " (", 0), 0u) << r.err;
        EXPECT_NE(r.err.find("it applies orientations 1-4"), std::string::npos) << r.err;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
        EXPECT_FALSE(std::filesystem::exists(dir.file("r.json")));
    }
}

}  // namespace
}  // namespace shprobe
