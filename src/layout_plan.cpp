#include "layout_plan.h"

#include <shprobe/error.h>
#include <shprobe/options.h>

namespace shprobe::detail {

namespace {

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

bool whole_data_window(const ImageInfo& info) {
    return info.data_x == 0 && info.data_y == 0 && info.data_width == info.width && info.data_height == info.height;
}

}  // namespace

LayoutPlan plan_image(Layout layout, std::string reason, const ImageInfo& info, const std::array<FaceTransform, 6>& transforms,
                      std::optional<LatLongConvention> convention) {
    LayoutPlan plan;
    plan.layout = layout;
    plan.reason = std::move(reason);
    plan.width = info.width;
    plan.height = info.height;
    const std::string& path = info.path;
    if (layout == Layout::latlong) {
        if (convention) {
            plan.convention = *convention;
            plan.convention_reason = flag(Option::latlong_convention);
        } else if (info.envmap == "latlong") {
            plan.convention = LatLongConvention::openexr;
            plan.convention_reason = envmap_metadata(info.envmap, info.format);
        }
        if (info.width != 2 * info.height)
            throw_bad_input("read: " + quote(path) + ": " + size_text(info.width, info.height) +
                            " is not a 2:1 lat-long map (width must be twice the height)");
        if (plan.convention == LatLongConvention::openexr && info.height < 2)
            throw_bad_input("read: " + quote(path) + ": an OpenEXR lat-long map needs at least 4x2 texels");
    } else if (is_cube_layout(layout)) {
        plan.arrangement = cube_arrangement(layout, info.width, info.height, path, transforms);
        if (!whole_data_window(info)) throw_bad_input("read: " + quote(path) + ": a cube layout needs the data window to cover the whole image");
        plan.face_size = plan.arrangement.face_size;
        plan.grid = plan.arrangement.grid;
        for (const FaceRegion& r : plan.arrangement.faces) plan.face_frames[static_cast<std::size_t>(r.face)] = r.frame;
    } else {
        if (info.width != info.height)
            throw_bad_input("read: " + quote(path) + ": " + size_text(info.width, info.height) + " is not square; an " + to_string(layout) +
                            " image is N x N");
        plan.mapping = layout == Layout::angular ? DiscMapping::angular : DiscMapping::mirrorball;
    }
    return plan;
}

void check_face_file(const ImageInfo& info, int face, int first_face_size) {
    const std::string name = cube_face_names[static_cast<std::size_t>(face)];
    if (info.width != info.height)
        throw_bad_input("read: " + quote(info.path) + ": face " + name + " is " + size_text(info.width, info.height) + ", not square");
    if (face > 0 && info.width != first_face_size)
        throw_bad_input("read: " + quote(info.path) + ": face " + name + " is " + size_text(info.width, info.height) + " but face +X is " +
                        size_text(first_face_size, first_face_size) + "; faces must all be the same size");
    if (!whole_data_window(info)) throw_bad_input("read: " + quote(info.path) + ": a face needs its data window to cover the whole image");
}

LayoutPlan plan_faces(std::span<const ImageInfo> faces, std::string reason, const std::array<FaceTransform, 6>& transforms) {
    LayoutPlan plan;
    plan.layout = Layout::faces;
    plan.reason = std::move(reason);
    plan.width = plan.height = plan.face_size = faces[0].width;
    plan.grid = CubeGrid::cells;
    for (int f = 0; f < 6; ++f) {
        const FaceTransform& t = transforms[static_cast<std::size_t>(f)];
        plan.face_frames[static_cast<std::size_t>(f)] = transformed_face_frame(standard_face_frame(f), t.rotate_cw, t.flip_x, t.flip_y);
    }
    return plan;
}

std::optional<CellGrid> bounded_grid(const LayoutPlan& plan) {
    if (plan.layout == Layout::latlong && plan.convention == LatLongConvention::cells) return CellGrid{false, plan.width, plan.height, 0};
    if (is_cube_layout(plan.layout) && plan.layout != Layout::exr_cube && plan.grid == CubeGrid::cells)
        return CellGrid{true, 0, 0, plan.face_size};
    return std::nullopt;
}

}  // namespace shprobe::detail
