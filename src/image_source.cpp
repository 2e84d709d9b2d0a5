#include <shprobe/image_source.h>

#include <shprobe/error.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <fstream>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace shprobe {

namespace {

constexpr int max_dimension = 1 << 18;

// A header that claims far more texels than its bytes could hold (no codec packs a texel into less
// than 1/65536 of a byte) is refused before anything is allocated for it.
double texels_per_byte_bound(std::uintmax_t file_bytes) { return 65536.0 * static_cast<double>(file_bytes) + 1048576.0; }

std::string join(const std::vector<std::string>& v) {
    std::string s;
    for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
    return s;
}

std::string last_line(std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    std::replace(s.begin(), s.end(), '\n', ' ');
    return s;
}

// Scanlines per compressed chunk in OpenEXR (reading across a chunk boundary decodes it twice).
int exr_chunk_rows(const std::string& compression) {
    if (compression == "zip" || compression == "pxr24") return 16;
    if (compression == "piz" || compression == "b44" || compression == "b44a" || compression == "dwaa") return 32;
    if (compression == "dwab") return 256;
    return 1;
}

void check_regular_readable_file(const std::string& path) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (ec || !fs::exists(st)) throw_bad_input("read: " + quote(path) + ": no such file");
    if (fs::is_directory(st)) throw_bad_input("read: " + quote(path) + ": is a directory, not an image file");
    if (!fs::is_regular_file(st)) throw_bad_input("read: " + quote(path) + ": not a regular file (a FIFO, socket or device)");
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw_bad_input("read: " + quote(path) + ": " + std::strerror(errno));
    std::fclose(f);
}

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
        const std::string name = quote(type).substr(1, quote(type).size() - 2);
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

// OpenEXR 3.1 (Debian 12) sizes a header attribute's value by the attribute's own size field before
// reading it: a 60-byte file whose string attribute claims 1.6 GB made it allocate and clear 1.6 GB
// and take seconds (found by fuzz_image). The header is walked here first — name, type, 32-bit size,
// value, up to the empty name that ends it (every header of a multi-part file) — and a size beyond the
// bytes the file holds is refused. Anything else odd is left to OpenEXR to report.
// The bounds ImageSource::open applies to the spec OpenImageIO reports, applied to an OpenEXR window
// before OpenEXR opens the file: OpenEXR 3.1 allocates its decompression buffers for the data window
// while opening (an RLE file of 611 bytes claiming a 117440513-texel-wide window asked for 2.4 GB,
// found by fuzz_image). Empty or inverted windows are left to OpenEXR to report.
void check_window(const std::string& path, const std::string& name, std::int64_t width, std::int64_t height, std::uintmax_t file_bytes) {
    if (width <= 0 || height <= 0) return;
    const std::string size = std::to_string(width) + "x" + std::to_string(height);
    // The same messages as for the spec OpenImageIO reports.
    if (width > max_dimension || height > max_dimension)
        throw_bad_input("read: " + quote(path) + ": " + (name == "displayWindow" ? "the display window " : "") + size +
                        " is larger than shprobe's bound of " + std::to_string(max_dimension) + " texels a side");
    if (name == "dataWindow" && static_cast<double>(width) * static_cast<double>(height) > texels_per_byte_bound(file_bytes))
        throw_bad_input("read: " + quote(path) + ": header claims " + size + " texels; the file holds " + std::to_string(file_bytes) + " bytes");
}

