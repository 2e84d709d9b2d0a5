// The OpenEXR reader (src/exr_source.cpp) against OpenImageIO's reader of the same files: every field
// of ImageInfo and every texel as OpenImageIO reports them, over files written here with OpenEXR
// (scanline and tiled, half and float, every compression, layers and extra channels, data windows,
// environment maps, chromaticities, MIP levels, several parts). And the OpenImageIO module: OpenEXR
// needs none, other formats say in one line when it is missing.
#include <shprobe/bake.h>
#include <shprobe/error.h>
#include <shprobe/image_source.h>

#include <OpenImageIO/imageio.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfMultiPartOutputFile.h>
#include <ImfOutputPart.h>
#include <ImfPartType.h>
#include <ImfStandardAttributes.h>
#include <ImfTiledOutputPart.h>
#include <Imath/half.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>

#include "image_reading.h"
#include "structure_files.h"
#include "support.h"

namespace shprobe {
namespace {

struct ExrPart {
    int width = 64, height = 32;
    Imath::Box2i data, display;  // empty: [0, width) × [0, height) for both
    std::vector<std::pair<std::string, Imf::PixelType>> channels = {{"R", Imf::FLOAT}, {"G", Imf::FLOAT}, {"B", Imf::FLOAT}};
    Imf::Compression compression = Imf::ZIP_COMPRESSION;
    std::optional<Imf::TileDescription> tiles;
    std::optional<Imf::Envmap> envmap;
    std::optional<Imf::Chromaticities> chromaticities;
};

// The value written for channel c of texel (x, y) (data-window coordinates) at MIP level `level`:
// smooth, distinct per channel and level, exact in half.
float texel_value(int c, int x, int y, int level) {
    return static_cast<float>(Imath::half(static_cast<float>(1.0 + 0.25 * c + 0.5 * level + 0.01 * ((x * 7 + y * 3) % 97))));
}

// The `level` of texel_value for rip level (lx, ly): the diagonal's are the MIP levels', the others apart.
int rip_level_code(int lx, int ly) { return lx == ly ? lx : 32 + lx + 16 * ly; }

// Writes the parts with OpenEXR (every level of a mip-mapped or rip-mapped part).
void write_exr(const std::string& path, const std::vector<ExrPart>& parts) {
    std::vector<Imf::Header> headers;
    for (std::size_t p = 0; p < parts.size(); ++p) {
        const ExrPart& e = parts[p];
        const Imath::Box2i whole({0, 0}, {e.width - 1, e.height - 1});
        const Imath::Box2i data = e.data.isEmpty() ? whole : e.data;
        const Imath::Box2i display = e.display.isEmpty() ? data : e.display;
        Imf::Header h(display, data, 1, Imath::V2f(0, 0), 1, Imf::INCREASING_Y, e.compression);
        for (const auto& [name, type] : e.channels) h.channels().insert(name, Imf::Channel(type));
        if (e.tiles) h.setTileDescription(*e.tiles);
        h.setType(e.tiles ? Imf::TILEDIMAGE : Imf::SCANLINEIMAGE);
        if (parts.size() > 1) h.setName("part" + std::to_string(p));
        if (e.envmap) Imf::addEnvmap(h, *e.envmap);
        if (e.chromaticities) Imf::addChromaticities(h, *e.chromaticities);
        headers.push_back(h);
    }
    Imf::MultiPartOutputFile file(path.c_str(), headers.data(), static_cast<int>(headers.size()));
    for (std::size_t p = 0; p < parts.size(); ++p) {
        const ExrPart& e = parts[p];
        const Imath::Box2i data = headers[p].dataWindow();
        // One plane per channel, in the channel's own type (OpenEXR converts only when reading).
        auto frame = [&](int level, int w, int h, std::vector<std::vector<char>>& planes) {
            const std::size_t n = e.channels.size();
            planes.assign(n, {});
            Imf::FrameBuffer fb;
            for (std::size_t c = 0; c < n; ++c) {
                const Imf::PixelType type = e.channels[c].second;
                const std::size_t size = type == Imf::HALF ? sizeof(Imath::half) : sizeof(float);
                planes[c].resize(static_cast<std::size_t>(w) * h * size);
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < w; ++x) {
                        const float v = texel_value(static_cast<int>(c), x, y, level);
                        char* at = planes[c].data() + (static_cast<std::size_t>(y) * w + x) * size;
                        if (type == Imf::HALF) {
                            const Imath::half hv(v);
                            std::memcpy(at, &hv, size);
                        } else {
                            std::memcpy(at, &v, size);
                        }
                    }
                fb.insert(e.channels[c].first, Imf::Slice::Make(type, planes[c].data(), data.min, w, h, size, w * size));
            }
            return fb;
        };
        std::vector<std::vector<char>> px;
        if (e.tiles) {
            Imf::TiledOutputPart out(file, static_cast<int>(p));
            if (e.tiles->mode == Imf::RIPMAP_LEVELS) {
                for (int ly = 0; ly < out.numYLevels(); ++ly)
                    for (int lx = 0; lx < out.numXLevels(); ++lx) {
                        out.setFrameBuffer(frame(rip_level_code(lx, ly), out.levelWidth(lx), out.levelHeight(ly), px));
                        out.writeTiles(0, out.numXTiles(lx) - 1, 0, out.numYTiles(ly) - 1, lx, ly);
                    }
                continue;
            }
            const int levels = e.tiles->mode == Imf::ONE_LEVEL ? 1 : out.numLevels();
            for (int l = 0; l < levels; ++l) {
                out.setFrameBuffer(frame(l, out.levelWidth(l), out.levelHeight(l), px));
                out.writeTiles(0, out.numXTiles(l) - 1, 0, out.numYTiles(l) - 1, l, l);
            }
        } else {
            Imf::OutputPart out(file, static_cast<int>(p));
            out.setFrameBuffer(frame(0, data.max.x - data.min.x + 1, data.max.y - data.min.y + 1, px));
            out.writePixels(data.max.y - data.min.y + 1);
        }
    }
}

// What OpenImageIO says of the file at `level`, in ImageInfo's terms (its reader's rules: an
// environment map, or any level below the first, is its data window).
ImageInfo oiio_info(const std::string& path, int level) {
    auto in = OIIO::ImageInput::open(path);
    if (!in) throw std::runtime_error(OIIO::geterror());
    ImageInfo info;
    int levels = 1;
    while (in->seek_subimage(0, levels)) ++levels;
    info.mip_levels = levels;
    if (!in->seek_subimage(0, level)) throw std::runtime_error("no level");
    const OIIO::ImageSpec& spec = in->spec();
    info.path = path;
    info.format = in->format_name();
    const std::string tf = spec.get_string_attribute("textureformat");
    info.envmap = tf == "LatLong Environment" ? "latlong" : tf == "CubeFace Environment" ? "cube" : "";
    const bool whole = !info.envmap.empty() || level > 0;
    info.width = whole ? spec.width : spec.full_width;
    info.height = whole ? spec.height : spec.full_height;
    info.data_x = whole ? 0 : spec.x - spec.full_x;
    info.data_y = whole ? 0 : spec.y - spec.full_y;
    info.data_width = spec.width;
    info.data_height = spec.height;
    for (int c = 0; c < spec.nchannels; ++c) info.file_channels.push_back(spec.channel_name(c));
    info.tiled = spec.tile_width > 0;
    info.tile_width = spec.tile_width;
    info.tile_height = spec.tile_height;
    info.compression = spec.get_string_attribute("compression");
    info.colorspace = spec.get_string_attribute("oiio:ColorSpace");
    if (const OIIO::ParamValue* c = spec.find_attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8))) {
        std::array<float, 8> xy{};
        for (std::size_t i = 0; i < 8; ++i) xy[i] = c->get_float_indexed(static_cast<int>(i));
        info.chromaticities = xy;
    }
    return info;
}

