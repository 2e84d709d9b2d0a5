// The OpenEXR reader of ImageSource (exr_source.cpp): OpenEXR files are read by OpenEXR itself, so
// that reading them never loads OpenImageIO (oiio_module.h).
#pragma once

#include <shprobe/image_source.h>

#include <memory>
#include <string>

namespace shprobe {

// True when the file starts with OpenEXR's magic number 76 2f 31 01.
bool is_openexr_file(const std::string& path);

// ImageSource::open for an OpenEXR file (the same contract).
std::unique_ptr<ImageSource> open_openexr(const std::string& path, const ReadOptions& options);

}  // namespace shprobe