void check_openexr_attribute_sizes(const std::string& path, std::uintmax_t file_bytes) {
    std::ifstream in(path, std::ios::binary);
    unsigned char start[8];
    if (!in.read(reinterpret_cast<char*>(start), 8) || start[0] != 0x76 || start[1] != 0x2f || start[2] != 0x31 || start[3] != 0x01)
        return;
    const bool multipart = (start[5] & 0x10) != 0;
    // A name or type name is at most 255 bytes and its NUL; returns false at a malformed one.
    auto read_name = [&](std::string& out) {
        out.clear();
        for (char c; in.get(c);) {
            if (c == '\0') return true;
            if (out.size() == 255) return false;
            out += c;
        }
        return false;
    };
    std::string name, type;
    for (bool first_attribute = true;;) {
        if (!read_name(name)) return;
        if (name.empty()) {
            if (!multipart || first_attribute) return;  // the end of the (last) header
            first_attribute = true;
            continue;
        }
        first_attribute = false;
        unsigned char size_bytes[4];
        if (!read_name(type) || !in.read(reinterpret_cast<char*>(size_bytes), 4)) return;
        const std::int32_t size = static_cast<std::int32_t>(static_cast<std::uint32_t>(size_bytes[0]) | static_cast<std::uint32_t>(size_bytes[1]) << 8 |
                                                            static_cast<std::uint32_t>(size_bytes[2]) << 16 | static_cast<std::uint32_t>(size_bytes[3]) << 24);
        const std::uintmax_t at = static_cast<std::uintmax_t>(in.tellg());
        if (size < 0 || static_cast<std::uintmax_t>(size) > file_bytes - std::min(at, file_bytes))
            throw_bad_input("read: " + quote(path) + ": OpenEXR header attribute " + quote(name) + " (" + type + ") claims " +
                            std::to_string(size) + " bytes; the file holds " + std::to_string(file_bytes));
        if ((name == "dataWindow" || name == "displayWindow") && type == "box2i" && size == 16) {
            unsigned char box[16];
            if (!in.read(reinterpret_cast<char*>(box), 16)) return;
            std::int64_t v[4];
            for (int i = 0; i < 4; ++i)
                v[i] = static_cast<std::int32_t>(static_cast<std::uint32_t>(box[4 * i]) | static_cast<std::uint32_t>(box[4 * i + 1]) << 8 |
                                                 static_cast<std::uint32_t>(box[4 * i + 2]) << 16 | static_cast<std::uint32_t>(box[4 * i + 3]) << 24);
            check_window(path, name, v[2] - v[0] + 1, v[3] - v[1] + 1, file_bytes);
            continue;
        }
        in.seekg(size, std::ios::cur);
    }
}

// OpenImageIO's and OpenEXR's thread pools are process-wide, and resizing them while another bake of
// a batch decodes trips an assertion in OpenImageIO: set them once per value, under a lock (a batch
// gives every map the same share, so they are set once).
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