// Every texel of R, G, B (or the one channel) as OpenImageIO decodes it, data-window rows.
std::vector<float> oiio_texels(const std::string& path, int level, const std::vector<std::string>& names) {
    auto in = OIIO::ImageInput::open(path);
    in->seek_subimage(0, level);
    const OIIO::ImageSpec spec = in->spec();
    std::vector<float> all(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
    if (!in->read_image(0, level, 0, spec.nchannels, OIIO::TypeFloat, all.data())) throw std::runtime_error(in->geterror());
    std::vector<float> out;
    for (std::size_t t = 0; t < static_cast<std::size_t>(spec.width) * spec.height; ++t)
        for (const std::string& n : names) out.push_back(all[t * spec.nchannels + spec.channelindex(n)]);
    return out;
}

// Every band of the source, uncropped to the display window: data-window rows as read.
std::vector<float> band_texels(ImageSource& src) {
    std::vector<float> out, buf;
    const ImageInfo& info = src.info();
    for (int k = 0; k < src.band_count(); ++k) {
        src.read_band(k, buf);
        const int rows = std::min(src.band_rows(), info.data_height - k * src.band_rows());
        out.insert(out.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(rows) * info.data_width * static_cast<int>(info.channels_used.size()));
    }
    return out;
}

void expect_same_as_oiio(const std::string& path, int level = 0, int threads = 0) {
    SCOPED_TRACE(path + " level " + std::to_string(level));
    ReadOptions o;
    o.mip_level = level;
    o.threads = threads;
    auto src = ImageSource::open(path, o);
    const ImageInfo& got = src->info();
    const ImageInfo want = oiio_info(path, level);
    EXPECT_EQ(got.format, want.format);
    EXPECT_EQ(got.width, want.width);
    EXPECT_EQ(got.height, want.height);
    EXPECT_EQ(got.data_x, want.data_x);
    EXPECT_EQ(got.data_y, want.data_y);
    EXPECT_EQ(got.data_width, want.data_width);
    EXPECT_EQ(got.data_height, want.data_height);
    EXPECT_EQ(got.file_channels, want.file_channels);
    EXPECT_EQ(got.tiled, want.tiled);
    EXPECT_EQ(got.tile_width, want.tile_width);
    EXPECT_EQ(got.tile_height, want.tile_height);
    EXPECT_EQ(got.mip_levels, want.mip_levels);
    EXPECT_EQ(got.compression, want.compression);
    EXPECT_EQ(got.colorspace, want.colorspace);
    EXPECT_TRUE(got.colorspace_guessed);
    EXPECT_EQ(got.chromaticities, want.chromaticities);
    EXPECT_EQ(got.envmap, want.envmap);
    // Both decode the same stored values to float: equal bit for bit.
    EXPECT_EQ(band_texels(*src), oiio_texels(path, level, got.channels_used));
}

TEST(ExrSource, ScanlineFilesReportAndReadAsOpenImageIOReadsThem) {
    test::TempDir dir;
    for (Imf::Compression c : {Imf::NO_COMPRESSION, Imf::RLE_COMPRESSION, Imf::ZIPS_COMPRESSION, Imf::ZIP_COMPRESSION, Imf::PIZ_COMPRESSION,
                               Imf::PXR24_COMPRESSION, Imf::B44_COMPRESSION, Imf::B44A_COMPRESSION, Imf::DWAA_COMPRESSION, Imf::DWAB_COMPRESSION}) {
        for (Imf::PixelType t : {Imf::HALF, Imf::FLOAT}) {
            ExrPart p;
            p.width = 300;  // several chunks of every compression, and rows that do not fill the last
            p.height = 150 + static_cast<int>(c);
            p.compression = c;
            p.channels = {{"R", t}, {"G", t}, {"B", t}};
            const std::string path = dir.file("c" + std::to_string(static_cast<int>(c)) + (t == Imf::HALF ? "h" : "f") + ".exr");
            write_exr(path, {p});
            expect_same_as_oiio(path);
        }
    }
}

TEST(ExrSource, ChannelsWindowsAndAttributesAreReportedAsOpenImageIOReportsThem) {
    test::TempDir dir;
    // Layers and extra channels, in OpenImageIO's canonical order; a data window inside the display
    // window; chromaticities.
    ExrPart aovs;
    aovs.channels = {{"diffuse.R", Imf::HALF}, {"N.x", Imf::FLOAT}, {"Z", Imf::FLOAT}, {"B", Imf::HALF}, {"A", Imf::HALF},
                     {"G", Imf::HALF},         {"R", Imf::HALF},    {"zeta", Imf::HALF}};
    aovs.data = Imath::Box2i({3, 2}, {60, 29});
    aovs.display = Imath::Box2i({0, 0}, {63, 31});
    aovs.chromaticities = Imf::Chromaticities({0.708f, 0.292f}, {0.170f, 0.797f}, {0.131f, 0.046f}, {0.3127f, 0.3290f});
    write_exr(dir.file("aovs.exr"), {aovs});
    expect_same_as_oiio(dir.file("aovs.exr"));
    // A data window reaching outside the display window, and a display window not at the origin.
    ExrPart outside;
    outside.data = Imath::Box2i({-4, -3}, {70, 40});
    outside.display = Imath::Box2i({10, 5}, {73, 36});
    write_exr(dir.file("outside.exr"), {outside});
    expect_same_as_oiio(dir.file("outside.exr"));
    // A grey map, a lat-long environment map, a cube environment map (data window of six faces).
    ExrPart grey;
    grey.channels = {{"Y", Imf::HALF}};
    write_exr(dir.file("grey.exr"), {grey});
    expect_same_as_oiio(dir.file("grey.exr"));
    ExrPart latlong;
    latlong.envmap = Imf::ENVMAP_LATLONG;
    write_exr(dir.file("latlong.exr"), {latlong});
    expect_same_as_oiio(dir.file("latlong.exr"));
    ExrPart cube;
    cube.width = 8;
    cube.height = 48;
    cube.display = Imath::Box2i({0, 0}, {7, 7});
    cube.envmap = Imf::ENVMAP_CUBE;
    write_exr(dir.file("cube.exr"), {cube});
    expect_same_as_oiio(dir.file("cube.exr"));
    // Two parts: the first is the map.
    ExrPart depth;
    depth.channels = {{"Z", Imf::FLOAT}};
    write_exr(dir.file("parts.exr"), {aovs, depth});
    expect_same_as_oiio(dir.file("parts.exr"));
}

TEST(ExrSource, TiledFilesAndEveryMipLevelReadAsOpenImageIOReadsThem) {
    test::TempDir dir;
    struct Case {
        Imf::TileDescription tiles;
        int width, height;
        Imf::Compression compression;
    };
    const Case cases[] = {{{16, 16, Imf::ONE_LEVEL}, 64, 32, Imf::ZIP_COMPRESSION},
                          {{32, 8, Imf::ONE_LEVEL}, 50, 25, Imf::PIZ_COMPRESSION},
                          {{16, 16, Imf::MIPMAP_LEVELS, Imf::ROUND_DOWN}, 64, 32, Imf::ZIP_COMPRESSION},
                          {{8, 8, Imf::MIPMAP_LEVELS, Imf::ROUND_UP}, 40, 20, Imf::B44A_COMPRESSION},
                          {{16, 4, Imf::MIPMAP_LEVELS, Imf::ROUND_DOWN}, 37, 19, Imf::NO_COMPRESSION}};
    int n = 0;
    for (const Case& c : cases) {
        ExrPart p;
        p.width = c.width;
        p.height = c.height;
        p.tiles = c.tiles;
        p.compression = c.compression;
        p.channels = {{"B", Imf::HALF}, {"G", Imf::HALF}, {"R", Imf::HALF}, {"A", Imf::HALF}};
        const std::string path = dir.file("tiled" + std::to_string(n++) + ".exr");
        write_exr(path, {p});
        auto src = ImageSource::open(path);
        for (int level = 0; level < src->info().mip_levels; ++level) expect_same_as_oiio(path, level);
    }
    // Within a band and across threads, the same texels.
    ExrPart p;
    p.width = 256;
    p.height = 128;
    p.tiles = Imf::TileDescription(32, 32, Imf::MIPMAP_LEVELS);
    write_exr(dir.file("threads.exr"), {p});
    for (int threads : {1, 2, 3}) expect_same_as_oiio(dir.file("threads.exr"), 1, threads);
}

// A lower level holds the texels written for it (texel_value at that level), whatever OpenImageIO says.
TEST(ExrSource, AMipLevelHoldsWhatWasWrittenForIt) {
    test::TempDir dir;
    ExrPart p;
    p.width = 128;
    p.height = 64;
    p.tiles = Imf::TileDescription(16, 16, Imf::MIPMAP_LEVELS, Imf::ROUND_DOWN);
    p.envmap = Imf::ENVMAP_LATLONG;
    write_exr(dir.file("mip.exr"), {p});
    for (int level : {0, 1, 3, 7}) {
        ReadOptions o;
        o.mip_level = level;
        auto src = ImageSource::open(dir.file("mip.exr"), o);
        const int w = std::max(1, 128 >> level), h = std::max(1, 64 >> level);
        ASSERT_EQ(src->info().width, w);
        ASSERT_EQ(src->info().height, h);
        EXPECT_EQ(src->info().mip_levels, 8);
        const std::vector<float> texels = band_texels(*src);
        ASSERT_EQ(texels.size(), static_cast<std::size_t>(w) * h * 3);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                for (int c = 0; c < 3; ++c) ASSERT_EQ(texels[(static_cast<std::size_t>(y) * w + x) * 3 + c], texel_value(c, x, y, level)) << x << "," << y;
    }
}

TEST(ExrSource, RefusesAMipLevelTheFileDoesNotHave) {
    test::TempDir dir;
    ExrPart mip;
    mip.tiles = Imf::TileDescription(16, 16, Imf::MIPMAP_LEVELS);
    write_exr(dir.file("mip.exr"), {mip});
    write_exr(dir.file("flat.exr"), {ExrPart{}});
    auto expect_refused = [](const std::string& path, int level, const std::string& message) {
        ReadOptions o;
        o.mip_level = level;
        try {
            ImageSource::open(path, o);
            ADD_FAILURE() << "no error for level " << level;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::bad_input);
            EXPECT_EQ(std::string(e.what()), "read: " + quote(path) + ": " + message);
        }
    };
    expect_refused(dir.file("mip.exr"), 7, "MIP level 7 does not exist; the file has 7 levels (0-6)");
    expect_refused(dir.file("mip.exr"), -1, "MIP level -1 does not exist; the file has 7 levels (0-6)");
    expect_refused(dir.file("flat.exr"), 1, "MIP level 1 does not exist; the file has 1 level (0)");
}

