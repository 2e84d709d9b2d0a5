// Portable float maps (.pfm): the direct reader of ImageSource (pfm_source.cpp), which never loads
// OpenImageIO. The format: "PF" (RGB) or "Pf" (grey), the width, the height and a scale, separated by
// white space ('#' comments allowed between them), one white-space byte, then 32-bit float texels row
// by row from the bottom row up, little-endian when the scale is negative and big-endian otherwise.
// Texels are multiplied by |scale|, as OpenImageIO reads them (recorded in ImageInfo::decode_scale
// when it is not 1).
#pragma once

#include <shprobe/image_source.h>

#include <memory>
#include <string>

namespace shprobe::pfm {

// True when the file starts with "PF" or "Pf" and a white-space byte.
bool is_pfm_file(const std::string& path);

// ImageSource::open for a PFM file (the same contract).
std::unique_ptr<ImageSource> open_pfm(const std::string& path, const ReadOptions& options);

}  // namespace shprobe::pfm
