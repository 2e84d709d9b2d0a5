// shprobe — environment layouts: which one a file is, and where each cube face sits in it.
//
//   latlong   2:1, equirectangular (latlong.h)
//   hcross    4:3, a horizontal cross:        vcross  3:4, a vertical cross:
//                 .  +Y  .   .                     .  +Y  .
//                -X  +Z  +X  -Z                   -X  +Z  +X
//                 .  -Y  .   .                     .  -Y  .
//                                                  .  -Z  .    (−Z turned 180°, as HDRShop and
//                                                               Debevec store it)
//   hstrip    6:1, +X −X +Y −Y +Z −Z left to right;   vstrip  1:6, the same top to bottom
//   faces     six files, +X −X +Y −Y +Z −Z
//   exr-cube  OpenEXR envmap = cube: faces stacked vertically in OpenEXR's own orientation
//             (Imf::CubeMap), pixel centres on the face edges
//   angular   a Debevec light probe (square; centre +Z, rim −Z)
//   mirrorball a photographed chrome ball (square)
// Faces in crosses and strips are stored in the OpenGL / KTX orientation (cube.h) unless noted.
#pragma once

#include <shprobe/cube.h>

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace shprobe {

enum class Layout { automatic, latlong, hcross, vcross, hstrip, vstrip, faces, exr_cube, angular, mirrorball, none /* lights only */ };

std::string to_string(Layout layout);
// Throws Error(usage) naming --layout and listing the names.
Layout parse_layout(const std::string& name);

bool is_cube_layout(Layout layout);  // hcross, vcross, hstrip, vstrip, faces, exr_cube

// Per-face overrides for maps made by tools with other conventions (cube.h, transformed_face_frame).
struct FaceTransform {
    int rotate_cw = 0;  // 0, 90, 180, 270
    bool flip_x = false, flip_y = false;
    bool is_identity() const { return rotate_cw == 0 && !flip_x && !flip_y; }
};

struct FaceRegion {
    int face = 0;   // 0 … 5 = +X … −Z
    int x = 0, y = 0;  // top-left texel in the image
    Mat3 frame{};   // R_f: stored face-local → canonical
};

struct BlankRegion {
    std::string name;  // "top-left corner", …
    int x = 0, y = 0, width = 0, height = 0;
};

struct CubeArrangement {
    int face_size = 0;
    CubeGrid grid = CubeGrid::cells;
    std::vector<FaceRegion> faces;  // six, in face order
    std::vector<BlankRegion> blanks;
};

// Where the faces of a cross, a strip or an OpenEXR cube of the given image size are. Throws
// Error(bad_input) naming `path` when the size does not fit the layout.
CubeArrangement cube_arrangement(Layout layout, int width, int height, const std::string& path,
                                 const std::array<FaceTransform, 6>& transforms = {});

// The metadata that declared an image an environment map (ImageInfo::envmap "latlong" or "cube"), as
// messages name it: "OpenEXR envmap attribute (latlong)" for an OpenEXR file (`format` "openexr"),
// "textureformat \"LatLong Environment\" (maketx)" (or "CubeFace Environment") for another (a TIFF
// made by maketx).
std::string envmap_metadata(const std::string& envmap, const std::string& format);

// The layout an image's size (and environment-map metadata) implies, with the reason, e.g.
// {hcross, "aspect ratio 4:3"}; throws Error(bad_input) naming the file for a square image
// (angular or mirror ball?) or a size no layout has.
std::pair<Layout, std::string> detect_layout(int width, int height, const std::string& envmap, const std::string& path,
                                             const std::string& format = "openexr");

// A path with a {face} placeholder → the six existing files, in face order, with the spelling found.
// Accepted spellings: px nx py ny pz nz; posx negx posy negy posz negz; +x -x +y -y +z -z (either case),
// or the six names given in `names` (e.g. right,left,top,bottom,front,back). Throws Error(bad_input)
// when no spelling (or more than one) finds all six files, naming what was tried.
struct FaceFiles {
    std::array<std::string, 6> paths;
    std::string spelling;
};
FaceFiles resolve_face_pattern(const std::string& pattern, const std::optional<std::array<std::string, 6>>& names);
bool has_face_placeholder(const std::string& path);

// OpenEXR's cube-face frames (Imf::CubeMap, measured through OpenEXR's own functions), for face
// rows stacked vertically: face f is rows [f·F, (f+1)·F) of the data window.
std::array<Mat3, 6> openexr_cube_frames();

}  // namespace shprobe
