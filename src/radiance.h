// Radiance RGBE (.hdr) files: the resolution string's orientation as a pure function, and the direct
// streaming reader of ImageSource (radiance_source.cpp), which never loads OpenImageIO.
//
// The format (Ward, "The RADIANCE Picture File Format"): a header of text lines from "#?" to a blank
// line, a resolution string such as "-Y 1024 +X 2048", then scanlines of 4-byte RGBE texels, each
// scanline flat, run-length encoded per channel (a scanline of 8 to 32767 texels starting 2 2 hi lo),
// or with the old-style repeat texels (1 1 1 n). A texel decodes to m · 2^(e − 136) per channel, 0 when
// e is 0 — the decode OpenImageIO uses, exact in float.
#pragma once

#include <shprobe/image_source.h>

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

namespace shprobe::radiance {

// Where the texels of a resolution string "S1A1 N1 S2A2 N2" go: N1 scanlines along axis A1 (the
// slow axis), N2 texels each along A2, each axis X (left to right when +) or Y (bottom to top when +).
struct Orientation {
    bool x_major = false;  // the scanlines are columns (A1 = X): the stored image is the picture transposed
    bool first_decreasing = false, second_decreasing = false;  // S1, S2 are '-'
    int scanlines = 0, scanline_length = 0;                    // N1, N2 as stored
    int width = 0, height = 0;                                 // of the picture: its extent along X and Y
    std::string text;                                          // the resolution string, without its newline

    // The standard orientation "-Y N +X M": stored scanline s is picture row s, left to right.
    bool standard() const { return !x_major && first_decreasing && !second_decreasing; }
    // The stored position (scanline, texel) of picture row `row` (from the top) and column `column`
    // (from the left).
    std::pair<int, int> stored(int row, int column) const;
};

// The orientation a resolution line states (its newline stripped or not), or nullopt when the line is
// not one: two different axes, each with a sign, and sizes below 2^31 (0 is a size: an empty image).
std::optional<Orientation> parse_resolution(std::string_view line);

// True when the file starts with the Radiance signature "#?".
bool is_radiance_file(const std::string& path);

// ImageSource::open for a Radiance file (the same contract). The header's EXPOSURE and COLORCORR
// lines are divided out (ImageInfo::radiance_scale records the factor); FORMAT must be
// 32-bit_rle_rgbe when given (XYZE is refused); orientations other than the standard one are read whole.
std::unique_ptr<ImageSource> open_radiance(const std::string& path, const ReadOptions& options);

}  // namespace shprobe::radiance
