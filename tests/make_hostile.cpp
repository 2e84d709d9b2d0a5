// Regenerates the hostile-input corpus in testdata/hostile/ (run on purpose: `scripts/update-testdata.sh`).
//
// Every file here is broken on purpose, each in one way, and replayed by tests/hostile_test.cpp through
// the real binary with the exit code and message fragment that testdata/hostile/cases.json expects.
// Image files start as small valid files written with OpenEXR's own API (no dates, no software
// attribute, so regenerating gives the same bytes) or byte by byte (.hdr, .pfm, .png), then have one
// header field patched or their tail cut off. JSON files are written as literal bytes: several are not
// UTF-8, not JSON, or not even text. Dynamic cases (a FIFO, a directory, an unreadable file, a sparse
// file of many GiB) are made by the test at run time, not here.
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfDeepFrameBuffer.h>
#include <OpenEXR/ImfDeepScanLineOutputFile.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfMultiPartOutputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfOutputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfTiledOutputFile.h>

#include <OpenImageIO/imageio.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

std::string dir;

void write_bytes(const std::string& name, const std::string& bytes) {
    std::ofstream out(dir + "/" + name, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw std::runtime_error("cannot write " + name);
    std::printf("wrote %s (%zu bytes)\n", name.c_str(), bytes.size());
}

std::string read_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

// A smooth, positive test pattern, so that a file that decodes is plainly valid apart from its defect.
float pattern(int x, int y, int c) { return 0.25f + 0.01f * static_cast<float>((x * 7 + y * 3 + c) % 50); }

struct ExrSpec {
    int width = 16, height = 8;
    std::vector<std::string> channels{"R", "G", "B"};
    Imf::Compression compression = Imf::ZIP_COMPRESSION;
    int tile = 0;  // > 0: tiled, tile × tile
};

Imf::Header exr_header(const ExrSpec& s) {
    Imf::Header h(s.width, s.height);
    h.compression() = s.compression;
    for (const std::string& c : s.channels) h.channels().insert(c, Imf::Channel(Imf::FLOAT));
    if (s.tile > 0) h.setTileDescription(Imf::TileDescription(static_cast<unsigned>(s.tile), static_cast<unsigned>(s.tile), Imf::ONE_LEVEL));
    return h;
}

// A valid flat OpenEXR file (scanline or tiled), its bytes returned. `nan_at` puts a NaN in one texel.
std::string exr_file(const std::string& scratch, const ExrSpec& s, int nan_x = -1, int nan_y = -1, int nan_c = -1) {
    const std::size_t n = s.channels.size();
    std::vector<float> px(static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height) * n);
    for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x)
            for (std::size_t c = 0; c < n; ++c)
                px[(static_cast<std::size_t>(y) * static_cast<std::size_t>(s.width) + static_cast<std::size_t>(x)) * n + c] =
                    x == nan_x && y == nan_y && static_cast<int>(c) == nan_c ? std::numeric_limits<float>::quiet_NaN() : pattern(x, y, static_cast<int>(c));
    Imf::FrameBuffer fb;
    for (std::size_t c = 0; c < n; ++c)
        fb.insert(s.channels[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(px.data() + c), sizeof(float) * n,
                                            sizeof(float) * n * static_cast<std::size_t>(s.width)));
    const Imf::Header h = exr_header(s);
    if (s.tile > 0) {
        Imf::TiledOutputFile out(scratch.c_str(), h);
        out.setFrameBuffer(fb);
        out.writeTiles(0, out.numXTiles() - 1, 0, out.numYTiles() - 1);
    } else {
        Imf::OutputFile out(scratch.c_str(), h);
        out.setFrameBuffer(fb);
        out.writePixels(s.height);
    }
    return read_bytes(scratch);
}

std::size_t find_attribute(const std::string& bytes, const std::string& name, const std::string& type) {
    const std::string key = name + '\0' + type + '\0';
    const std::size_t at = bytes.find(key);
    if (at == std::string::npos) throw std::runtime_error("no " + name + " attribute");
    return at + key.size() + 4;  // past the name, the type and the 4-byte size
}

void put_i32(std::string& bytes, std::size_t at, std::int32_t v) {
    for (int i = 0; i < 4; ++i) bytes[at + static_cast<std::size_t>(i)] = static_cast<char>((static_cast<std::uint32_t>(v) >> (8 * i)) & 0xff);
}

