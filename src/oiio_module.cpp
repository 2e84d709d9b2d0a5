// The OpenImageIO module (shprobe-oiio.so, see oiio_module.h): every format but OpenEXR read in bands
// through OpenImageIO. The only file that sees an OpenImageIO type.
// It carries its own copy of error.cpp and image_reading.cpp (hidden symbols): errors are thrown and
// caught inside the module and cross the boundary as a Failure.
#include "oiio_module.h"

#include "image_reading.h"

#include <shprobe/error.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <mutex>
#include <new>
#include <sstream>

#include <sys/mman.h>
#include <unistd.h>

namespace shprobe {

namespace {

using namespace reading;

// libpng prints its errors on stderr itself before OpenImageIO sees them (a second line beside
// shprobe's own), so a PNG's chunks are checked first: each must fit in the file and match its CRC,
// up to IEND. Then a truncated or damaged PNG is refused here, in one line, before libpng reads it.
// Checks every chunk's length and CRC; returns true when the file has a chunk that states its colour
// encoding (sRGB, gAMA, iCCP, cHRM).
bool check_png_chunks(const std::string& path) {
    static const auto table = [] {
        std::array<std::uint32_t, 256> t{};
        for (std::uint32_t n = 0; n < 256; ++n) {
            std::uint32_t c = n;
            for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xedb88320u ^ (c >> 1) : c >> 1;
            t[n] = c;
        }
        return t;
    }();
    std::ifstream in(path, std::ios::binary);
    const auto fail = [&](const std::string& why) { throw_bad_input("read: " + quote(path) + ": truncated or corrupt PNG: " + why); };
    char signature[8];
    if (!in.read(signature, 8)) fail("no signature");
    std::uint64_t offset = 8;
    std::vector<char> data;
    bool colour_chunk = false;
    for (;;) {
        unsigned char head[8];
        if (!in.read(reinterpret_cast<char*>(head), 8)) fail("the file ends at byte " + std::to_string(offset) + ", before the IEND chunk");
        const std::uint32_t length = (std::uint32_t{head[0]} << 24) | (std::uint32_t{head[1]} << 16) | (std::uint32_t{head[2]} << 8) | head[3];
        const std::string type(reinterpret_cast<const char*>(head + 4), 4);
        const std::string name = outside_text(type);
        if (length > 0x7fffffffu) fail("chunk " + name + " at byte " + std::to_string(offset) + " claims " + std::to_string(length) + " bytes");
        std::uint32_t crc = 0xffffffffu;
        for (int k = 4; k < 8; ++k) crc = table[(crc ^ head[k]) & 0xffu] ^ (crc >> 8);
        for (std::uint32_t left = length; left > 0;) {
            data.resize(std::min<std::uint32_t>(left, 1u << 16));
            if (!in.read(data.data(), static_cast<std::streamsize>(data.size())))
                fail("chunk " + name + " at byte " + std::to_string(offset) + " claims " + std::to_string(length) + " bytes; the file ends first");
            for (char c : data) crc = table[(crc ^ static_cast<unsigned char>(c)) & 0xffu] ^ (crc >> 8);
            left -= static_cast<std::uint32_t>(data.size());
        }
        unsigned char stored[4];
        if (!in.read(reinterpret_cast<char*>(stored), 4)) fail("chunk " + name + " at byte " + std::to_string(offset) + " has no CRC; the file ends first");
        const std::uint32_t expected = (std::uint32_t{stored[0]} << 24) | (std::uint32_t{stored[1]} << 16) | (std::uint32_t{stored[2]} << 8) | stored[3];
        if ((crc ^ 0xffffffffu) != expected) fail("chunk " + name + " at byte " + std::to_string(offset) + " fails its CRC");
        colour_chunk = colour_chunk || type == "sRGB" || type == "gAMA" || type == "iCCP" || type == "cHRM";
        if (type == "IEND") return colour_chunk;
        offset += 12 + std::uint64_t{length};
    }
}

// libtiff reads an uncompressed strip or tile from its offset whatever its StripByteCounts (or
// TileByteCounts) entry says, and nothing checks that the two agree: a strip whose stated bytes are
// fewer than its rows need, or that runs past the end of the file, decodes to whatever bytes lie
// there. So the directory read (TIFF directory `directory`: OpenImageIO's MIP levels of subimage 0)
// is walked here, and every uncompressed chunk must state at least the bytes it needs and lie in the
// file. Compressed chunks are left to their codec, which fails on short data. BigTIFF is not walked.
void check_uncompressed_tiff_chunks(const std::string& path, int directory, std::uintmax_t file_bytes) {
    std::ifstream in(path, std::ios::binary);
    const auto fail = [&](const std::string& why) { throw_bad_input("read: " + quote(path) + ": TIFF " + why); };
    unsigned char head[8];
    if (!in.read(reinterpret_cast<char*>(head), 8)) return;  // OpenImageIO opened it: not a classic TIFF header
    const bool big_endian = head[0] == 'M';
    const auto u16 = [&](const unsigned char* b) { return big_endian ? (unsigned{b[0]} << 8) | b[1] : (unsigned{b[1]} << 8) | b[0]; };
    const auto u32 = [&](const unsigned char* b) {
        return big_endian ? (std::uint32_t{b[0]} << 24) | (std::uint32_t{b[1]} << 16) | (std::uint32_t{b[2]} << 8) | b[3]
                          : (std::uint32_t{b[3]} << 24) | (std::uint32_t{b[2]} << 16) | (std::uint32_t{b[1]} << 8) | b[0];
    };
    if (u16(head + 2) != 42) return;
    std::uint64_t ifd = u32(head + 4);
    std::vector<unsigned char> entries;
    for (int d = 0;; ++d) {  // at most max_subimages directories deep: walk_structure has capped them
        unsigned char count[2];
        in.seekg(static_cast<std::streamoff>(ifd));
        if (!in.read(reinterpret_cast<char*>(count), 2)) return;
        entries.resize(12 * std::size_t{u16(count)} + 4);
        if (!in.read(reinterpret_cast<char*>(entries.data()), static_cast<std::streamsize>(entries.size()))) return;
        if (d == directory) break;
        ifd = u32(entries.data() + entries.size() - 4);
        if (ifd == 0) return;
    }
    // Each tag's values, as numbers (SHORT and LONG; other types are not what these tags hold).
    const auto values = [&](unsigned tag) {
        std::vector<std::uint32_t> v;
        for (std::size_t e = 0; e + 4 < entries.size(); e += 12) {
            const unsigned char* p = entries.data() + e;
            if (u16(p) != tag) continue;
            const unsigned type = u16(p + 2);
            const std::uint32_t n = u32(p + 4);
            const unsigned size = type == 3 ? 2 : type == 4 ? 4 : 0;
            if (size == 0 || n > (1u << 24)) return v;
            std::vector<unsigned char> raw(std::size_t{n} * size);
            if (raw.size() <= 4) {
                std::copy(p + 8, p + 8 + raw.size(), raw.begin());
            } else {
                in.clear();
                in.seekg(static_cast<std::streamoff>(u32(p + 8)));
                if (!in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size()))) fail("tag " + std::to_string(tag) + ": its values lie past the end of the file");
            }
            for (std::uint32_t i = 0; i < n; ++i) v.push_back(size == 2 ? u16(raw.data() + 2 * i) : u32(raw.data() + 4 * i));
        }
        return v;
    };
    const auto one = [&](unsigned tag, std::uint64_t otherwise) -> std::uint64_t {
        const std::vector<std::uint32_t> v = values(tag);
        return v.empty() ? otherwise : v[0];
    };
    if (one(259, 1) != 1) return;  // Compression: only uncompressed chunks are checked here
    const std::uint64_t width = one(256, 0), height = one(257, 0), bits = one(258, 1), samples = one(277, 1);
    const bool planar = one(284, 1) == 2;
    const std::uint64_t per_chunk_samples = planar ? 1 : samples;
    const bool tiled = !values(324).empty() || !values(322).empty();
    const std::uint64_t chunk_width = tiled ? one(322, 0) : width;
    const std::uint64_t chunk_rows = tiled ? one(323, 0) : std::min(one(278, height), height);
    if (chunk_width == 0 || chunk_rows == 0 || width == 0 || height == 0) return;  // OpenImageIO's to refuse
    const std::vector<std::uint32_t> offsets = values(tiled ? 324 : 273), counts = values(tiled ? 325 : 279);
    const std::string kind = tiled ? "tile" : "strip";
    const std::string counts_name = tiled ? "TileByteCounts" : "StripByteCounts";
    const std::uint64_t across = tiled ? (width + chunk_width - 1) / chunk_width : 1;
    const std::uint64_t down = (height + chunk_rows - 1) / chunk_rows;
    const std::uint64_t chunks = across * down * (planar ? samples : 1);
    if (offsets.size() != chunks || counts.size() != chunks)
        fail(std::string(tiled ? "TileOffsets" : "StripOffsets") + " and " + counts_name + " hold " + std::to_string(offsets.size()) + " and " +
             std::to_string(counts.size()) + " entries; the image has " + std::to_string(chunks) + " " + kind + "s");
    const std::uint64_t row_bytes = (chunk_width * per_chunk_samples * bits + 7) / 8;
    for (std::uint64_t i = 0; i < chunks; ++i) {
        // A strip's rows: the last strip of a plane may be shorter; a tile is always whole.
        const std::uint64_t row = (i % down) * chunk_rows;
        const std::uint64_t rows = tiled ? chunk_rows : std::min(chunk_rows, height - row);
        const std::uint64_t needed = rows * row_bytes;
        const std::string which = kind + " " + std::to_string(i) + " (uncompressed)";
        if (counts[i] < needed)
            fail(which + ": " + counts_name + " says " + std::to_string(counts[i]) + " bytes; its " + std::to_string(rows) +
                 (rows == 1 ? " row needs " : " rows need ") + std::to_string(needed));
        if (std::uint64_t{offsets[i]} + needed > file_bytes)
            fail(which + ": its " + std::to_string(needed) + " bytes at byte " + std::to_string(offsets[i]) + " run past the end of the file (" +
                 std::to_string(file_bytes) + " bytes)");
    }
}

