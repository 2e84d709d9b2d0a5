// Internal: what a map's layout decides from its headers alone, before a texel is read — the
// geometry every later stage (sink, observers, --max-error) works from. Every check that a header
// can fail is made here, with the message naming the file.
#pragma once

#include <shprobe/disc.h>
#include <shprobe/image_source.h>
#include <shprobe/latlong.h>
#include <shprobe/layout.h>
#include <shprobe/max_error.h>

#include <array>
#include <optional>
#include <span>
#include <string>

namespace shprobe::detail {

struct LayoutPlan {
    Layout layout = Layout::latlong;
    std::string reason;                // "--layout", "aspect ratio 4:3", "{face} placeholder", …
    int width = 0, height = 0;         // of the image; of one face for face files
    LatLongConvention convention = LatLongConvention::cells;  // latlong
    std::string convention_reason;  // latlong: what chose `convention`; "" = the default (cells)
    DiscMapping mapping = DiscMapping::angular;               // angular, mirrorball
    // Cube layouts: the face size, texel grid and R_f of each face as stored; for the layouts stored
    // in one image, where each face and each blank region lies.
    int face_size = 0;
    CubeGrid grid = CubeGrid::cells;
    std::array<Mat3, 6> face_frames{};
    CubeArrangement arrangement;

    bool face_files() const { return layout == Layout::faces; }
    bool disc() const { return layout == Layout::angular || layout == Layout::mirrorball; }
};

// A map in one image file, in `layout` (decided by the caller: the flag, the envmap attribute or the
// aspect ratio). A lat-long map's convention is `convention` (--latlong-convention) when given, else
// OpenEXR's for a file whose metadata declares a lat-long environment map (envmap_metadata), else
// cells. Throws Error(bad_input) naming the file when the image does not fit the layout.
LayoutPlan plan_image(Layout layout, std::string reason, const ImageInfo& info, const std::array<FaceTransform, 6>& transforms,
                      std::optional<LatLongConvention> convention = std::nullopt);

// Checks face `face` of six face files as soon as it is opened (square, the size of face +X, its data
// window whole). Throws Error(bad_input) naming the file.
void check_face_file(const ImageInfo& info, int face, int first_face_size);

// Six checked face files, in face order.
LayoutPlan plan_faces(std::span<const ImageInfo> faces, std::string reason, const std::array<FaceTransform, 6>& transforms);

// The fine grid --max-error's bound covers for this plan: lat-long cells (not OpenEXR's
// Imf::LatLongMap grid, whose coarser levels do not nest) and cube faces with the cells grid (not
// OpenEXR's own cube); none for the other layouts.
std::optional<CellGrid> bounded_grid(const LayoutPlan& plan);

}  // namespace shprobe::detail
