// What every image reader of ImageSource shares: the checks on a file before it is opened, the bounds
// on what a header may claim, the band geometry and the crop to the display window. Compiled into
// libshprobe (the OpenEXR reader, exr_source.cpp) and into the OpenImageIO module (oiio_module.cpp),
// so that both refuse the same headers with the same one-line messages.
#pragma once

#include <shprobe/image_source.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace shprobe::reading {

inline constexpr int max_dimension = 1 << 18;
// The structures a file may hold beside the image shprobe reads (the first part, subimage or level
// asked for): OpenEXR 3.1 keeps every part's header and chunk table in memory from the moment a file
// opens, and libtiff walks the directory chain from its start for every directory visited, so each
// part or directory costs memory or time whether it is read or not. Beyond these counts a file is
// refused before the library meets the rest of its structure.
inline constexpr int max_openexr_parts = 1024;
inline constexpr int max_subimages = 64;  // subimages and MIP levels together, as OpenImageIO counts them

// "read: \"path\": has more than N WHAT; shprobe opens files of at most N (it reads only the first)".
[[noreturn]] void refuse_structure(const std::string& path, int cap, const std::string& what);

// A header that claims far more texels than its bytes could hold (no codec packs a texel into less
// than 1/65536 of a byte) is refused before anything is allocated for it.
double texels_per_byte_bound(std::uintmax_t file_bytes);

// The names (read from a file) joined by ", ", each made safe by outside_text (error.h).
std::string join(const std::vector<std::string>& v);

// Missing, a directory, not a regular file (FIFO, socket, device), unreadable: Error(bad_input).
void check_regular_readable_file(const std::string& path);

// Scanlines per compressed chunk in OpenEXR (reading across a chunk boundary decodes it twice).
int exr_chunk_rows(const std::string& compression);

// The bounds on the data window and the display window that a header states (every format), in the
// messages the tests pin: side ≤ max_dimension, texels ≤ texels_per_byte_bound (the display window
// costs no bytes in the file, but the projectors' texel tables grow with it).
void check_header_size(const std::string& path, std::int64_t data_width, std::int64_t data_height, std::uintmax_t file_bytes);
void check_display_size(const std::string& path, int width, int height);

// The other plausibility bound: a file far larger than all its images could fill (every part and
// level, 16 bytes a channel value, 1 GiB over) is a sparse or padded file, whose hash alone would take
// minutes; refused before it is hashed. `values` counts channel values over every part and level.
void refuse_implausibly_large_file(const std::string& path, std::uintmax_t file_bytes, double values, int width, int height);

// The channels shprobe reads from a file whose channels are info.file_channels: R, G and B by name,
// or the one channel of a single-channel file unless it is alpha or depth (not colour: such a file
// is not a grey map). Anything else: Error(bad_input) naming the file and its channels.
std::vector<std::string> colour_channels(const ImageInfo& info);

// Rows per band for a map of `width` texels whose rows are read `align` at a time (tile height or
// compression chunk), each texel `bytes_per_texel` bytes in the band (and `scratch_factor` times that
// while decoding). Throws Error(bad_input) when a single band would exceed options.max_band_bytes.
int band_rows_for(const std::string& path, int width, int height, int align, std::size_t bytes_per_texel, int scratch_factor,
                  const ReadOptions& options);
// One tile decoded whole: refused beyond options.max_band_bytes (a huge tile over a small image is as
// much a bomb as a huge image).
void check_tile_size(const std::string& path, int tile_width, int tile_height, int channels, const ReadOptions& options);

// The band of data rows [y0, y1) held in `buffer` (data_width texels a row, `channels` floats a
// texel), cropped to the display window of `info`.
RowBand crop_to_display(const ImageInfo& info, int y0, int y1, int channels, const std::vector<float>& buffer);

// "read: \"path\": rows a-b: why" for a decoding failure of data rows [y0, y1).
std::string rows_message(const ImageInfo& info, int y0, int y1, const std::string& why);

}  // namespace shprobe::reading