// The formats shprobe reads through OpenImageIO, by the name its plugin reports (format_name()). A
// file is matched to one of these plugins by that plugin's own check of the file's signature
// (valid_file), and only that plugin opens it; any other file is refused by name without being
// decoded. The man page (NOTES) lists the same formats.
struct AcceptedFormat {
    const char* plugin;
    const char* name;
};
constexpr std::array<AcceptedFormat, 3> accepted_formats{{{"tiff", "TIFF"}, {"png", "PNG"}, {"jpeg", "JPEG"}}};

// What a refused file is, by the name of the OpenImageIO plugin that claims it.
std::string refused_format_name(const std::string& plugin) {
    static constexpr std::array<std::array<const char*, 2>, 24> names{{
        {"bmp", "BMP"},          {"cineon", "Cineon"}, {"dds", "DDS"},           {"dicom", "DICOM"},       {"dpx", "DPX"},
        {"ffmpeg", "video"},     {"fits", "FITS"},     {"gif", "GIF"},           {"hdr", "Radiance"},      {"heif", "HEIF"},
        {"ico", "ICO"},          {"iff", "IFF"},       {"jpeg2000", "JPEG 2000"}, {"openexr", "OpenEXR"},  {"openvdb", "OpenVDB"},
        {"pnm", "PNM"},          {"psd", "Photoshop"}, {"ptex", "Ptex"},         {"raw", "camera raw"},    {"rla", "RLA"},
        {"sgi", "SGI"},          {"softimage", "Softimage PIC"}, {"targa", "Targa"}, {"webp", "WebP"},
    }};
    for (const auto& [p, n] : names)
        if (plugin == p) return n;
    return outside_text(plugin);
}