// Overwrites a box2i attribute (xMin, yMin, xMax, yMax), leaving the rest of the file as written.
void patch_box(std::string& bytes, const std::string& name, int x0, int y0, int x1, int y1) {
    const std::size_t at = find_attribute(bytes, name, "box2i");
    put_i32(bytes, at, x0);
    put_i32(bytes, at + 4, y0);
    put_i32(bytes, at + 8, x1);
    put_i32(bytes, at + 12, y1);
}

// The bytes of one header attribute: name, type, 32-bit little-endian size, value.
std::string exr_attribute(const std::string& name, const std::string& type, const std::string& value, std::int32_t claimed_size = -1) {
    std::string a = name + '\0' + type + '\0' + std::string(4, '\0') + value;
    put_i32(a, name.size() + type.size() + 2, claimed_size >= 0 ? claimed_size : static_cast<std::int32_t>(value.size()));
    return a;
}

// `attributes` inserted at the end of a single-part header (before the NUL that ends it). The chunk
// offsets after it are left as they were: these files are meant to fail in the header.
std::string with_attributes(const std::string& exr, const std::string& attributes) {
    std::size_t at = 8;  // past the magic number and the version
    while (exr.at(at) != '\0') {
        const std::size_t type = exr.find('\0', at) + 1, size_at = exr.find('\0', type) + 1;
        std::uint32_t size = 0;
        for (int i = 0; i < 4; ++i) size |= static_cast<std::uint32_t>(static_cast<unsigned char>(exr[size_at + static_cast<std::size_t>(i)])) << (8 * i);
        at = size_at + 4 + size;
    }
    return exr.substr(0, at) + attributes + exr.substr(at);
}