// A rip-mapped file's MIP level l is its rip level (l, l), each side stopping at 1: what --max-error
// reads of it, which bakes.
TEST(ExrSource, ARipMapsMipLevelsAreItsDiagonalLevels) {
    test::TempDir dir;
    ExrPart p;
    p.width = 64;
    p.height = 32;
    p.tiles = Imf::TileDescription(16, 16, Imf::RIPMAP_LEVELS, Imf::ROUND_DOWN);
    const std::string path = dir.file("rip.exr");
    write_exr(path, {p});
    ASSERT_EQ(ImageSource::open(path)->info().mip_levels, 7);  // 64, 32, ..., 1 wide
    for (int level = 0; level < 7; ++level) {
        SCOPED_TRACE("level " + std::to_string(level));
        ReadOptions o;
        o.mip_level = level;
        auto src = ImageSource::open(path, o);
        const int w = std::max(1, 64 >> level), h = std::max(1, 32 >> level);
        ASSERT_EQ(src->info().data_width, w);
        ASSERT_EQ(src->info().data_height, h);
        const int code = rip_level_code(std::min(level, 6), std::min(level, 5));  // 7 x levels (64 ... 1), 6 y levels (32 ... 1)
        std::vector<float> want;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                for (int c = 0; c < 3; ++c) want.push_back(texel_value(c, x, y, code));
        EXPECT_EQ(band_texels(*src), want);
    }
    BakeOptions o;
    o.inputs = {path};
    o.max_error = 1.0;
    const BakeResult r = bake(o);
    ASSERT_TRUE(r.max_error);
}

