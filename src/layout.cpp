#include <shprobe/layout.h>

#include <shprobe/error.h>
#include <shprobe/options.h>

#include <algorithm>
#include <filesystem>
#include <numeric>

namespace shprobe {

namespace {

struct LayoutName {
    Layout layout;
    const char* name;
};
constexpr LayoutName layout_names[] = {
    {Layout::automatic, "auto"},   {Layout::latlong, "latlong"},   {Layout::hcross, "hcross"},     {Layout::vcross, "vcross"},
    {Layout::hstrip, "hstrip"},    {Layout::vstrip, "vstrip"},     {Layout::faces, "faces"},       {Layout::exr_cube, "exr-cube"},
    {Layout::angular, "angular"},  {Layout::mirrorball, "mirrorball"},
};

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

}  // namespace

std::string to_string(Layout layout) {
    if (layout == Layout::none) return "none";
    for (const LayoutName& n : layout_names)
        if (n.layout == layout) return n.name;
    return "auto";
}

Layout parse_layout(const std::string& name) {
    std::string known;
    for (const LayoutName& n : layout_names) {
        if (name == n.name) return n.layout;
        known += (known.empty() ? "" : ", ") + std::string(n.name);
    }
    throw_usage(std::string(flag(Option::layout)) + ": unknown layout " + quote(name) + " (known: " + known + ")");
}

bool is_cube_layout(Layout l) {
    return l == Layout::hcross || l == Layout::vcross || l == Layout::hstrip || l == Layout::vstrip || l == Layout::faces ||
           l == Layout::exr_cube;
}

std::string envmap_metadata(const std::string& envmap, const std::string& format) {
    if (format == "openexr") return "OpenEXR envmap attribute (" + envmap + ")";
    return std::string("textureformat \"") + (envmap == "cube" ? "CubeFace" : "LatLong") + " Environment\" (maketx)";
}

std::pair<Layout, std::string> detect_layout(int width, int height, const std::string& envmap, const std::string& path, const std::string& format) {
    if (envmap == "latlong") return {Layout::latlong, envmap_metadata(envmap, format)};
    if (envmap == "cube") return {Layout::exr_cube, envmap_metadata(envmap, format)};
    if (width == 2 * height) return {Layout::latlong, "aspect ratio 2:1"};
    if (3 * width == 4 * height) return {Layout::hcross, "aspect ratio 4:3"};
    if (4 * width == 3 * height) return {Layout::vcross, "aspect ratio 3:4"};
    if (width == 6 * height) return {Layout::hstrip, "aspect ratio 6:1"};
    if (6 * width == height) return {Layout::vstrip, "aspect ratio 1:6"};
    if (width == height)
        throw_bad_input("layout: " + quote(path) + ": a square image (" + size_text(width, height) +
                        ") is an angular probe or a mirror ball; say which with " + flag(Option::layout) + " angular or " + flag(Option::layout) + " mirrorball");
    throw_bad_input("layout: " + quote(path) + ": no layout has the size " + size_text(width, height) +
                    " (2:1 latlong, 4:3 hcross, 3:4 vcross, 6:1 hstrip, 1:6 vstrip, square angular or mirrorball); "
                    "name one with " + flag(Option::layout));
}

CubeArrangement cube_arrangement(Layout layout, int width, int height, const std::string& path,
                                 const std::array<FaceTransform, 6>& transforms) {
    struct Cell {
        int face, col, row, rotate;
    };
    std::vector<Cell> cells;
    int cols = 0, rows = 0;
    switch (layout) {
        case Layout::hcross:
            cols = 4, rows = 3;
            cells = {{2, 1, 0, 0}, {1, 0, 1, 0}, {4, 1, 1, 0}, {0, 2, 1, 0}, {5, 3, 1, 0}, {3, 1, 2, 0}};
            break;
        case Layout::vcross:
            cols = 3, rows = 4;
            cells = {{2, 1, 0, 0}, {1, 0, 1, 0}, {4, 1, 1, 0}, {0, 2, 1, 0}, {3, 1, 2, 0}, {5, 1, 3, 180}};
            break;
        case Layout::hstrip:
            cols = 6, rows = 1;
            for (int f = 0; f < 6; ++f) cells.push_back({f, f, 0, 0});
            break;
        case Layout::vstrip:
        case Layout::exr_cube:
            cols = 1, rows = 6;
            for (int f = 0; f < 6; ++f) cells.push_back({f, 0, f, 0});
            break;
        default: throw Error(ExitCode::internal, "cube_arrangement: not a single-image cube layout");
    }
    if (width % cols != 0 || height % rows != 0 || width / cols != height / rows || width == 0)
        throw_bad_input("layout: " + quote(path) + ": " + size_text(width, height) + " does not split into a " + std::to_string(cols) +
                        "x" + std::to_string(rows) + " grid of square faces for " + to_string(layout));
    CubeArrangement a;
    a.face_size = width / cols;
    a.grid = layout == Layout::exr_cube ? CubeGrid::points : CubeGrid::cells;
    const std::array<Mat3, 6> exr = layout == Layout::exr_cube ? openexr_cube_frames() : std::array<Mat3, 6>{};
    a.faces.resize(6);
    std::vector<bool> used(static_cast<std::size_t>(cols * rows), false);
    for (const Cell& c : cells) {
        const FaceTransform& t = transforms[static_cast<std::size_t>(c.face)];
        const Mat3 base = layout == Layout::exr_cube ? exr[static_cast<std::size_t>(c.face)]
                                                     : transformed_face_frame(standard_face_frame(c.face), c.rotate, false, false);
        a.faces[static_cast<std::size_t>(c.face)] =
            FaceRegion{c.face, c.col * a.face_size, c.row * a.face_size, transformed_face_frame(base, t.rotate_cw, t.flip_x, t.flip_y)};
        used[static_cast<std::size_t>(c.row * cols + c.col)] = true;
    }
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
            if (used[static_cast<std::size_t>(r * cols + c)]) continue;
            const char* vertical = r == 0 ? "top" : r == rows - 1 ? "bottom" : "middle";
            const char* horizontal = c == 0 ? "left" : c == cols - 1 ? "right" : "middle";
            std::string name = std::string(vertical) + "-" + horizontal + " blank (column " + std::to_string(c) + ", row " + std::to_string(r) + ")";
            a.blanks.push_back({name, c * a.face_size, r * a.face_size, a.face_size, a.face_size});
        }
    return a;
}