void write_exr_files(const std::string& scratch) {
    const std::string valid = exr_file(scratch, {});

    write_bytes("exr_empty.exr", "");
    write_bytes("exr_not_exr.exr", "this is plain text with an .exr name, not an OpenEXR file\n");
    write_bytes("exr_truncated_header.exr", valid.substr(0, 60));
    {
        // A map of several bands (ZIP: 16 rows a chunk) cut in the middle of its pixel data.
        const std::string big = exr_file(scratch, {128, 64, {"R", "G", "B"}, Imf::ZIP_COMPRESSION, 0});
        write_bytes("exr_truncated_data.exr", big.substr(0, big.size() * 6 / 10));
        // The same map with the compressed bytes of its last chunk overwritten: zlib refuses them.
        std::string corrupt = big;
        for (std::size_t i = corrupt.size() - 200; i < corrupt.size(); ++i) corrupt[i] = static_cast<char>(0xa5 ^ (i & 0xff));
        write_bytes("exr_corrupt_chunk.exr", corrupt);
    }
    {
        // A 16×8 uncompressed file whose header claims 200000×100000 texels (20 gigatexels, 240 GB
        // of float RGB): a decompression bomb that must be refused before anything is allocated.
        std::string bomb = exr_file(scratch, {16, 8, {"R", "G", "B"}, Imf::NO_COMPRESSION, 0});
        patch_box(bomb, "dataWindow", 0, 0, 199999, 99999);
        patch_box(bomb, "displayWindow", 0, 0, 199999, 99999);
        write_bytes("exr_scanline_bomb.exr", bomb);  // OpenEXR itself finds its offset table cut short
        // The same claim over DWAB (256 rows a chunk), with room for its 391 chunk offsets: OpenEXR
        // opens it, and shprobe's bound on texels per byte refuses it.
        std::string dwab = exr_file(scratch, {16, 8, {"R", "G", "B"}, Imf::DWAB_COMPRESSION, 0});
        patch_box(dwab, "dataWindow", 0, 0, 199999, 99999);
        patch_box(dwab, "displayWindow", 0, 0, 199999, 99999);
        write_bytes("exr_scanline_bomb_dwab.exr", dwab + std::string(3200, '\0'));
        // 40000×20000 over ZIP with room for its 1250 chunk offsets, all zero. Refused as it is; the
        // test also extends a copy to a sparse 20 GiB, which makes the claim plausible: then the
        // decoding fails in the second band, and must not wait for the file's hash to read 20 GiB.
        std::string sparse = exr_file(scratch, {16, 8, {"R", "G", "B"}, Imf::ZIP_COMPRESSION, 0});
        patch_box(sparse, "dataWindow", 0, 0, 39999, 19999);
        patch_box(sparse, "displayWindow", 0, 0, 39999, 19999);
        write_bytes("exr_sparse_claim.exr", sparse + std::string(10016, '\0'));
    }
    {
        // A valid 64×32 tiled file (one 64×64 tile) whose tile description claims one tile of
        // 8192×8192 texels: 768 MiB of float RGB for a single tile of a small image (OpenEXR itself
        // refuses tiles from 16384×16384 up).
        std::string tiled = exr_file(scratch, {64, 32, {"R", "G", "B"}, Imf::ZIP_COMPRESSION, 64});
        const std::size_t at = find_attribute(tiled, "tiles", "tiledesc");
        put_i32(tiled, at, 8192);
        put_i32(tiled, at + 4, 8192);
        write_bytes("exr_tiled_bomb.exr", tiled);
    }
    {
        // A tiny data window (16×8 texels) inside a display window of 20000000×10000000: the map is
        // the display window, so its size is bounded as the data window's is.
        std::string display = valid;
        patch_box(display, "displayWindow", 0, 0, 19999999, 9999999);
        write_bytes("exr_display_bomb.exr", display);
    }
    {
        std::string inverted = valid;
        patch_box(inverted, "dataWindow", 15, 7, 0, 0);
        write_bytes("exr_inverted_window.exr", inverted);
    }
    {
        // Names that would write to the terminal: ESC [ (colour, clear screen), CR, LF, bytes that
        // are not UTF-8, and U+009B (a terminal's one-byte CSI) and U+202E (right-to-left override).
        const std::string hostile = "evil\x1b[31m\r\n\xff\xfe\xc2\x9b\xe2\x80\xae";
        // One name twice with two types: OpenEXR's own exception quotes the name.
        write_bytes("exr_binary_attribute_name.exr",
                    with_attributes(valid, exr_attribute(hostile, "int", "abcd") + exr_attribute(hostile, "float", "abcd")));
        // A binary type name whose size runs past the file: shprobe's header walk quotes name and type.
        write_bytes("exr_binary_attribute_type.exr", with_attributes(valid, exr_attribute(hostile, "ty\x1b[2J\xff", "", 100000)));
        write_bytes("exr_binary_channel_names.exr", exr_file(scratch, {16, 8, {"\x1b]0;title\x07", "\xff\x1b[2J"}}));
    }
    write_bytes("exr_two_channels.exr", exr_file(scratch, {16, 8, {"R", "G"}}));
    write_bytes("exr_alpha_only.exr", exr_file(scratch, {16, 8, {"A"}}));
    write_bytes("exr_depth_only.exr", exr_file(scratch, {16, 8, {"Z"}}));
    write_bytes("exr_nan.exr", exr_file(scratch, {16, 8}, 3, 1, 1));
    write_bytes("exr_bad_aspect.exr", exr_file(scratch, {15, 8}));

    {
        // A deep scanline file: one sample per texel.
        const int w = 16, h = 8;
        Imf::Header header(w, h);
        header.compression() = Imf::ZIPS_COMPRESSION;
        header.setType(Imf::DEEPSCANLINE);
        for (const char* c : {"R", "G", "B", "Z"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
        std::vector<unsigned> counts(static_cast<std::size_t>(w * h), 1);
        std::vector<float> values(static_cast<std::size_t>(w * h), 0.5f);
        std::vector<float*> pointers[4];
        Imf::DeepFrameBuffer fb;
        fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, reinterpret_cast<char*>(counts.data()), sizeof(unsigned), sizeof(unsigned) * w));
        int k = 0;
        for (const char* c : {"R", "G", "B", "Z"}) {
            pointers[k].resize(static_cast<std::size_t>(w * h));
            for (std::size_t i = 0; i < pointers[k].size(); ++i) pointers[k][i] = &values[i];
            fb.insert(c, Imf::DeepSlice(Imf::FLOAT, reinterpret_cast<char*>(pointers[k].data()), sizeof(float*), sizeof(float*) * w, sizeof(float)));
            ++k;
        }
        {
            Imf::DeepScanLineOutputFile out(scratch.c_str(), header);
            out.setFrameBuffer(fb);
            out.writePixels(h);
        }
        write_bytes("exr_deep.exr", read_bytes(scratch));
    }
    {
        // Two parts: a depth pass first, then the beauty pass. shprobe reads the first part only.
        const int w = 16, h = 8;
        std::vector<Imf::Header> headers(2, Imf::Header(w, h));
        headers[0].setName("depth");
        headers[0].channels().insert("Z", Imf::Channel(Imf::FLOAT));
        headers[1].setName("beauty");
        for (const char* c : {"R", "G", "B"}) headers[1].channels().insert(c, Imf::Channel(Imf::FLOAT));
        for (Imf::Header& hd : headers) {
            hd.setType(Imf::SCANLINEIMAGE);
            hd.compression() = Imf::ZIP_COMPRESSION;
        }
        std::vector<float> px(static_cast<std::size_t>(w * h * 3), 1.0f);
        {
            Imf::MultiPartOutputFile out(scratch.c_str(), headers.data(), 2);
            for (int p = 0; p < 2; ++p) {
                Imf::OutputPart part(out, p);
                Imf::FrameBuffer fb;
                const std::vector<std::string> names = p == 0 ? std::vector<std::string>{"Z"} : std::vector<std::string>{"R", "G", "B"};
                for (std::size_t c = 0; c < names.size(); ++c)
                    fb.insert(names[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(px.data() + c), sizeof(float) * names.size(),
                                                   sizeof(float) * names.size() * w));
                part.setFrameBuffer(fb);
                part.writePixels(h);
            }
        }
        write_bytes("exr_multipart.exr", read_bytes(scratch));
    }
    std::remove(scratch.c_str());
}

