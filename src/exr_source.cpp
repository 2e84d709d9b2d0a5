// OpenEXR files read with OpenEXR itself (3.1), in bands, decoding into the band only the channels
// used. ImageInfo says what OpenImageIO's reader says of the same file (format "openexr", its channel
// order and compression names, the colour space "Linear" as a guess), so a result does not depend on
// which reader read the map.
#include "exr_source.h"

#include "image_reading.h"
#include "parallel.h"

#include <shprobe/error.h>

#include <ImfChannelList.h>
#include <ImfChromaticitiesAttribute.h>
#include <ImfCompressionAttribute.h>
#include <ImfEnvmapAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputPart.h>
#include <ImfMultiPartInputFile.h>
#include <ImfPartType.h>
#include <ImfThreading.h>
#include <ImfTileDescription.h>
#include <ImfTiledInputPart.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <new>
#include <strings.h>

namespace shprobe {

namespace {

using namespace reading;

// OpenEXR 3.1 (Debian 12) sizes a header attribute's value by the attribute's own size field before
// reading it: a 60-byte file whose string attribute claims 1.6 GB makes it allocate and clear 1.6 GB,
// which takes seconds. The header is walked here first — name, type, 32-bit size, value, up to the
// empty name that ends it (every header of a multi-part file) — and a size beyond the bytes the file
// holds is refused, and so is a file of more than max_openexr_parts parts (OpenEXR reads every part's
// header and chunk table on opening: 100 000 parts took 10 s and 800 MiB). Anything else odd is left
// to OpenEXR to report.
// The window bounds are applied as well, before OpenEXR opens the file: OpenEXR 3.1 allocates its
// decompression buffers for the data window while opening (an RLE file of 611 bytes claiming a
// 117440513-texel-wide window asks for 2.4 GB). Empty or inverted windows are left to OpenEXR to report.
void check_window(const std::string& path, const std::string& name, std::int64_t width, std::int64_t height, std::uintmax_t file_bytes) {
    if (width <= 0 || height <= 0) return;
    const std::string size = std::to_string(width) + "x" + std::to_string(height);
    if (width > max_dimension || height > max_dimension)
        throw_bad_input("read: " + quote(path) + ": " + (name == "displayWindow" ? "the display window " : "") + size +
                        " is larger than shprobe's bound of " + std::to_string(max_dimension) + " texels a side");
    if (name == "dataWindow" && static_cast<double>(width) * static_cast<double>(height) > texels_per_byte_bound(file_bytes))
        throw_bad_input("read: " + quote(path) + ": header claims " + size + " texels; the file holds " + std::to_string(file_bytes) + " bytes");
}

void check_openexr_headers(const std::string& path, std::uintmax_t file_bytes) {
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
    int parts = 1;
    for (bool first_attribute = true;;) {
        if (!read_name(name)) return;
        if (name.empty()) {
            if (!multipart || first_attribute) return;  // the end of the (last) header
            // The end of a part's header: another part, or the empty header that ends the list.
            if (in.peek() != '\0' && ++parts > max_openexr_parts) refuse_structure(path, max_openexr_parts, "OpenEXR parts");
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
            throw_bad_input("read: " + quote(path) + ": OpenEXR header attribute " + quote(name) + " (" + outside_text(type) + ") claims " +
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

// OpenEXR's thread pool is process-wide, and resizing it while another bake of a batch decodes is a
// race: it is set once per value, under a lock (a batch gives every map the same share, so it is set
// once). Its count does not change what is decoded, only who decodes it.
void set_openexr_threads(int threads) {
    static std::mutex mutex;
    static int current = -1;
    threads = detail::resolve_threads(threads);
    std::lock_guard lock(mutex);
    if (threads == current) return;
    Imf::setGlobalThreadCount(threads);
    current = threads;
}

// OpenImageIO's names of the compressions (its "compression" attribute), which results record.
std::string compression_name(Imf::Compression c) {
    switch (c) {
        case Imf::NO_COMPRESSION: return "none";
        case Imf::RLE_COMPRESSION: return "rle";
        case Imf::ZIPS_COMPRESSION: return "zips";
        case Imf::ZIP_COMPRESSION: return "zip";
        case Imf::PIZ_COMPRESSION: return "piz";
        case Imf::PXR24_COMPRESSION: return "pxr24";
        case Imf::B44_COMPRESSION: return "b44";
        case Imf::B44A_COMPRESSION: return "b44a";
        case Imf::DWAA_COMPRESSION: return "dwaa";
        case Imf::DWAB_COMPRESSION: return "dwab";
        default: return "";
    }
}

std::string pixel_type_name(Imf::PixelType t) {
    switch (t) {
        case Imf::HALF: return "half";
        case Imf::FLOAT: return "float";
        case Imf::UINT: return "uint";
        default: return "unknown";
    }
}

// OpenImageIO presents an OpenEXR file's channels (stored sorted by name) in a canonical order: by
// layer (the name up to its last dot), then R, G, B, Y, A, Z and their kin in that order, then the
// rest by name. file_channels keeps that order, so results list the channels alike whichever reader
// read the file.
std::vector<std::string> canonical_channel_order(const Imf::ChannelList& channels) {
    static const char* const special[] = {"R",  "Red", "G",  "Green", "B",  "Blue", "Y",  "real",  "imag",  "A",
                                          "Alpha", "AR", "RA", "AG",  "GA", "AB",   "BA", "Z",     "Depth", "Zback"};
    struct Entry {
        std::string name, layer, suffix;
        int special_index;
    };
    std::vector<Entry> entries;
    for (auto it = channels.begin(); it != channels.end(); ++it) {
        Entry e;
        e.name = it.name();
        const std::size_t dot = e.name.find_last_of('.');
        e.layer = dot == std::string::npos ? "" : e.name.substr(0, dot + 1);
        e.suffix = dot == std::string::npos ? e.name : e.name.substr(dot + 1);
        e.special_index = 10000;
        for (int i = 0; i < static_cast<int>(std::size(special)); ++i)
            if (strcasecmp(e.suffix.c_str(), special[i]) == 0) {
                e.special_index = i;
                break;
            }
        entries.push_back(std::move(e));
    }
    std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
        if (a.layer != b.layer) return a.layer < b.layer;
        if (a.special_index != b.special_index) return a.special_index < b.special_index;
        return a.suffix < b.suffix;
    });
    std::vector<std::string> names;
    for (const Entry& e : entries) names.push_back(e.name);
    return names;
}

// MIP levels as OpenImageIO counts them: of the larger side, halved (rounding as the file says) to 1.
int level_count(const Imf::TileDescription& td, int width, int height) {
    if (td.mode == Imf::ONE_LEVEL) return 1;
    int n = 1;
    for (int w = std::max(width, height); w > 1; ++n) w = td.roundingMode == Imf::ROUND_DOWN ? w / 2 : (w + 1) / 2;
    return n;
}

bool is_tiled_part(const Imf::Header& h) {
    if (!h.hasTileDescription()) return false;
    if (!h.hasType()) return true;
    std::string type = h.type();
    std::transform(type.begin(), type.end(), type.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return type.find("tile") != std::string::npos;
}

bool is_deep_part(const Imf::Header& h) { return h.hasType() && Imf::isDeepData(h.type()); }

int channel_count(const Imf::ChannelList& channels) {
    int n = 0;
    for (auto it = channels.begin(); it != channels.end(); ++it) ++n;
    return n;
}

class ExrSource final : public ImageSource {
public:
    ExrSource(const std::string& path, const ReadOptions& options) {
        info_.path = path;
        info_.format = "openexr";
        const std::uintmax_t file_bytes = std::filesystem::file_size(path);
        check_openexr_headers(path, file_bytes);
        set_openexr_threads(options.threads);
        try {
            file_ = std::make_unique<Imf::MultiPartInputFile>(path.c_str(), Imf::globalThreadCount());
        } catch (const std::bad_alloc&) {
            throw;
        } catch (const std::exception& e) {
            throw_bad_input("read: " + quote(path) + ": OpenEXR exception: " + library_message(e.what()));
        }
        const Imf::Header& header = file_->header(0);
        if (is_deep_part(header)) throw_bad_input("read: " + quote(path) + ": deep image data is not an environment map");
        const Imath::Box2i dw = header.dataWindow(), dispw = header.displayWindow();
        const std::int64_t top_width = std::int64_t{dw.max.x} - dw.min.x + 1, top_height = std::int64_t{dw.max.y} - dw.min.y + 1;
        const Imf::ChannelList& channels = header.channels();
        const int nchannels = channel_count(channels);
        if (top_width <= 0 || top_height <= 0 || nchannels <= 0)
            throw_bad_input("read: " + quote(path) + ": the image has no texels (" + std::to_string(top_width) + "x" + std::to_string(top_height) +
                            ", " + std::to_string(nchannels) + " channels)");
        check_header_size(path, top_width, top_height, file_bytes);

        info_.tiled = is_tiled_part(header);
        if (info_.tiled) {
            info_.tile_width = static_cast<int>(header.tileDescription().xSize);
            info_.tile_height = static_cast<int>(header.tileDescription().ySize);
            info_.mip_levels = level_count(header.tileDescription(), static_cast<int>(top_width), static_cast<int>(top_height));
        }
        level_ = options.mip_level;
        if (level_ < 0 || level_ >= info_.mip_levels)
            throw_bad_input("read: " + quote(path) + ": MIP level " + std::to_string(level_) + " does not exist; the file has " +
                            std::to_string(info_.mip_levels) + (info_.mip_levels == 1 ? " level (0)" : " levels (0-" + std::to_string(info_.mip_levels - 1) + ")"));
        // A rip-mapped part's MIP level l is its rip level (l, l): both sides halved l times (each
        // side stops at 1, where the rip-map has no more levels of that side).
        if (info_.tiled && header.tileDescription().mode == Imf::RIPMAP_LEVELS) {
            const Imf::TileDescription one_side(header.tileDescription().xSize, header.tileDescription().ySize, Imf::MIPMAP_LEVELS,
                                                header.tileDescription().roundingMode);
            level_x_ = std::min(level_, level_count(one_side, static_cast<int>(top_width), 1) - 1);
            level_y_ = std::min(level_, level_count(one_side, 1, static_cast<int>(top_height)) - 1);
        } else {
            level_x_ = level_y_ = level_;
        }

        // The level read: OpenEXR's levels share the data window's origin; their size halves.
        int width = static_cast<int>(top_width), height = static_cast<int>(top_height);
        if (level_ > 0) {
            const Imf::TileDescription& td = header.tileDescription();
            for (int l = 0; l < level_; ++l) {
                width = std::max(1, td.roundingMode == Imf::ROUND_DOWN ? width / 2 : (width + 1) / 2);
                height = std::max(1, td.roundingMode == Imf::ROUND_DOWN ? height / 2 : (height + 1) / 2);
            }
        }
        origin_x_ = dw.min.x;
        origin_y_ = dw.min.y;

        if (const auto* env = header.findTypedAttribute<Imf::EnvmapAttribute>("envmap"))
            info_.envmap = env->value() == Imf::ENVMAP_CUBE ? "cube" : "latlong";
        // An OpenEXR environment map is its data window (its display window is one cube face); so is
        // any level below the first (OpenEXR has one display window, for level 0).
        const bool whole_data = !info_.envmap.empty() || level_ > 0;
        info_.width = whole_data ? width : dispw.max.x - dispw.min.x + 1;
        info_.height = whole_data ? height : dispw.max.y - dispw.min.y + 1;
        info_.data_x = whole_data ? 0 : dw.min.x - dispw.min.x;
        info_.data_y = whole_data ? 0 : dw.min.y - dispw.min.y;
        info_.data_width = width;
        info_.data_height = height;
        check_display_size(path, info_.width, info_.height);

        info_.file_channels = canonical_channel_order(channels);
        if (const auto* c = header.findTypedAttribute<Imf::CompressionAttribute>("compression")) info_.compression = compression_name(c->value());
        // OpenEXR states no colour space but its chromaticities: scene-linear is the format's
        // convention, which OpenImageIO reports as "Linear" (a guess, not the file's word).
        info_.colorspace = "Linear";
        info_.colorspace_guessed = true;
        if (const auto* c = header.findTypedAttribute<Imf::ChromaticitiesAttribute>("chromaticities")) {
            const Imf::Chromaticities& v = c->value();
            info_.chromaticities = std::array<float, 8>{v.red.x, v.red.y, v.green.x, v.green.y, v.blue.x, v.blue.y, v.white.x, v.white.y};
        }
        refuse_implausibly_large_file(path, file_bytes, static_cast<int>(top_width), static_cast<int>(top_height));

        choose_channels(channels);
        info_.pixel_type = pixel_type_name(channels.findChannel(picked_.front())->type);

        const int align = info_.tiled ? info_.tile_height : exr_chunk_rows(info_.compression);
        band_rows_ = band_rows_for(path, width, height, align, picked_.size() * sizeof(float), 1, options);
        // OpenEXR decodes whole tiles (every channel) into buffers of its own, whatever the band.
        if (info_.tiled) check_tile_size(path, info_.tile_width, info_.tile_height, nchannels, options);

        try {
            if (info_.tiled)
                tiles_ = std::make_unique<Imf::TiledInputPart>(*file_, 0);
            else
                scanlines_ = std::make_unique<Imf::InputPart>(*file_, 0);
        } catch (const std::bad_alloc&) {
            throw;
        } catch (const std::exception& e) {
            throw_bad_input("read: " + quote(path) + ": OpenEXR exception: " + library_message(e.what()));
        }
    }

    RowBand read_band(int k, std::vector<float>& buffer) override {
        const int y0 = k * band_rows_;
        const int y1 = std::min(info_.data_height, y0 + band_rows_);
        const int rows = y1 - y0;
        const std::size_t nch = picked_.size();
        const std::size_t width = static_cast<std::size_t>(info_.data_width);
        buffer.resize(width * static_cast<std::size_t>(rows) * nch);
        try {
            // The band's texels interleaved as the projectors take them, OpenEXR converting to float.
            Imf::FrameBuffer fb;
            const Imath::V2i origin(origin_x_, origin_y_ + y0);
            for (std::size_t c = 0; c < nch; ++c)
                fb.insert(picked_[c], Imf::Slice::Make(Imf::FLOAT, buffer.data() + c, origin, info_.data_width, rows, nch * sizeof(float),
                                                       width * nch * sizeof(float)));
            if (tiles_) {
                tiles_->setFrameBuffer(fb);
                const int ty0 = y0 / info_.tile_height, ty1 = (y1 - 1) / info_.tile_height;
                tiles_->readTiles(0, tiles_->numXTiles(level_x_) - 1, ty0, ty1, level_x_, level_y_);
            } else {
                scanlines_->setFrameBuffer(fb);
                scanlines_->readPixels(origin_y_ + y0, origin_y_ + y1 - 1);
            }
        } catch (const std::bad_alloc&) {
            throw;
        } catch (const std::exception& e) {
            throw_bad_input(rows_message(info_, y0, y1, "Failed OpenEXR read: " + library_message(e.what())));
        }
        return crop_to_display(info_, y0, y1, static_cast<int>(nch), buffer);
    }

private:
    void choose_channels(const Imf::ChannelList& channels) {
        picked_ = colour_channels(info_);
        for (const std::string& name : picked_) {
            const Imf::Channel& ch = *channels.findChannel(name);
            if (ch.xSampling != 1 || ch.ySampling != 1)
                throw_bad_input("read: " + quote(info_.path) + ": channel " + quote(name) + " is subsampled (" + std::to_string(ch.xSampling) + "x" +
                                std::to_string(ch.ySampling) + "); shprobe reads full-resolution channels only");
        }
        info_.channels_used = picked_;
    }

    // Every part and level counts toward what the file may hold (a rip-mapped part as OpenImageIO
    // counts it: its full size at each of its levels, a generous bound). Deep data has no such bound.
    void refuse_implausibly_large_file(const std::string& path, std::uintmax_t file_bytes, int width, int height) {
        double values = 0;
        for (int p = 0; p < file_->parts(); ++p) {
            const Imf::Header& h = file_->header(p);
            if (is_deep_part(h)) return;
            const Imath::Box2i w = h.dataWindow();
            const double pw = std::max(0.0, double(w.max.x) - w.min.x + 1), ph = std::max(0.0, double(w.max.y) - w.min.y + 1);
            const double nch = channel_count(h.channels());
            if (!is_tiled_part(h) || h.tileDescription().mode == Imf::ONE_LEVEL) {
                values += pw * ph * nch;
            } else if (h.tileDescription().mode == Imf::MIPMAP_LEVELS) {
                const bool down = h.tileDescription().roundingMode == Imf::ROUND_DOWN;
                double lw = pw, lh = ph;
                const int n = level_count(h.tileDescription(), static_cast<int>(std::min(pw, 1e9)), static_cast<int>(std::min(ph, 1e9)));
                for (int l = 0; l < n; ++l) {
                    values += lw * lh * nch;
                    lw = std::max(1.0, down ? std::floor(lw / 2) : std::ceil(lw / 2));
                    lh = std::max(1.0, down ? std::floor(lh / 2) : std::ceil(lh / 2));
                }
            } else {
                values += pw * ph * nch * level_count(h.tileDescription(), static_cast<int>(std::min(pw, 1e9)), static_cast<int>(std::min(ph, 1e9)));
            }
        }
        reading::refuse_implausibly_large_file(path, file_bytes, values, width, height);
    }

    std::unique_ptr<Imf::MultiPartInputFile> file_;
    std::unique_ptr<Imf::InputPart> scanlines_;
    std::unique_ptr<Imf::TiledInputPart> tiles_;
    std::vector<std::string> picked_;
    int level_ = 0;
    int level_x_ = 0, level_y_ = 0;  // the OpenEXR level read: (level_, level_) but in a rip-map
    int origin_x_ = 0, origin_y_ = 0;
};

}  // namespace

bool is_openexr_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    unsigned char magic[4];
    return in.read(reinterpret_cast<char*>(magic), 4) && magic[0] == 0x76 && magic[1] == 0x2f && magic[2] == 0x31 && magic[3] == 0x01;
}

std::unique_ptr<ImageSource> open_openexr(const std::string& path, const ReadOptions& options) { return std::make_unique<ExrSource>(path, options); }

}  // namespace shprobe
