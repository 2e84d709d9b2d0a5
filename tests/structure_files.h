// Files whose cost lies in their structure, not their texels: an OpenEXR file of many parts and a
// TIFF of many directories, each part or directory a 1x1 float grey image of value 1. Used by the
// hostile tests (at run time) and by bench/structures.sh (make_structures).
#pragma once

#include <string>

namespace shprobe::test {

// An OpenEXR file of `parts` scanline parts, named "p0", "p1", ..., each 2x1 with one float channel Y.
void write_exr_parts(const std::string& path, int parts);
// A TIFF of `directories` subimages (IFDs), each 2x1 with one float sample.
void write_tiff_subimages(const std::string& path, int directories);

}  // namespace shprobe::test