// Radiance .hdr, flat (not run-length encoded) RGBE: 4 bytes a texel.
std::string hdr_header(const std::string& resolution) { return "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n" + resolution + "\n"; }

void write_hdr_files() {
    std::string rows;
    for (int i = 0; i < 64 * 10; ++i) rows += std::string("\x80\x80\x80\x81", 4);
    write_bytes("hdr_truncated.hdr", hdr_header("-Y 32 +X 64") + rows);  // 10 of 32 rows
    write_bytes("hdr_bomb.hdr", hdr_header("-Y 30000 +X 30000") + std::string("\x80\x80\x80\x81\x80\x80\x80\x81", 8));
    write_bytes("hdr_zero_size.hdr", hdr_header("-Y 0 +X 0"));
    write_bytes("hdr_no_resolution.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\nthis line should give the resolution\n");
    write_bytes("hdr_xyze.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 2 +X 2\n" + std::string(16, '\x80'));
    write_bytes("hdr_no_header_end.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n");
    write_bytes("hdr_exposure_zero.hdr", "#?RADIANCE\nEXPOSURE=0\n\n-Y 2 +X 2\n" + std::string(16, '\x80'));
    // Run-length-encoded scanlines of 8 texels: a literal run of 9, then a scanline that says it has 16.
    write_bytes("hdr_rle_overrun.hdr", hdr_header("-Y 4 +X 8") + std::string("\x02\x02\x00\x08\x09", 5) + std::string(9, '\x40'));
    write_bytes("hdr_rle_width.hdr", hdr_header("-Y 4 +X 8") + std::string("\x02\x02\x00\x10", 4) + std::string(32, '\x40'));
    // Flat texels whose first is an old-style repeat (1 1 1 n): nothing to repeat.
    write_bytes("hdr_repeat_first.hdr", hdr_header("-Y 2 +X 4") + std::string("\x01\x01\x01\x03", 4) + std::string(12, '\x80'));
}

void write_pfm_files() {
    std::string row;
    for (int i = 0; i < 64 * 3; ++i) row += std::string("\x00\x00\x80\x3e", 4);  // 0.25f little-endian
    std::string ten_rows;
    for (int i = 0; i < 10; ++i) ten_rows += row;
    write_bytes("pfm_truncated.pfm", "PF\n64 32\n-1.0\n" + ten_rows);
    write_bytes("pfm_bomb.pfm", "PF\n200000 100000\n-1.0\n" + row);
}