std::string formats_read() {
    std::string list = "OpenEXR, Radiance .hdr, PFM";
    for (std::size_t i = 0; i < accepted_formats.size(); ++i)
        list += std::string(i + 1 == accepted_formats.size() ? " and " : ", ") + accepted_formats[i].name;
    return list;
}

// Opens `path` with the accepted plugin whose signature check takes it; refuses any other file,
// naming what OpenImageIO takes it for.
std::unique_ptr<OIIO::ImageInput> open_accepted_format(const std::string& path) {
    for (const AcceptedFormat& f : accepted_formats) {
        std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::create(f.plugin);  // the plugin alone; no file opened
        if (!in || !in->valid_file(path)) continue;
        OIIO::ImageSpec spec;
        if (in->open(path, spec)) return in;
        std::string why = library_message(in->geterror());
        if (why.empty()) why = "cannot be opened as " + std::string(f.name);
        throw_bad_input("read: " + quote(path) + ": " + why);
    }
    std::unique_ptr<OIIO::ImageInput> other = OIIO::ImageInput::create(path);  // opens and closes it: names the plugin
    const std::string why = library_message(OIIO::geterror());
    if (!other)
        throw_bad_input("read: " + quote(path) + ": " + (why.empty() ? "not an image format shprobe reads (it reads " + formats_read() + ")" : why));
    throw_bad_input("read: " + quote(path) + ": " + refused_format_name(other->format_name()) + " files are not read (shprobe reads " +
                    formats_read() + ")");
}