// A file's structure beyond the image read is capped: as many OpenEXR parts as the cap open (and the
// first part reads as written), one more is refused before OpenEXR reads the headers; the same for the
// subimages of a TIFF, read through OpenImageIO.
// `write(path, n)` makes a file of n parts or directories; `cap` open, reading the first image's
// texels, and cap + 1 is refused with the cap's message.
void expect_capped(void (*write)(const std::string&, int), const std::string& extension, int cap, const std::string& what) {
    test::TempDir dir;
    const std::string at_cap = dir.file("cap" + extension), over = dir.file("over" + extension);
    write(at_cap, cap);
    write(over, cap + 1);
    auto src = ImageSource::open(at_cap);
    EXPECT_EQ(src->info().mip_levels, 1);
    EXPECT_EQ(band_texels(*src), (std::vector<float>{1.0f, 1.0f}));
    try {
        ImageSource::open(over);
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::bad_input);
        EXPECT_EQ(std::string(e.what()), "read: " + quote(over) + ": has more than " + std::to_string(cap) + " " + what +
                                             "; shprobe opens files of at most " + std::to_string(cap) + " (it reads only the first)");
    }
}

TEST(ExrSource, OpensAsManyPartsAsTheCapAndRefusesOneMore) {
    EXPECT_EQ(reading::max_openexr_parts, 1024);
    expect_capped(test::write_exr_parts, ".exr", reading::max_openexr_parts, "OpenEXR parts");
}