std::uint32_t crc32(const std::string& bytes) {
    std::uint32_t c = 0xffffffffu;
    for (unsigned char b : bytes) {
        c ^= b;
        for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return ~c;
}

std::string be32(std::uint32_t v) {
    return {static_cast<char>(v >> 24), static_cast<char>((v >> 16) & 0xff), static_cast<char>((v >> 8) & 0xff), static_cast<char>(v & 0xff)};
}

std::string le32(std::uint32_t v) {
    return {static_cast<char>(v & 0xff), static_cast<char>((v >> 8) & 0xff), static_cast<char>((v >> 16) & 0xff), static_cast<char>(v >> 24)};
}

std::string png_chunk(const std::string& type, const std::string& data) {
    return be32(static_cast<std::uint32_t>(data.size())) + type + data + be32(crc32(type + data));
}

void write_png_and_tiff_files(const std::string& scratch) {
    const std::string signature = "\x89PNG\r\n\x1a\n";
    // A well-formed IHDR (8-bit RGB, valid CRC) claiming 100000×50000 texels over a few bytes of IDAT.
    const std::string ihdr = be32(100000) + be32(50000) + std::string("\x08\x02\x00\x00\x00", 5);
    const std::string idat = std::string("\x78\x9c\x63\x00\x00\x00\x01\x00\x01", 9);
    write_bytes("png_bomb.png", signature + png_chunk("IHDR", ihdr) + png_chunk("IDAT", idat) + png_chunk("IEND", ""));

    // An 8×4 RGB PNG whose chunks and CRCs are all valid but whose IDAT holds a deflate block of the
    // reserved type 3: libpng finds it while decoding.
    const std::string small = be32(8) + be32(4) + std::string("\x08\x02\x00\x00\x00", 5);
    const std::string bad_zlib = std::string("\x78\x9c", 2) + std::string(16, '\xff');
    write_bytes("png_corrupt_zlib.png", signature + png_chunk("IHDR", small) + png_chunk("IDAT", bad_zlib) + png_chunk("IEND", ""));

    // Formats OpenImageIO reads and shprobe does not: a 2×1 24-bit BMP named .png (refused as a BMP:
    // the name decides nothing) and a binary PPM.
    std::string bmp = "BM" + le32(54 + 8) + le32(0) + le32(54) + le32(40) + le32(2) + le32(1) + std::string("\x01\x00\x18\x00", 4) +
                      le32(0) + le32(8) + le32(2835) + le32(2835) + le32(0) + le32(0) + std::string("\x10\x20\x30\x40\x50\x60\x00\x00", 8);
    write_bytes("bmp_named_png.png", bmp);
    // The start of an OpenVDB file (its magic number, file version 220, library version 9.1), which
    // OpenImageIO's OpenVDB plug-in claims.
    write_bytes("vdb_header.vdb", std::string(" BDV\0\0\0\0\xdc\0\0\0\x09\0\0\0\x01\0\0\0", 20));
    write_bytes("ppm_map.ppm", std::string("P6\n2 1\n255\n") + std::string("\x10\x20\x30\x40\x50\x60", 6));

    // A valid 64×32 PNG and a float TIFF, cut off in their pixel data.
    const int w = 64, h = 32;
    std::vector<float> px(static_cast<std::size_t>(w * h * 3));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) px[static_cast<std::size_t>((y * w + x) * 3 + c)] = pattern(x, y, c);
    for (const char* format : {"png", "tif"}) {
        const std::string path = scratch + "." + format;
        auto out = OIIO::ImageOutput::create(path);
        OIIO::ImageSpec spec(w, h, 3, std::string(format) == "png" ? OIIO::TypeUInt8 : OIIO::TypeFloat);
        spec.attribute("Software", "shprobe make_hostile");
        spec.attribute("DateTime", "2026:12:14 00:00:00");  // fixed, so regenerating gives the same bytes
        if (!out || !out->open(path, spec) || !out->write_image(OIIO::TypeFloat, px.data()) || !out->close())
            throw std::runtime_error(std::string("cannot write a ") + format);
        const std::string bytes = read_bytes(path);
        std::remove(path.c_str());
        write_bytes(std::string(format) == "png" ? "png_truncated.png" : "tiff_truncated.tif", bytes.substr(0, bytes.size() / 2));
    }
}

std::string le16(std::uint32_t v) { return {static_cast<char>(v & 0xff), static_cast<char>((v >> 8) & 0xff)}; }