// Libraries under OpenImageIO print on the console themselves: libpng its errors on stderr
// ("libpng error: ..."), OpenVDB its warnings on stdout. Every call into OpenImageIO runs with fds 1
// and 2 pointed at a memory file, under the console lock that shprobe's own terminal output takes
// (so no line of shprobe's is caught); what was caught joins the failure's message, or is dropped
// when the call succeeds.
std::mutex own_console_mutex;
std::mutex* console = &own_console_mutex;

void set_console_mutex(std::mutex* mutex) { console = mutex != nullptr ? mutex : &own_console_mutex; }

class LibraryOutput {
public:
    LibraryOutput() : lock_(*console) {
        std::fflush(stdout);
        std::fflush(stderr);
        std::cout.flush();
        file_ = memfd_create("shprobe-library-output", MFD_CLOEXEC);
        if (file_ < 0) return;
        for (int fd : {1, 2}) {
            saved_[fd - 1] = dup(fd);
            dup2(file_, fd);
        }
    }
    LibraryOutput(const LibraryOutput&) = delete;
    LibraryOutput& operator=(const LibraryOutput&) = delete;
    ~LibraryOutput() {
        restore();
        if (file_ >= 0) close(file_);
    }

    // What the libraries printed, as one line of outside text (at most max_bytes of it).
    std::string text() {
        restore();
        if (file_ < 0) return "";
        static constexpr std::size_t max_bytes = 1000;
        std::string bytes(max_bytes + 1, '\0');
        const ssize_t n = pread(file_, bytes.data(), bytes.size(), 0);
        bytes.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
        const bool cut = bytes.size() > max_bytes;
        if (cut) bytes.resize(max_bytes);
        std::string line = library_message(bytes);
        return cut && !line.empty() ? line + " ..." : line;
    }

private:
    void restore() {
        if (restored_) return;
        restored_ = true;
        std::fflush(stdout);
        std::fflush(stderr);
        std::cout.flush();
        for (int fd : {1, 2}) {
            const int saved = saved_[fd - 1];
            if (saved >= 0) {
                dup2(saved, fd);
                close(saved);
            } else if (file_ >= 0) {
                close(fd);  // it was closed before
            }
        }
    }

    std::lock_guard<std::mutex> lock_;
    int file_ = -1;
    int saved_[2] = {-1, -1};
    bool restored_ = false;
};