bool has_face_placeholder(const std::string& path) { return path.find("{face}") != std::string::npos; }

FaceFiles resolve_face_pattern(const std::string& pattern, const std::optional<std::array<std::string, 6>>& names) {
    std::vector<std::pair<std::string, std::array<std::string, 6>>> spellings;
    if (names) {
        spellings.push_back({flag(Option::face_names), *names});
    } else {
        spellings = {{"px nx py ny pz nz", {"px", "nx", "py", "ny", "pz", "nz"}},
                     {"PX NX PY NY PZ NZ", {"PX", "NX", "PY", "NY", "PZ", "NZ"}},
                     {"posx negx posy negy posz negz", {"posx", "negx", "posy", "negy", "posz", "negz"}},
                     {"+x -x +y -y +z -z", {"+x", "-x", "+y", "-y", "+z", "-z"}},
                     {"+X -X +Y -Y +Z -Z", {"+X", "-X", "+Y", "-Y", "+Z", "-Z"}}};
    }
    auto substitute = [&](const std::string& face) {
        std::string p = pattern;
        for (std::size_t at; (at = p.find("{face}")) != std::string::npos;) p.replace(at, 6, face);
        return p;
    };
    std::vector<FaceFiles> found;
    for (const auto& [label, faces] : spellings) {
        FaceFiles ff;
        ff.spelling = label;
        bool all = true;
        for (int f = 0; f < 6; ++f) {
            ff.paths[static_cast<std::size_t>(f)] = substitute(faces[static_cast<std::size_t>(f)]);
            std::error_code ec;
            all = all && std::filesystem::exists(ff.paths[static_cast<std::size_t>(f)], ec);
        }
        if (all) found.push_back(ff);
    }
    if (found.size() == 1) return found[0];
    if (found.size() > 1)
        throw_bad_input("faces: " + quote(pattern) + ": more than one spelling of the faces exists (" + found[0].spelling + "; " +
                        found[1].spelling + "); name the files with " + flag(Option::face_names));
    if (!names) {
        bool ambiguous = true;
        for (const char* f : {"right", "left", "top", "bottom", "front", "back"}) ambiguous = ambiguous && std::filesystem::exists(substitute(f));
        if (ambiguous)
            throw_bad_input("faces: " + quote(pattern) +
                            ": right/left/top/bottom/front/back is ambiguous (engines disagree on which is +Z); name the files "
                            "in +X,-X,+Y,-Y,+Z,-Z order with " + flag(Option::face_names) + ", e.g. " + flag(Option::face_names) + " right,left,top,bottom,front,back");
    }
    std::string tried;
    for (const auto& s : spellings) tried += (tried.empty() ? "" : "; ") + s.first;
    throw_bad_input("faces: " + quote(pattern) + ": no spelling finds all six face files (tried " + tried + ")");
}

}  // namespace shprobe