class OiioSource final : public ImageSource {
public:
    OiioSource(const std::string& path, const ReadOptions& options) {
        check_regular_readable_file(path);
        check_openexr_attribute_sizes(path, std::filesystem::file_size(path));
        set_decoder_threads(options.threads);
        input_ = OIIO::ImageInput::open(path);
        if (!input_) {
            std::string why = last_line(OIIO::geterror());
            if (why.empty()) why = "not an image format OpenImageIO can read";
            throw_bad_input("read: " + quote(path) + ": " + why);
        }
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

        // The bounds of check_window, on what OpenImageIO reports (every format).
        const std::uintmax_t file_bytes = std::filesystem::file_size(path);
        const double texels = static_cast<double>(spec.width) * static_cast<double>(spec.height);
        if (texels > texels_per_byte_bound(file_bytes))
            throw_bad_input("read: " + quote(path) + ": header claims " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                            " texels; the file holds " + std::to_string(file_bytes) + " bytes");
        if (spec.width > max_dimension || spec.height > max_dimension)
            throw_bad_input("read: " + quote(path) + ": " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                            " is larger than shprobe's bound of " + std::to_string(max_dimension) + " texels a side");
        info_.envmap = envmap_kind(spec.get_string_attribute("textureformat"));
        // An OpenEXR environment map is its data window (its display window is one cube face).
        const bool whole_data = !info_.envmap.empty();
        info_.width = whole_data ? spec.width : spec.full_width;
        info_.height = whole_data ? spec.height : spec.full_height;
        info_.data_x = whole_data ? 0 : spec.x - spec.full_x;
        info_.data_y = whole_data ? 0 : spec.y - spec.full_y;
        info_.data_width = spec.width;
        info_.data_height = spec.height;
        if (info_.width <= 0 || info_.height <= 0)
            throw_bad_input("read: " + quote(path) + ": the display window is empty");
        // The display window costs no bytes in the file, but the projectors' texel tables grow with it.
        if (info_.width > max_dimension || info_.height > max_dimension)
            throw_bad_input("read: " + quote(path) + ": the display window " + std::to_string(info_.width) + "x" +
                            std::to_string(info_.height) + " is larger than shprobe's bound of " + std::to_string(max_dimension) +
                            " texels a side");
        for (int c = 0; c < spec.nchannels; ++c) info_.file_channels.push_back(spec.channel_name(c));
        info_.tiled = spec.tile_width > 0;
        info_.tile_width = spec.tile_width;
        info_.tile_height = spec.tile_height;
        info_.compression = spec.get_string_attribute("compression");
        info_.colorspace = spec.get_string_attribute("oiio:ColorSpace");
        info_.colorspace_guessed = (info_.format == "jpeg" && info_.colorspace == "sRGB") ||
                                   (info_.format == "png" && info_.colorspace == "sRGB" && !png_states_colour) ||
                                   (info_.format == "openexr" && info_.colorspace == "Linear") ||
                                   (info_.format == "pnm" && info_.colorspace == "Rec709");  // PFM/PPM: no colour metadata
        if (const OIIO::ParamValue* c = spec.find_attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8))) {
            std::array<float, 8> xy{};
            for (std::size_t i = 0; i < 8; ++i) xy[i] = c->get_float_indexed(static_cast<int>(i));
            info_.chromaticities = xy;
        }
        int levels = 1;
        while (input_->seek_subimage(0, levels)) ++levels;
        input_->seek_subimage(0, mip_level_);
        info_.mip_levels = levels;
        refuse_implausibly_large_file(path, file_bytes);

        choose_channels(spec);
        info_.pixel_type = spec.channelformat(picked_[0]).c_str();

        int align = info_.tiled ? spec.tile_height : (info_.format == "openexr" ? exr_chunk_rows(info_.compression) : 1);
        align = std::max(align, 1);
        const std::size_t row_bytes = static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(read_end_ - read_begin_) * sizeof(float);
        const std::size_t min_band = row_bytes * static_cast<std::size_t>(align) * (scratch_needed() ? 2 : 1);
        if (min_band > options.max_band_bytes) {
            std::ostringstream msg;
            msg << "read: " << quote(path) << ": header claims " << spec.width << "x" << spec.height << " texels; one band of "
                << align << " row(s) would need " << (min_band >> 20) << " MiB, more than the bound of "
                << (options.max_band_bytes >> 20) << " MiB";
            throw_bad_input(msg.str());
        }
        // OpenImageIO decodes whole tiles, each into a buffer of its own, whatever the band: a header
        // claiming one huge tile over a small image is as much a bomb as one claiming a huge image.
        if (info_.tiled) {
            const std::size_t tile_bytes = static_cast<std::size_t>(spec.tile_width) * static_cast<std::size_t>(spec.tile_height) *
                                           static_cast<std::size_t>(spec.nchannels) * sizeof(float);
            if (tile_bytes > options.max_band_bytes) {
                std::ostringstream msg;
                msg << "read: " << quote(path) << ": header claims tiles of " << spec.tile_width << "x" << spec.tile_height
                    << " texels; one tile would need " << (tile_bytes >> 20) << " MiB, more than the bound of " << (options.max_band_bytes >> 20)
                    << " MiB";
                throw_bad_input(msg.str());
            }
        }
        const std::size_t want = std::max<std::size_t>(1, options.band_bytes / std::max<std::size_t>(row_bytes, 1));
        band_rows_ = static_cast<int>(std::max<std::size_t>(1, want / static_cast<std::size_t>(align))) * align;
        band_rows_ = std::min(band_rows_, std::max(align, spec.height));
    }

    RowBand read_band(int k, std::vector<float>& buffer) override {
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
        bool ok;
        if (info_.tiled) {
            ok = input_->read_tiles(0, mip_level_, spec.x, spec.x + spec.width, spec.y + y0, spec.y + y1, spec.z, spec.z + 1, read_begin_,
                                    read_end_, OIIO::TypeFloat, target);
        } else {
            ok = input_->read_scanlines(0, mip_level_, spec.y + y0, spec.y + y1, 0, read_begin_, read_end_, OIIO::TypeFloat, target);
        }
        // Some readers (TIFF) report a short strip as an error but still return true, with zeros
        // where the texels should be: an error is an error either way.
        if (!ok || input_->has_error()) {
            std::string why = last_line(input_->geterror());
            if (why.empty()) why = "decoding failed";
            throw_bad_input("read: " + quote(info_.path) + ": rows " + std::to_string(info_.data_y + y0) + "-" +
                            std::to_string(info_.data_y + y1 - 1) + ": " + why);
        }
        if (scratch_needed()) {
            for (std::size_t t = 0; t < texels; ++t)
                for (int c = 0; c < out_channels; ++c)
                    buffer[t * static_cast<std::size_t>(out_channels) + static_cast<std::size_t>(c)] =
                        scratch_[t * static_cast<std::size_t>(nread) + static_cast<std::size_t>(picked_[static_cast<std::size_t>(c)] - read_begin_)];
        }

        // Crop to the display window.
        RowBand band;
        band.channels = out_channels;
        band.row_stride = static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(out_channels);
        const int top = info_.data_y + y0, bottom = info_.data_y + y1;
        const int first_row = std::max(top, 0), end_row = std::min(bottom, info_.height);
        const int first_col = std::max(info_.data_x, 0), end_col = std::min(info_.data_x + spec.width, info_.width);
        if (end_row <= first_row || end_col <= first_col) return band;
        band.first_row = first_row;
        band.rows = end_row - first_row;
        band.first_column = first_col;
        band.end_column = end_col;
        band.data = buffer.data() + static_cast<std::size_t>(first_row - top) * band.row_stride +
                    static_cast<std::size_t>(first_col - info_.data_x) * static_cast<std::size_t>(out_channels);
        return band;
    }