TEST(OiioModule, OpensATiffOfAsManySubimagesAsTheCapAndRefusesOneMore) {
    EXPECT_EQ(reading::max_subimages, 64);
    expect_capped(test::write_tiff_subimages, ".tif", reading::max_subimages, "subimages and MIP levels");
}

// Decoding failures name the file and the rows, in one line; OpenEXR's own words follow.
TEST(ExrSource, ATruncatedFileNamesTheRowsItCannotDecode) {
    test::TempDir dir;
    ExrPart p;
    p.width = 256;
    p.height = 128;
    write_exr(dir.file("whole.exr"), {p});
    std::string bytes = test::read_text_file(dir.file("whole.exr"));
    bytes.resize(bytes.size() * 2 / 3);
    std::ofstream(dir.file("cut.exr"), std::ios::binary) << bytes;
    for (int threads : {1, 2}) {
        ReadOptions o;
        o.threads = threads;
        o.band_bytes = 256 * 12 * 16;  // one ZIP chunk a band
        auto src = ImageSource::open(dir.file("cut.exr"), o);
        std::vector<float> buf;
        try {
            for (int k = 0; k < src->band_count(); ++k) src->read_band(k, buf);
            FAIL() << "no error";
        } catch (const Error& e) {
            const std::string what = e.what();
            EXPECT_EQ(e.code(), ExitCode::bad_input);
            EXPECT_EQ(what.rfind("read: " + quote(dir.file("cut.exr")) + ": rows ", 0), 0u) << what;
            EXPECT_NE(what.find(": Failed OpenEXR read: "), std::string::npos) << what;
            EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        }
    }
}