// A little-endian grey TIFF of uncompressed strips of `rows_per_strip` rows, written tag by tag: `data`
// holds the samples, strip after strip; `counts` is StripByteCounts (each strip's bytes when empty).
std::string grey_tiff(std::uint32_t width, std::uint32_t height, std::uint32_t bits, std::uint32_t sample_format, const std::string& data,
                      std::uint32_t rows_per_strip = 0, std::vector<std::uint32_t> counts = {}) {
    if (rows_per_strip == 0) rows_per_strip = height;
    const std::uint32_t strips = (height + rows_per_strip - 1) / rows_per_strip;
    const std::uint32_t strip_bytes = static_cast<std::uint32_t>(data.size()) / strips;
    if (counts.empty()) counts.assign(strips, strip_bytes);
    const auto entry = [](std::uint32_t tag, std::uint32_t type, std::uint32_t count, std::uint32_t value) {
        return le16(tag) + le16(type) + le32(count) + (type == 3 ? le16(value) + le16(0) : le32(value));
    };
    const std::uint32_t entries = 10, data_offset = 8 + 2 + entries * 12 + 4;
    const std::uint32_t arrays = data_offset + static_cast<std::uint32_t>(data.size());  // StripOffsets, then StripByteCounts
    std::string offset_values, count_values;
    for (std::uint32_t i = 0; i < strips; ++i) {
        offset_values += le32(data_offset + i * strip_bytes);
        count_values += le32(counts[i]);
    }
    const bool one = strips == 1;
    return std::string("II*\0", 4) + le32(8) + le16(entries) + entry(256, 4, 1, width) + entry(257, 4, 1, height) + entry(258, 3, 1, bits) +
           entry(259, 3, 1, 1) + entry(262, 3, 1, 1) + entry(273, 4, strips, one ? data_offset : arrays) + entry(277, 3, 1, 1) +
           entry(278, 4, 1, rows_per_strip) + entry(279, 4, strips, one ? counts[0] : arrays + 4 * strips) + entry(339, 3, 1, sample_format) +
           le32(0) + data + (one ? "" : offset_values + count_values);
}

// Sample formats OpenImageIO reads but not exactly: Photoshop's 24-bit float (1 sign, 7 exponent and
// 16 mantissa bits; 1.0 is 0x3f0000) and 12-bit integers in 16-bit containers. A TIFF whose strip
// tags disagree, and one whose Orientation tag transposes the picture.
void write_tiff_sample_files(const std::string& scratch) {
    std::string fp24, int12;
    for (int i = 0; i < 8; ++i) fp24 += std::string("\x00\x00\x3f", 3);
    for (int i = 0; i < 4; ++i) int12 += std::string("\xff\xf0\x00", 3);  // two 12-bit codes in three bytes, 4095 and 0
    write_bytes("tiff_float24.tif", grey_tiff(4, 2, 24, 3, fp24));
    write_bytes("tiff_int12.tif", grey_tiff(4, 2, 12, 1, int12));
    // Two strips of one row of float 1.0; StripByteCounts gives the first 8 of its 16 bytes.
    std::string ones;
    for (int i = 0; i < 8; ++i) ones += le32(0x3f800000u);
    write_bytes("tiff_short_strip.tif", grey_tiff(4, 2, 32, 3, ones, 1, {8, 16}));

    const std::string path = scratch + ".tif";
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(4, 2, 3, OIIO::TypeFloat);
    spec.attribute("Software", "shprobe make_hostile");
    spec.attribute("DateTime", "2026:12:14 00:00:00");
    spec.attribute("Orientation", 6);
    const std::vector<float> px(4 * 2 * 3, 1.0f);
    if (!out || !out->open(path, spec) || !out->write_image(OIIO::TypeFloat, px.data()) || !out->close()) throw std::runtime_error("cannot write a TIFF");
    write_bytes("tiff_orientation_6.tif", read_bytes(path));
    std::remove(path.c_str());
}

std::string nested(int depth) { return std::string(static_cast<std::size_t>(depth), '[') + std::string(static_cast<std::size_t>(depth), ']'); }