private:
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
        const int r = find("R"), g = find("G"), b = find("B");
        if (r >= 0 && g >= 0 && b >= 0) {
            picked_ = {r, g, b};
            info_.channels_used = {"R", "G", "B"};
        } else if (spec.nchannels == 1 && !is_not_colour(spec.channel_name(0))) {
            picked_ = {0};
            info_.channels_used = {spec.channel_name(0)};
        } else {
            throw_bad_input("read: " + quote(info_.path) + ": has " + std::to_string(spec.nchannels) + " channels (" +
                            join(info_.file_channels) +
                            "); shprobe reads channels named R, G and B, or a single grey channel");
        }
        read_begin_ = *std::min_element(picked_.begin(), picked_.end());
        read_end_ = *std::max_element(picked_.begin(), picked_.end()) + 1;
    }

    // The other plausibility bound: a file far larger than all its images could fill (every part and
    // level, 16 bytes a channel value, 1 GiB over) is a sparse or padded file, whose hash alone would
    // take minutes; refused before it is hashed. Deep data has no such bound.
    void refuse_implausibly_large_file(const std::string& path, std::uintmax_t file_bytes) {
        double values = 0;
        bool deep = false;
        for (int s = 0; input_->seek_subimage(s, 0); ++s)
            for (int level = 0; input_->seek_subimage(s, level); ++level) {
                const OIIO::ImageSpec& sp = input_->spec();
                deep = deep || sp.deep;
                values += static_cast<double>(sp.width) * static_cast<double>(sp.height) * static_cast<double>(std::max(sp.depth, 1)) *
                          static_cast<double>(sp.nchannels);
            }
        input_->seek_subimage(0, mip_level_);
        (void)input_->geterror();  // seeking past the last part leaves an error behind (TIFF), not ours to report
        const double allowed = 16.0 * values + 1073741824.0;
        if (!deep && static_cast<double>(file_bytes) > allowed)
            throw_bad_input("read: " + quote(path) + ": the file holds " + std::to_string(file_bytes) + " bytes, far more than its " +
                            std::to_string(input_->spec().width) + "x" + std::to_string(input_->spec().height) +
                            " texels could fill (a sparse file, or data appended to an image?)");
    }

    static bool is_not_colour(std::string name) {
        std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
        return name == "a" || name == "alpha" || name == "z" || name == "depth";
    }

    bool scratch_needed() const {
        if (read_end_ - read_begin_ != static_cast<int>(picked_.size())) return true;
        for (std::size_t c = 0; c < picked_.size(); ++c)
            if (picked_[c] != read_begin_ + static_cast<int>(c)) return true;
        return false;
    }

    std::unique_ptr<OIIO::ImageInput> input_;
    int mip_level_ = 0;
    std::vector<int> picked_;
    int read_begin_ = 0, read_end_ = 0;
    std::vector<float> scratch_;
};

}  // namespace

ImageSource::~ImageSource() = default;

int ImageSource::band_count() const { return (info_.data_height + band_rows_ - 1) / band_rows_; }

std::unique_ptr<ImageSource> ImageSource::open(const std::string& path, const ReadOptions& options) {
    return std::make_unique<OiioSource>(path, options);
}

}  // namespace shprobe
