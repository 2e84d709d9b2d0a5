#include "image_reading.h"

#include <shprobe/error.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

namespace shprobe::reading {

double texels_per_byte_bound(std::uintmax_t file_bytes) { return 65536.0 * static_cast<double>(file_bytes) + 1048576.0; }

std::string join(const std::vector<std::string>& v) {
    std::string s;
    for (const std::string& x : v) s += (s.empty() ? "" : ", ") + outside_text(x);
    return s;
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

int exr_chunk_rows(const std::string& compression) {
    if (compression == "zip" || compression == "pxr24") return 16;
    if (compression == "piz" || compression == "b44" || compression == "b44a" || compression == "dwaa") return 32;
    if (compression == "dwab") return 256;
    return 1;
}

void check_header_size(const std::string& path, std::int64_t data_width, std::int64_t data_height, std::uintmax_t file_bytes) {
    const std::string size = std::to_string(data_width) + "x" + std::to_string(data_height);
    const double texels = static_cast<double>(data_width) * static_cast<double>(data_height);
    if (texels > texels_per_byte_bound(file_bytes))
        throw_bad_input("read: " + quote(path) + ": header claims " + size + " texels; the file holds " + std::to_string(file_bytes) + " bytes");
    if (data_width > max_dimension || data_height > max_dimension)
        throw_bad_input("read: " + quote(path) + ": " + size + " is larger than shprobe's bound of " + std::to_string(max_dimension) + " texels a side");
}

void check_display_size(const std::string& path, int width, int height) {
    if (width <= 0 || height <= 0) throw_bad_input("read: " + quote(path) + ": the display window is empty");
    if (width > max_dimension || height > max_dimension)
        throw_bad_input("read: " + quote(path) + ": the display window " + std::to_string(width) + "x" + std::to_string(height) +
                        " is larger than shprobe's bound of " + std::to_string(max_dimension) + " texels a side");
}

void refuse_implausibly_large_file(const std::string& path, std::uintmax_t file_bytes, double values, int width, int height) {
    const double allowed = 16.0 * values + 1073741824.0;
    if (static_cast<double>(file_bytes) > allowed)
        throw_bad_input("read: " + quote(path) + ": the file holds " + std::to_string(file_bytes) + " bytes, far more than its " +
                        std::to_string(width) + "x" + std::to_string(height) +
                        " texels could fill (a sparse file, or data appended to an image?)");
}

void refuse_structure(const std::string& path, int cap, const std::string& what) {
    throw_bad_input("read: " + quote(path) + ": has more than " + std::to_string(cap) + " " + what + "; shprobe opens files of at most " + std::to_string(cap) +
                    " (it reads only the first)");
}

namespace {
bool is_not_colour(std::string name) {
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return name == "a" || name == "alpha" || name == "z" || name == "depth";
}
}  // namespace

std::vector<std::string> colour_channels(const ImageInfo& info) {
    const std::vector<std::string>& names = info.file_channels;
    auto has = [&](const char* n) { return std::find(names.begin(), names.end(), n) != names.end(); };
    if (has("R") && has("G") && has("B")) return {"R", "G", "B"};
    if (names.size() == 1 && !is_not_colour(names.front())) return {names.front()};
    throw_bad_input("read: " + quote(info.path) + ": has " + std::to_string(names.size()) + " channels (" + join(names) +
                    "); shprobe reads channels named R, G and B, or a single grey channel");
}

int band_rows_for(const std::string& path, int width, int height, int align, std::size_t bytes_per_texel, int scratch_factor,
                  const ReadOptions& options) {
    align = std::max(align, 1);
    const std::size_t row_bytes = static_cast<std::size_t>(width) * bytes_per_texel;
    const std::size_t min_band = row_bytes * static_cast<std::size_t>(align) * static_cast<std::size_t>(std::max(scratch_factor, 1));
    if (min_band > options.max_band_bytes) {
        std::ostringstream msg;
        msg << "read: " << quote(path) << ": header claims " << width << "x" << height << " texels; one band of " << align
            << " row(s) would need " << (min_band >> 20) << " MiB, more than the bound of " << (options.max_band_bytes >> 20) << " MiB";
        throw_bad_input(msg.str());
    }
    const std::size_t want = std::max<std::size_t>(1, options.band_bytes / std::max<std::size_t>(row_bytes, 1));
    const int rows = static_cast<int>(std::max<std::size_t>(1, want / static_cast<std::size_t>(align))) * align;
    return std::min(rows, std::max(align, height));
}

void check_tile_size(const std::string& path, int tile_width, int tile_height, int channels, const ReadOptions& options) {
    const std::size_t tile_bytes = static_cast<std::size_t>(tile_width) * static_cast<std::size_t>(tile_height) *
                                   static_cast<std::size_t>(channels) * sizeof(float);
    if (tile_bytes > options.max_band_bytes) {
        std::ostringstream msg;
        msg << "read: " << quote(path) << ": header claims tiles of " << tile_width << "x" << tile_height << " texels; one tile would need "
            << (tile_bytes >> 20) << " MiB, more than the bound of " << (options.max_band_bytes >> 20) << " MiB";
        throw_bad_input(msg.str());
    }
}

RowBand crop_to_display(const ImageInfo& info, int y0, int y1, int channels, const std::vector<float>& buffer) {
    RowBand band;
    band.channels = channels;
    band.row_stride = static_cast<std::size_t>(info.data_width) * static_cast<std::size_t>(channels);
    const int top = info.data_y + y0, bottom = info.data_y + y1;
    const int first_row = std::max(top, 0), end_row = std::min(bottom, info.height);
    const int first_col = std::max(info.data_x, 0), end_col = std::min(info.data_x + info.data_width, info.width);
    if (end_row <= first_row || end_col <= first_col) return band;
    band.first_row = first_row;
    band.rows = end_row - first_row;
    band.first_column = first_col;
    band.end_column = end_col;
    band.data = buffer.data() + static_cast<std::size_t>(first_row - top) * band.row_stride +
                static_cast<std::size_t>(first_col - info.data_x) * static_cast<std::size_t>(channels);
    return band;
}

std::string rows_message(const ImageInfo& info, int y0, int y1, const std::string& why) {
    return "read: " + quote(info.path) + ": rows " + std::to_string(info.data_y + y0) + "-" + std::to_string(info.data_y + y1 - 1) + ": " + why;
}

}  // namespace shprobe::reading