void write_lights_files() {
    const std::string head = R"({ "format": "shprobe.lights/1", "lights": [ )";
    const std::string tail = " ] }\n";
    auto lights = [&](const std::string& body) { return head + body + tail; };
    const std::string sun = R"({ "type": "directional", "direction": [0, -1, 0], "intensity": 3 })";

    write_bytes("lights_syntax.json", lights(sun + ", "));
    write_bytes("lights_truncated.json", lights(sun).substr(0, 60));
    write_bytes("lights_wrong_type.json", lights(R"({ "type": "directional", "direction": [0, -1, 0], "intensity": "3" })"));
    write_bytes("lights_nan.json", lights(R"({ "type": "directional", "direction": [0, -1, 0], "intensity": NaN })"));
    write_bytes("lights_overflow.json", lights(R"({ "type": "directional", "direction": [0, -1, 0], "intensity": 1e999 })"));
    // Each factor finite, their product (the light's irradiance) not.
    write_bytes("lights_overflowing_product.json",
                lights(R"({ "type": "directional", "direction": [0, -1, 0], "color": [1e300, 1, 1], "intensity": 1e300 })"));
    write_bytes("lights_deep.json", head + "{ \"type\": \"ambient\", \"name\": \"x\", \"extra\": " + nested(200) + " }" + tail);
    write_bytes("lights_duplicate_key.json", lights(R"({ "type": "ambient", "intensity": 1, "intensity": 2 })"));
    {
        // UTF-16LE with its byte-order mark, as some Windows editors save.
        const std::string ascii = lights(R"({ "type": "ambient" })");
        std::string utf16 = "\xff\xfe";
        for (char c : ascii) utf16 += std::string{c, '\0'};
        write_bytes("lights_utf16.json", utf16);
    }
    write_bytes("lights_double_bom.json", "\xef\xbb\xbf\xef\xbb\xbf" + lights(R"({ "type": "ambient" })"));
    write_bytes("lights_non_utf8.json", lights("{ \"type\": \"ambient\", \"name\": \"caf\xe9 \xff\xfe\" }"));
    {
        std::string many = "[0";
        for (int i = 0; i < 20000; ++i) many += ",0";
        write_bytes("lights_huge_array.json", lights(R"({ "type": "directional", "direction": )" + many + "] }"));
    }
    write_bytes("lights_unknown_field.json", lights(R"({ "type": "point", "position": [0, 1, 0], "intesity": 3 })"));
    write_bytes("lights_unknown_type.json", lights(R"({ "type": "area", "position": [0, 1, 0] })"));
    write_bytes("lights_wrong_format.json", R"({ "format": "shprobe.lights/2", "lights": [] })" "\n");
    write_bytes("lights_negative_radius.json", lights(R"({ "type": "sphere", "position": [0, 3, 0], "radius": -0.5 })"));
    write_bytes("lights_empty.json", "");
    write_bytes("lights_root_array.json", "[" + sun + "]\n");
    write_bytes("lights_control_key.json", lights(R"({ "type": "ambient", "col\nor": [1, 1, 1] })"));
    write_bytes("lights_nul_byte.json", lights(R"({ "type": "ambient" })").insert(20, std::string(1, '\0')));
}

// A minimal valid shprobe.sh/1 document (order 1), then one defect in each copy.
std::string result_doc(const std::string& format = "\"shprobe.sh/1\"", const std::string& order = "1", const std::string& radiance = "",
                       const std::string& extra = "") {
    const std::string coefficients = "[[1, 1, 1], [0, 0, 0], [0.5, 0.5, 0.5], [0, 0, 0]]";
    return "{\n  \"format\": " + format + ",\n  \"generator\": { \"name\": \"shprobe\", \"version\": \"0.1.0\" },\n" +
           "  \"basis\": { \"order\": " + order + " },\n  \"frame\": {},\n  \"colorspace\": { \"name\": \"Linear\" },\n" + extra +
           "  \"radiance\": " + (radiance.empty() ? coefficients : radiance) + ",\n  \"irradiance\": " + coefficients + "\n}\n";
}