// OpenEXR and Radiance files are read without OpenImageIO: with the module made unfindable, each bakes
// to the same result as with it (a PNG preview too), and a TIFF map fails in one line that names the
// module and where it was looked for, with the internal exit code, and writes nothing.
TEST(OiioModule, OpenExrNeedsNoModuleAndOtherFormatsSayWhenItIsMissing) {
    test::TempDir dir;
    const test::Image im = test::sky(64, 32);
    test::write_image(dir.file("sky.exr"), im, {"half", "piz", 0, {}});
    test::write_image(dir.file("sky.hdr"), im);
    test::write_image(dir.file("sky.tif"), im, {"float", "zip", 0, {}});
    test::RunOptions missing;
    const std::string nowhere = dir.file("no-such-module.so");
    missing.environment = {{"SHPROBE_OIIO_MODULE", nowhere}};

    for (const char* map : {"sky.exr", "sky.hdr"}) {
        SCOPED_TRACE(map);
        const test::ProcessResult with = test::run_shprobe({"bake", dir.file(map), "-q"});
        const test::ProcessResult without = test::run_shprobe({"bake", dir.file(map), "-q"}, missing);
        ASSERT_EQ(with.exit_code, 0) << with.err;
        ASSERT_EQ(without.exit_code, 0) << without.err;
        EXPECT_EQ(without.out, with.out);
    }

    const test::ProcessResult tif = test::run_shprobe({"bake", dir.file("sky.tif"), "-o", dir.file("tif.json")}, missing);
    EXPECT_EQ(tif.exit_code, static_cast<int>(ExitCode::internal)) << tif.err;
    EXPECT_EQ(tif.err, "shprobe: read: " + quote(dir.file("sky.tif")) + ": needs shprobe's OpenImageIO module shprobe-oiio.so, but it is not installed (looked for " +
                           quote(nowhere) + ")\n");
    EXPECT_FALSE(std::filesystem::exists(dir.file("tif.json")));

    // A PNG preview is written with zlib, without the module.
    const test::ProcessResult png = test::run_shprobe({"bake", dir.file("sky.exr"), "-o", dir.file("p.json"), "--preview", dir.file("p.png")}, missing);
    EXPECT_EQ(png.exit_code, 0) << png.err;
    EXPECT_TRUE(std::filesystem::exists(dir.file("p.png")));

    // A file that is not the module is refused as such.
    std::ofstream(dir.file("bogus.so")) << "not a shared object\n";
    test::RunOptions bogus;
    bogus.environment = {{"SHPROBE_OIIO_MODULE", dir.file("bogus.so")}};
    const test::ProcessResult b = test::run_shprobe({"bake", dir.file("sky.tif"), "-q"}, bogus);
    EXPECT_EQ(b.exit_code, static_cast<int>(ExitCode::internal)) << b.err;
    EXPECT_NE(b.err.find(quote(dir.file("bogus.so")) + " cannot be loaded: "), std::string::npos) << b.err;
    EXPECT_EQ(std::count(b.err.begin(), b.err.end(), '\n'), 1) << b.err;
}

}  // namespace
}  // namespace shprobe