// Adds each line the libraries printed to a failure's message, unless the message says it already
// (OpenImageIO often repeats libpng's words after its own prefix).
void add_library_output(oiio_module::Failure& failure, const std::string& said) {
    for (std::size_t begin = 0; begin < said.size();) {
        const std::size_t end = std::min(said.find("; ", begin), said.size());
        const std::string line = said.substr(begin, end - begin);
        const std::size_t colon = line.find(": ");
        const std::string words = colon == std::string::npos ? line : line.substr(colon + 2);
        if (!words.empty() && failure.message.find(words) == std::string::npos) failure.message += "; " + line;
        begin = end + 2;
    }
}

// OpenImageIO's thread pool is process-wide, and resizing it while another bake of a batch decodes
// trips an assertion in OpenImageIO: set it once per value, under a lock (a batch gives every map the
// same share, so it is set once). OpenEXR's pool, which OpenImageIO would resize too, is set to the
// same count by exr_source.cpp.
void set_decoder_threads(int threads) {
    static std::mutex mutex;
    static int current = -1;
    if (threads <= 0) return;
    std::lock_guard lock(mutex);
    if (threads == current) return;
    OIIO::attribute("threads", threads);
    OIIO::attribute("exr_threads", threads);
    current = threads;
}

class OiioSource final : public oiio_module::Reader {
public:
    OiioSource(const std::string& path, const ReadOptions& options) {
        check_regular_readable_file(path);
        set_decoder_threads(options.threads);
        input_ = open_accepted_format(path);
        mip_level_ = options.mip_level;
        if (mip_level_ < 0 || (mip_level_ > 0 && !input_->seek_subimage(0, mip_level_))) {
            (void)input_->geterror();
            throw_bad_input("read: " + quote(path) + ": has no MIP level " + std::to_string(mip_level_));
        }
        const OIIO::ImageSpec& spec = input_->spec();
        info_.path = path;
        info_.format = input_->format_name();
        const bool png_states_colour = info_.format == "png" && check_png_chunks(path);
        if (spec.deep) throw_bad_input("read: " + quote(path) + ": deep image data is not an environment map");
        if (spec.depth > 1) throw_bad_input("read: " + quote(path) + ": volume images are not environment maps");
        if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
            throw_bad_input("read: " + quote(path) + ": the image has no texels (" + std::to_string(spec.width) + "x" +
                            std::to_string(spec.height) + ", " + std::to_string(spec.nchannels) + " channels)");

        const std::uintmax_t file_bytes = std::filesystem::file_size(path);
        check_header_size(path, spec.width, spec.height, file_bytes);
        info_.envmap = envmap_kind(spec.get_string_attribute("textureformat"));
        // An environment map (a TIFF made by maketx -envlatl, say) is its data window.
        const bool whole_data = !info_.envmap.empty();
        info_.width = whole_data ? spec.width : spec.full_width;
        info_.height = whole_data ? spec.height : spec.full_height;
        info_.data_x = whole_data ? 0 : spec.x - spec.full_x;
        info_.data_y = whole_data ? 0 : spec.y - spec.full_y;
        info_.data_width = spec.width;
        info_.data_height = spec.height;
        check_display_size(path, info_.width, info_.height);
        for (int c = 0; c < spec.nchannels; ++c) info_.file_channels.push_back(spec.channel_name(c));
        info_.tiled = spec.tile_width > 0;
        info_.tile_width = spec.tile_width;
        info_.tile_height = spec.tile_height;
        info_.compression = spec.get_string_attribute("compression");
        info_.colorspace = spec.get_string_attribute("oiio:ColorSpace");
        info_.colorspace_guessed = (info_.format == "jpeg" && info_.colorspace == "sRGB") ||
                                   (info_.format == "png" && info_.colorspace == "sRGB" && !png_states_colour) ||
                                   (info_.format == "pnm" && info_.colorspace == "Rec709");  // PFM/PPM: no colour metadata
        if (const OIIO::ParamValue* c = spec.find_attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8))) {
            std::array<float, 8> xy{};
            for (std::size_t i = 0; i < 8; ++i) xy[i] = c->get_float_indexed(static_cast<int>(i));
            info_.chromaticities = xy;
        }
        walk_structure(path, file_bytes);
        if (info_.format == "tiff") check_uncompressed_tiff_chunks(path, mip_level_, file_bytes);

        choose_channels(spec);
        info_.pixel_type = spec.channelformat(picked_[0]).c_str();
        refuse_inexact_samples(path, spec);
        apply_orientation(path, spec);

        const int align = info_.tiled ? spec.tile_height : 1;
        // OpenImageIO decodes whole tiles, each into a buffer of its own, whatever the band.
        band_rows_ = band_rows_for(path, spec.width, spec.height, align, static_cast<std::size_t>(read_end_ - read_begin_) * sizeof(float),
                                   scratch_needed() ? 2 : 1, options);
        if (info_.tiled) check_tile_size(path, spec.tile_width, spec.tile_height, spec.nchannels, options);
    }

    const ImageInfo& info() const override { return info_; }
    int band_rows() const override { return band_rows_; }

    bool read_band(int k, std::vector<float>& buffer, RowBand& band, oiio_module::Failure& failure) override {
        LibraryOutput output;
        try {
            band = read(k, buffer);
            return true;
        } catch (const Error& e) {
            failure = {e.code(), e.what()};
        } catch (const std::bad_alloc&) {
            failure = {ExitCode::internal, "read: " + quote(info_.path) + ": out of memory"};
        } catch (const std::exception& e) {
            failure = {ExitCode::internal, "read: " + quote(info_.path) + ": " + library_message(e.what())};
        }
        add_library_output(failure, output.text());
        return false;
    }