void write_result_files() {
    const std::string valid = result_doc();
    write_bytes("result_truncated.json", valid.substr(0, valid.size() / 2));
    write_bytes("result_future_format.json", result_doc("\"shprobe.sh/2\""));
    write_bytes("result_not_a_result.json", result_doc("\"glTF\""));
    write_bytes("result_null_coefficient.json", result_doc("\"shprobe.sh/1\"", "1", "[[1, 1, 1], [0, null, 0], [0.5, 0.5, 0.5], [0, 0, 0]]"));
    write_bytes("result_overflow.json", result_doc("\"shprobe.sh/1\"", "1", "[[1, 1, 1], [0, 0, 0], [0.5, -1e999, 0.5], [0, 0, 0]]"));
    write_bytes("result_order_huge.json", result_doc("\"shprobe.sh/1\"", "18446744073709551615"));
    write_bytes("result_order_negative.json", result_doc("\"shprobe.sh/1\"", "-1"));
    write_bytes("result_short_radiance.json", result_doc("\"shprobe.sh/1\"", "1", "[[1, 1, 1], [0, 0, 0], [0.5, 0.5, 0.5]]"));
    write_bytes("result_bad_entry.json", result_doc("\"shprobe.sh/1\"", "1", "[[1, 1, 1], [0, 0], [0.5, 0.5, 0.5], [0, 0, 0]]"));
    // Unknown keys are tolerated in a result (a later writer may add some); their nesting is bounded all the same.
    write_bytes("result_deep_unknown.json", result_doc("\"shprobe.sh/1\"", "1", "", "  \"future\": " + nested(100) + ",\n"));
    write_bytes("result_duplicate_key.json", result_doc("\"shprobe.sh/1\"", "1", "", "  \"frame\": {},\n"));
    write_bytes("result_not_object.json", "\"shprobe.sh/1\"\n");
    write_bytes("result_binary.json", std::string("\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03\x01\x00\x00\xff\xff", 15));
}

void write_manifest_files() {
    auto manifest = [](const std::string& maps) { return R"({ "format": "shprobe.batch/1", "maps": [ )" + maps + " ] }\n"; };
    const std::string map = R"("input": "../sample_sky.exr")";
    write_bytes("manifest_dotdot.json", manifest("{ " + map + R"(, "output": "../escaped.json" })"));
    write_bytes("manifest_absolute.json", manifest("{ " + map + R"(, "output": "/tmp/shprobe-hostile-escaped.json" })"));
    write_bytes("manifest_nested_dotdot.json", manifest("{ " + map + R"(, "output": "sub/../../escaped.json" })"));
    write_bytes("manifest_dot.json", manifest("{ " + map + R"(, "output": "./sky.json" })"));
    write_bytes("manifest_trailing_slash.json", manifest("{ " + map + R"(, "output": "sub/" })"));
    write_bytes("manifest_batch_flag.json", manifest("{ " + map + R"(, "args": ["--threads", "2"] })"));
    write_bytes("manifest_bad_order.json", manifest("{ " + map + R"(, "args": ["--order", "99"] })"));
    write_bytes("manifest_args_not_strings.json", manifest("{ " + map + R"(, "args": ["--order", 3] })"));
    write_bytes("manifest_unknown_key.json", manifest("{ " + map + R"(, "ouput": "sky2.json" })"));
    write_bytes("manifest_no_maps.json", manifest(""));
    write_bytes("manifest_wrong_format.json", R"({ "format": "shprobe.batch/2", "maps": [ { "input": "../sample_sky.exr" } ] })" "\n");
    write_bytes("manifest_five_faces.json", manifest(R"({ "input": ["px.hdr", "nx.hdr", "py.hdr", "ny.hdr", "pz.hdr"] })"));
    write_bytes("manifest_syntax.json", manifest("{ " + map + " }").substr(0, 50) + "}}}\n");
    write_bytes("manifest_empty_input.json", manifest(R"({ "input": "" })"));
    write_bytes("manifest_collision.json",
                manifest("{ " + map + R"(, "output": "Sky.json" }, { "input": "../sample_cross.exr", "output": "sky.json" })"));
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_hostile DIR (testdata/hostile)\n");
        return 2;
    }
    dir = argv[1];
    try {
        const std::string scratch = dir + "/.make_hostile.tmp";
        write_exr_files(scratch + ".exr");
        write_hdr_files();
        write_pfm_files();
        write_png_and_tiff_files(scratch);
        write_tiff_sample_files(scratch);
        write_lights_files();
        write_result_files();
        write_manifest_files();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_hostile: %s\n", e.what());
        return 1;
    }
    return 0;
}