private:
    RowBand read(int k, std::vector<float>& buffer) {
        const OIIO::ImageSpec& spec = input_->spec();
        const int y0 = k * band_rows_;
        const int y1 = std::min(spec.height, y0 + band_rows_);
        const int rows = y1 - y0;
        const int nread = read_end_ - read_begin_;
        const std::size_t texels = static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(rows);
        const int out_channels = static_cast<int>(picked_.size());
        buffer.resize(texels * static_cast<std::size_t>(out_channels));
        float* target = buffer.data();
        if (scratch_needed()) {
            scratch_.resize(texels * static_cast<std::size_t>(nread));
            target = scratch_.data();
        }
        // The stored rows of the band: the mirror image of its rows when the orientation flips them.
        const int s0 = flip_rows_ ? spec.height - y1 : y0;
        const int s1 = flip_rows_ ? spec.height - y0 : y1;
        bool ok;
        if (info_.tiled) {
            ok = input_->read_tiles(0, mip_level_, spec.x, spec.x + spec.width, spec.y + s0, spec.y + s1, spec.z, spec.z + 1, read_begin_,
                                    read_end_, OIIO::TypeFloat, target);
        } else {
            ok = input_->read_scanlines(0, mip_level_, spec.y + s0, spec.y + s1, 0, read_begin_, read_end_, OIIO::TypeFloat, target);
        }
        // Some readers (TIFF) report a short strip as an error but still return true, with zeros
        // where the texels should be: an error is an error either way.
        if (!ok || input_->has_error()) {
            std::string why = library_message(input_->geterror());
            if (why.empty()) why = "decoding failed";
            throw_bad_input(rows_message(info_, y0, y1, why));
        }
        if (scratch_needed()) {
            for (std::size_t t = 0; t < texels; ++t)
                for (int c = 0; c < out_channels; ++c)
                    buffer[t * static_cast<std::size_t>(out_channels) + static_cast<std::size_t>(c)] =
                        scratch_[t * static_cast<std::size_t>(nread) + static_cast<std::size_t>(picked_[static_cast<std::size_t>(c)] - read_begin_)];
        }
        orient_band(buffer, spec.width, rows, out_channels);
        return crop_to_display(info_, y0, y1, out_channels, buffer);
    }

    // Every sample format OpenImageIO decodes for the channels used is either converted to float exactly or refused here.
    // Exact: half, float, double (rounded to the nearest float, as any float map is stored), and
    // 8- and 16-bit integers, also when the file stores fewer bits that divide the container's
    // (OpenImageIO widens 1, 2 and 4 bits by repeating them, which is exact). Refused: wider integers
    // (a 32-bit code has no exact float), float samples of an odd width (Photoshop's 24-bit float),
    // integers of a width that does not divide their container's (10 or 12 bits in 16), any other type.
    void refuse_inexact_samples(const std::string& path, const OIIO::ImageSpec& spec) const {
        const int bits = spec.get_int_attribute("oiio:BitsPerSample", 0);
        for (int c : picked_) {
            const OIIO::TypeDesc t = spec.channelformat(c);
            const int container = static_cast<int>(t.size()) * 8;
            const bool is_float = t.basetype == OIIO::TypeDesc::HALF || t.basetype == OIIO::TypeDesc::FLOAT || t.basetype == OIIO::TypeDesc::DOUBLE;
            const bool is_small_int = t.basetype == OIIO::TypeDesc::UINT8 || t.basetype == OIIO::TypeDesc::INT8 ||
                                      t.basetype == OIIO::TypeDesc::UINT16 || t.basetype == OIIO::TypeDesc::INT16;
            const bool exact = t.aggregate == OIIO::TypeDesc::SCALAR && ((is_float && (bits == 0 || bits == container)) ||
                                                                         (is_small_int && (bits == 0 || (bits > 0 && container % bits == 0))));
            if (exact) continue;
            const std::string stored = bits > 0 ? std::to_string(bits) + "-bit " : "";
            throw_bad_input("read: " + quote(path) + ": channel " + quote(outside_text(spec.channel_name(c))) + " holds " + stored +
                            (is_float ? "float" : t.c_str()) + " samples (" + t.c_str() + ", oiio:BitsPerSample " + std::to_string(bits) +
                            "), which shprobe cannot decode exactly; it reads half, float and double samples and 8- and 16-bit integers");
        }
    }

    // The TIFF/EXIF Orientation tag (1-8), which OpenImageIO reports and leaves to its caller: 2-4
    // mirror the columns, the rows or both, and are applied (rows read in reverse order, so bands still
    // stream); 5-8 transpose the picture and are refused.
    void apply_orientation(const std::string& path, const OIIO::ImageSpec& spec) {
        const int o = spec.get_int_attribute("Orientation", 1);
        if (o == 1) return;
        const std::string tag = "the Orientation tag is " + std::to_string(o);
        if (o < 1 || o > 8) throw_bad_input("read: " + quote(path) + ": " + tag + ", which is not an orientation (1-8)");
        if (o > 4)
            throw_bad_input("read: " + quote(path) + ": " + tag + " (the picture is the stored image transposed" +
                            (o == 5 || o == 7 ? "" : " and turned") + "), which shprobe does not apply; it applies orientations 1-4");
        flip_columns_ = o == 2 || o == 3;
        flip_rows_ = o == 3 || o == 4;
        if (flip_rows_ && info_.tiled && spec.height % spec.tile_height != 0)
            throw_bad_input("read: " + quote(path) + ": " + tag + " (rows mirrored), which shprobe applies to a tiled image only when its height (" +
                            std::to_string(spec.height) + ") is a whole number of tiles (" + std::to_string(spec.tile_height) + " rows)");
        if (flip_columns_) info_.data_x = info_.width - (info_.data_x + info_.data_width);
        if (flip_rows_) info_.data_y = info_.height - (info_.data_y + info_.data_height);
        info_.orientation = o;
    }

    // A band as read (stored order: the stored rows s0..s1 top to bottom) turned into picture order.
    void orient_band(std::vector<float>& buffer, int width, int rows, int channels) const {
        const std::size_t n = static_cast<std::size_t>(channels);
        const std::size_t stride = static_cast<std::size_t>(width) * n;
        if (flip_rows_)
            for (int r = 0; r < rows / 2; ++r)
                std::swap_ranges(buffer.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(r) * stride),
                                 buffer.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(r + 1) * stride),
                                 buffer.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(rows - 1 - r) * stride));
        if (flip_columns_)
            for (int r = 0; r < rows; ++r) {
                float* row = buffer.data() + static_cast<std::size_t>(r) * stride;
                for (int a = 0, b = width - 1; a < b; ++a, --b) std::swap_ranges(row + static_cast<std::size_t>(a) * n, row + static_cast<std::size_t>(a + 1) * n, row + static_cast<std::size_t>(b) * n);
            }
    }

    static std::string envmap_kind(const std::string& textureformat) {
        if (textureformat == "LatLong Environment") return "latlong";
        if (textureformat == "CubeFace Environment") return "cube";
        return "";
    }

    void choose_channels(const OIIO::ImageSpec& spec) {
        auto find = [&](const char* name) {
            for (int c = 0; c < spec.nchannels; ++c)
                if (spec.channel_name(c) == name) return c;
            return -1;
        };
        info_.channels_used = colour_channels(info_);
        picked_.clear();
        for (const std::string& name : info_.channels_used) picked_.push_back(find(name.c_str()));
        read_begin_ = *std::min_element(picked_.begin(), picked_.end());
        read_end_ = *std::max_element(picked_.begin(), picked_.end()) + 1;
    }

    // Every subimage and level, visited once: their count is capped (max_subimages; OpenImageIO's TIFF
    // reader walks libtiff's directory chain from its start for each one, so 4000 directories take 40 s),
    // subimage 0's levels are info_.mip_levels, and every one counts toward what the file may hold
    // (deep data has no such bound).
    void walk_structure(const std::string& path, std::uintmax_t file_bytes) {
        double values = 0;
        bool deep = false;
        int visited = 0, levels = 0;
        for (int s = 0; input_->seek_subimage(s, 0); ++s)
            for (int level = 0; (level == 0 || input_->seek_subimage(s, level)); ++level) {
                if (++visited > max_subimages) refuse_structure(path, max_subimages, "subimages and MIP levels");
                if (s == 0) ++levels;
                const OIIO::ImageSpec& sp = input_->spec();
                deep = deep || sp.deep;
                values += static_cast<double>(sp.width) * static_cast<double>(sp.height) * static_cast<double>(std::max(sp.depth, 1)) *
                          static_cast<double>(sp.nchannels);
            }
        input_->seek_subimage(0, mip_level_);
        (void)input_->geterror();  // seeking past the last part leaves an error behind (TIFF), not ours to report
        info_.mip_levels = levels;
        if (!deep) reading::refuse_implausibly_large_file(path, file_bytes, values, input_->spec().width, input_->spec().height);
    }

    bool scratch_needed() const {
        if (read_end_ - read_begin_ != static_cast<int>(picked_.size())) return true;
        for (std::size_t c = 0; c < picked_.size(); ++c)
            if (picked_[c] != read_begin_ + static_cast<int>(c)) return true;
        return false;
    }

    ImageInfo info_;
    int band_rows_ = 1;
    std::unique_ptr<OIIO::ImageInput> input_;
    int mip_level_ = 0;
    std::vector<int> picked_;
    int read_begin_ = 0, read_end_ = 0;
    std::vector<float> scratch_;
    bool flip_rows_ = false, flip_columns_ = false;  // the Orientation tag's mirrors (apply_orientation)
};

oiio_module::Reader* open_image(const std::string& path, const ReadOptions& options, oiio_module::Failure& failure) {
    LibraryOutput output;
    try {
        return new OiioSource(path, options);
    } catch (const Error& e) {
        failure = {e.code(), e.what()};
    } catch (const std::bad_alloc&) {
        failure = {ExitCode::internal, "read: " + quote(path) + ": out of memory"};
    } catch (const std::exception& e) {
        failure = {ExitCode::internal, "read: " + quote(path) + ": " + library_message(e.what())};
    }
    add_library_output(failure, output.text());
    return nullptr;
}

const oiio_module::Api module_api{oiio_module::abi_version, sizeof(ImageInfo), sizeof(ReadOptions), sizeof(RowBand), &open_image,
                                  &set_console_mutex};

}  // namespace

}  // namespace shprobe

extern "C" __attribute__((visibility("default"))) const shprobe::oiio_module::Api* shprobe_oiio_module_api() { return &shprobe::module_api; }
