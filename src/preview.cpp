#include <shprobe/preview.h>

#include <shprobe/reconstruct.h>

#include <shprobe/error.h>
#include <shprobe/latlong.h>

#include "parallel.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>

namespace shprobe {

namespace {

constexpr double pi = std::numbers::pi;
constexpr float ink = 0.92f;          // labels and light marks
constexpr float dim_ink = 0.55f;      // "not available" notes
constexpr float shadow = 0.0f;        // the dark side of marks drawn over pictures

// ---------------------------------------------------------------------------------------------------
// Layout. All the numbers of the header's diagram live here.

constexpr int margin = 16;
constexpr int map_width = 512, map_height = 256;
constexpr int sphere_size = 248;
constexpr int top_label_y = 8, label_height = 24;
constexpr int map_y = 32;
constexpr int axis_text_y = 291;
constexpr int group_label_y = 304;
constexpr int sphere_y = 328;
constexpr int caption_y = 580;
constexpr int footer_y = 612;
constexpr int right_x = margin + map_width + margin;  // 544

int sphere_x(int k) { return margin + k * (sphere_size + margin); }

// ---------------------------------------------------------------------------------------------------
// A 5×7 bitmap font (with two rows of descenders below), designed for this preview. Each glyph is
// up to nine rows of five columns, '#' ink, '.' none, rows separated by spaces; missing rows are empty.

constexpr int glyph_width = 5, glyph_rows = 9, glyph_advance = 6;

struct GlyphArt {
    char c;
    const char* rows;
};

constexpr GlyphArt glyph_art[] = {
    {'A', ".###. #...# #...# ##### #...# #...# #...#"}, {'B', "####. #...# #...# ####. #...# #...# ####."},
    {'C', ".###. #...# #.... #.... #.... #...# .###."}, {'D', "####. #...# #...# #...# #...# #...# ####."},
    {'E', "##### #.... #.... ####. #.... #.... #####"}, {'F', "##### #.... #.... ####. #.... #.... #...."},
    {'G', ".###. #...# #.... #.### #...# #...# .####"}, {'H', "#...# #...# #...# ##### #...# #...# #...#"},
    {'I', ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###."}, {'J', "..### ...#. ...#. ...#. ...#. #..#. .##.."},
    {'K', "#...# #..#. #.#.. ##... #.#.. #..#. #...#"}, {'L', "#.... #.... #.... #.... #.... #.... #####"},
    {'M', "#...# ##.## #.#.# #.#.# #...# #...# #...#"}, {'N', "#...# #...# ##..# #.#.# #..## #...# #...#"},
    {'O', ".###. #...# #...# #...# #...# #...# .###."}, {'P', "####. #...# #...# ####. #.... #.... #...."},
    {'Q', ".###. #...# #...# #...# #.#.# #..#. .##.#"}, {'R', "####. #...# #...# ####. #.#.. #..#. #...#"},
    {'S', ".###. #...# #.... .###. ....# #...# .###."}, {'T', "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#.."},
    {'U', "#...# #...# #...# #...# #...# #...# .###."}, {'V', "#...# #...# #...# #...# #...# .#.#. ..#.."},
    {'W', "#...# #...# #...# #.#.# #.#.# #.#.# .#.#."}, {'X', "#...# #...# .#.#. ..#.. .#.#. #...# #...#"},
    {'Y', "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#.."}, {'Z', "##### ....# ...#. ..#.. .#... #.... #####"},

    {'a', "..... ..... .###. ....# .#### #...# .####"}, {'b', "#.... #.... ####. #...# #...# #...# ####."},
    {'c', "..... ..... .###. #.... #.... #...# .###."}, {'d', "....# ....# .#### #...# #...# #...# .####"},
    {'e', "..... ..... .###. #...# ##### #.... .###."}, {'f', "..##. .#... .#... ###.. .#... .#... .#..."},
    {'g', "..... ..... .#### #...# #...# #...# .#### ....# .###."}, {'h', "#.... #.... ####. #...# #...# #...# #...#"},
    {'i', "..#.. ..... .##.. ..#.. ..#.. ..#.. .###."}, {'j', "...#. ..... ..##. ...#. ...#. ...#. ...#. #..#. .##.."},
    {'k', "#.... #.... #..#. #.#.. ##... #.#.. #..#."}, {'l', ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###."},
    {'m', "..... ..... ##.#. #.#.# #.#.# #.#.# #.#.#"}, {'n', "..... ..... ####. #...# #...# #...# #...#"},
    {'o', "..... ..... .###. #...# #...# #...# .###."}, {'p', "..... ..... ####. #...# #...# #...# ####. #.... #...."},
    {'q', "..... ..... .#### #...# #...# #...# .#### ....# ....#"}, {'r', "..... ..... #.##. ##..# #.... #.... #...."},
    {'s', "..... ..... .###. #.... .###. ....# ####."}, {'t', ".#... .#... ###.. .#... .#... .#..# ..##."},
    {'u', "..... ..... #...# #...# #...# #..## .##.#"}, {'v', "..... ..... #...# #...# #...# .#.#. ..#.."},
    {'w', "..... ..... #...# #...# #.#.# #.#.# .#.#."}, {'x', "..... ..... #...# .#.#. ..#.. .#.#. #...#"},
    {'y', "..... ..... #...# #...# #...# #...# .#### ....# .###."}, {'z', "..... ..... ##### ...#. ..#.. .#... #####"},

    {'0', ".###. #...# #..## #.#.# ##..# #...# .###."}, {'1', "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###."},
    {'2', ".###. #...# ....# ...#. ..#.. .#... #####"}, {'3', "####. ....# ....# .###. ....# ....# ####."},
    {'4', "...#. ..##. .#.#. #..#. ##### ...#. ...#."}, {'5', "##### #.... ####. ....# ....# #...# .###."},
    {'6', "..##. .#... #.... ####. #...# #...# .###."}, {'7', "##### ....# ...#. ..#.. .#... .#... .#..."},
    {'8', ".###. #...# #...# .###. #...# #...# .###."}, {'9', ".###. #...# #...# .#### ....# ...#. .##.."},

    {' ', ""},
    {'(', "...#. ..#.. .#... .#... .#... ..#.. ...#."}, {')', ".#... ..#.. ...#. ...#. ...#. ..#.. .#..."},
    {'[', ".###. .#... .#... .#... .#... .#... .###."}, {']', ".###. ...#. ...#. ...#. ...#. ...#. .###."},
    {'+', "..... ..#.. ..#.. ##### ..#.. ..#.. ....."}, {'-', "..... ..... ..... ##### ..... ..... ....."},
    {'.', "..... ..... ..... ..... ..... .##.. .##.."}, {',', "..... ..... ..... ..... ..... .##.. .##.. ..#.. .#..."},
    {':', "..... .##.. .##.. ..... .##.. .##.. ....."}, {';', "..... .##.. .##.. ..... .##.. .##.. ..#.. .#..."}, {'/', "....# ....# ...#. ..#.. .#... #.... #...."},
    {'=', "..... ..... ##### ..... ##### ..... ....."}, {'%', "##..# ##..# ...#. ..#.. .#... #..## #..##"},
    {'\'', "..#.. ..#.. .#... ..... ..... ..... ....."}, {'_', "..... ..... ..... ..... ..... ..... #####"},
    {'!', "..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#.."}, {'?', ".###. #...# ....# ...#. ..#.. ..... ..#.."},
    {'<', "...#. ..#.. .#... #.... .#... ..#.. ...#."}, {'>', ".#... ..#.. ...#. ....# ...#. ..#.. .#..."},
    {'*', "..... ..#.. #.#.# .###. #.#.# ..#.. ....."}, {'^', "..#.. .#.#. #...# ..... ..... ..... ....."},
};

// Rows of bits (bit 4 = leftmost column) for every byte; unknown characters get a hollow box.
using GlyphBits = std::array<unsigned char, glyph_rows>;

const std::array<GlyphBits, 256>& font() {
    static const std::array<GlyphBits, 256> table = [] {
        std::array<GlyphBits, 256> t{};
        const GlyphBits box = {0x1f, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1f, 0, 0};
        t.fill(box);
        for (const GlyphArt& g : glyph_art) {
            GlyphBits bits{};
            int row = 0, col = 0;
            for (const char* p = g.rows; *p; ++p) {
                if (*p == ' ') {
                    ++row;
                    col = 0;
                    continue;
                }
                if (*p == '#') bits[static_cast<std::size_t>(row)] |= static_cast<unsigned char>(1u << (glyph_width - 1 - col));
                ++col;
            }
            t[static_cast<unsigned char>(g.c)] = bits;
        }
        return t;
    }();
    return table;
}

int text_width(const std::string& text, int scale) {
    return text.empty() ? 0 : (static_cast<int>(text.size()) * glyph_advance - 1) * scale;
}

// ---------------------------------------------------------------------------------------------------
// The canvas holds display values (after the display transform) in [0, 1].

struct Canvas {
    int width, height;
    std::vector<float> rgb;

    Canvas(int w, int h, float fill) : width(w), height(h), rgb(static_cast<std::size_t>(w) * h * 3, fill) {}

    void put(int x, int y, float r, float g, float b) {
        if (x < 0 || y < 0 || x >= width || y >= height) return;
        float* p = &rgb[(static_cast<std::size_t>(y) * width + x) * 3];
        p[0] = r;
        p[1] = g;
        p[2] = b;
    }
    void put(int x, int y, float v) { put(x, y, v, v, v); }

    void text(int x, int y, const std::string& s, int scale, float value) {
        const auto& f = font();
        for (std::size_t i = 0; i < s.size(); ++i) {
            const GlyphBits& g = f[static_cast<unsigned char>(s[i])];
            const int gx = x + static_cast<int>(i) * glyph_advance * scale;
            for (int row = 0; row < glyph_rows; ++row)
                for (int col = 0; col < glyph_width; ++col)
                    if (g[static_cast<std::size_t>(row)] & (1u << (glyph_width - 1 - col)))
                        for (int sy = 0; sy < scale; ++sy)
                            for (int sx = 0; sx < scale; ++sx) put(gx + col * scale + sx, y + row * scale + sy, value);
        }
    }
    // Light text with a dark outline, readable over any picture.
    void outlined_text(int x, int y, const std::string& s, int scale) {
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx)
                if (dx != 0 || dy != 0) text(x + dx, y + dy, s, scale, shadow);
        text(x, y, s, scale, ink);
    }
    // Four ticks pointing at the pixel centre (cx, cy) from 7 to 15 px away, light with a dark
    // outline, leaving what they point at in view; clipped to `clip`.
    void crosshair(double cx, double cy, const PreviewRect& clip) {
        const int x0 = static_cast<int>(std::floor(cx)), y0 = static_cast<int>(std::floor(cy));
        auto ticks = [&](int from, int to, int half_width, float value) {
            for (int t = from; t <= to; ++t)
                for (int s = -half_width; s <= half_width; ++s)
                    for (const auto& [dx, dy] : {std::pair{t, s}, std::pair{-t, s}, std::pair{s, t}, std::pair{s, -t}})
                        if (clip.contains(x0 + dx, y0 + dy)) put(x0 + dx, y0 + dy, value);
        };
        ticks(6, 16, 1, shadow);
        ticks(7, 15, 0, ink);
    }
};

// ---------------------------------------------------------------------------------------------------

double luminance(const RGB& c) { return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]; }

// A panel of linear values (scaled by k) and, for spheres, the disc's coverage of each pixel.
struct Panel {
    int width, height;
    std::vector<float> rgb;
    std::vector<float> coverage;  // empty: fully covered
    std::vector<unsigned char> negative;  // per pixel: some channel was below 0 (set by apply_display)
};

void store(float* p, const RGB& c, double k) {
    for (int i = 0; i < 3; ++i) p[i] = static_cast<float>(c[static_cast<std::size_t>(i)] * k);
}

// The canonical direction through the centre of pixel (x, y) of a lat-long panel.
Vec3 map_direction(int x, int y, int w, int h) { return latlong_direction((x + 0.5) / w, (y + 0.5) / h); }

// Where a canonical direction falls on a W×H lat-long panel: pixel coordinates (x, y), continuous.
std::pair<double, double> map_position(const Vec3& d, int w, int h) {
    const double phi = std::atan2(d.x, d.z);
    const double lat = std::asin(std::clamp(d.y, -1.0, 1.0));
    return {(phi / (2 * pi) + 0.5) * w, (0.5 - lat / pi) * h};
}

// How a panel's rows are run: on `threads` threads, asking `cancelled` (when given) before each.
struct Work {
    int threads = 1;
    const std::function<bool()>* cancelled = nullptr;
    template <typename Row>
    void rows(int n, Row&& row) const {
        detail::parallel_for(n, threads, [&](int y) {
            if (cancelled && *cancelled && (*cancelled)()) throw Error(ExitCode::interrupted, "preview: interrupted");
            row(y);
        });
    }
};

Panel source_panel(const RadianceGrid& grid, double k, const Work& work) {
    Panel p{map_width, map_height, std::vector<float>(static_cast<std::size_t>(map_width) * map_height * 3), {}, {}};
    work.rows(map_height, [&](int y) {
        // The grid cell holding the pixel's centre: both grids share the lat-long cell convention.
        const int j = std::min(grid.height - 1, static_cast<int>((y + 0.5) * grid.height / map_height));
        for (int x = 0; x < map_width; ++x) {
            const int i = std::min(grid.width - 1, static_cast<int>((x + 0.5) * grid.width / map_width));
            const double* c = &grid.rgb[(static_cast<std::size_t>(j) * grid.width + i) * 3];
            store(&p.rgb[(static_cast<std::size_t>(y) * map_width + x) * 3], {c[0], c[1], c[2]}, k);
        }
    });
    return p;
}

// A sphere seen orthographically: `front` from canonical +Z (screen right = −X), else from −Z
// (screen right = +X); screen up is +Y. `irradiance` gives E for a canonical normal.
using IrradianceRow = std::function<void(std::span<const Vec3>, std::span<RGB>)>;

Panel sphere_panel(bool front, const IrradianceRow& irradiance, double k, const Work& work) {
    Panel p{sphere_size, sphere_size, std::vector<float>(static_cast<std::size_t>(sphere_size) * sphere_size * 3),
            std::vector<float>(static_cast<std::size_t>(sphere_size) * sphere_size), {}};
    const double R = preview_sphere_radius, c0 = preview_sphere_centre;
    constexpr int sub = 4;
    work.rows(sphere_size, [&](int y) {
        std::vector<Vec3> normals;
        std::vector<std::size_t> pixels;
        for (int x = 0; x < sphere_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * sphere_size + x;
            int inside = 0;
            for (int sy = 0; sy < sub; ++sy)
                for (int sx = 0; sx < sub; ++sx) {
                    const double u = (x + (sx + 0.5) / sub - c0) / R, v = (c0 - (y + (sy + 0.5) / sub)) / R;
                    inside += u * u + v * v <= 1 ? 1 : 0;
                }
            p.coverage[i] = static_cast<float>(inside) / (sub * sub);
            if (inside == 0) continue;
            // The shading at the pixel centre, pulled onto the disc for rim pixels.
            double u = (x + 0.5 - c0) / R, v = (c0 - (y + 0.5)) / R;
            const double r = std::hypot(u, v);
            if (r > 1) u /= r, v /= r;
            const double z = std::sqrt(std::max(0.0, 1 - u * u - v * v));
            normals.push_back(normalized(front ? Vec3{-u, v, z} : Vec3{u, v, -z}));
            pixels.push_back(i);
        }
        std::vector<RGB> e(normals.size());
        irradiance(normals, e);
        for (std::size_t n = 0; n < e.size(); ++n) {
            for (double& ch : e[n]) ch *= preview_albedo / pi;
            store(&p.rgb[pixels[n] * 3], e[n], k);
        }
    });
    return p;
}

void apply_display(Panel& p, const DisplayTransform& display) {
    const std::size_t n = static_cast<std::size_t>(p.width) * p.height;
    p.negative.assign(n, 0);
    for (std::size_t i = 0; i < n; ++i)
        p.negative[i] = p.rgb[i * 3] < 0 || p.rgb[i * 3 + 1] < 0 || p.rgb[i * 3 + 2] < 0 ? 1 : 0;
    display(p.rgb.data(), n);
}

void blit(Canvas& canvas, const Panel& p, const PreviewRect& at) {
    for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * p.width + x;
            const float a = p.coverage.empty() ? 1.0f : p.coverage[i];
            float* dst = &canvas.rgb[(static_cast<std::size_t>(at.y + y) * canvas.width + at.x + x) * 3];
            for (int c = 0; c < 3; ++c) {
                float v = p.rgb[i * 3 + c];
                if (!std::isfinite(v)) v = 0;
                v = std::clamp(v, 0.0f, 1.0f);
                dst[c] = a * v + (1 - a) * dst[c];
            }
            // Negative values (the ringing of a truncated SH) are hatched, not hidden as black.
            const int cx = at.x + x, cy = at.y + y;
            if (!p.negative.empty() && p.negative[i] && a >= 0.5f && (cx + cy) % preview_hatch_period == 0)
                for (int c = 0; c < 3; ++c) dst[c] = preview_hatch[static_cast<std::size_t>(c)];
        }
}

// "+X" … for an output direction that is an axis, else "".
std::string axis_name(const Vec3& d) {
    constexpr double tol = 1e-9;
    const double v[3] = {d.x, d.y, d.z};
    for (int a = 0; a < 3; ++a) {
        const bool others_zero = std::abs(v[(a + 1) % 3]) < tol && std::abs(v[(a + 2) % 3]) < tol;
        if (others_zero && std::abs(std::abs(v[a]) - 1) < tol) return std::string(v[a] > 0 ? "+" : "-") + "XYZ"[a];
    }
    return "";
}

// The six output axes on a lat-long panel at `at`: names of axes on the equator go below the panel,
// the poles' to the left of the top and bottom rows, any other inside the picture.
void draw_axis_marks(Canvas& canvas, const PreviewRect& at, const Mat3& frame) {
    const Mat3 to_canonical = transpose(frame);
    for (int a = 0; a < 6; ++a) {
        Vec3 e{};
        (a / 2 == 0 ? e.x : a / 2 == 1 ? e.y : e.z) = a % 2 == 0 ? 1.0 : -1.0;
        const std::string name = std::string(a % 2 == 0 ? "+" : "-") + "XYZ"[a / 2];
        const Vec3 d = to_canonical * e;
        const int w = text_width(name, 1);
        if (std::abs(d.y) > 1 - 1e-9) {
            const int y = d.y > 0 ? at.y : at.y + at.height - 7;
            canvas.text(at.x - w - 3, y, name, 1, ink);
            continue;
        }
        const auto [px, py] = map_position(d, at.width, at.height);
        if (std::abs(d.y) < 1e-9) {
            // On the equator: a tick under the panel and the name beneath (twice at the seam).
            for (double x : {px, px - at.width, px + at.width}) {
                const int ix = at.x + static_cast<int>(std::floor(x));
                if (ix < at.x - 1 || ix > at.x + at.width) continue;
                const int cx = std::clamp(ix, at.x, at.x + at.width - 1);
                canvas.put(cx, at.y + at.height, ink);
                canvas.put(cx, at.y + at.height + 1, ink);
                canvas.text(std::clamp(cx - w / 2, at.x, at.x + at.width - w), axis_text_y, name, 1, ink);
            }
            continue;
        }
        canvas.outlined_text(at.x + std::clamp(static_cast<int>(px) - w / 2, 1, at.width - w - 1),
                             at.y + std::clamp(static_cast<int>(py) - 3, 1, at.height - 8), name, 1);
    }
}

// The rim marks of a sphere: the output names of the canonical axes at the screen's edges.
void draw_sphere_marks(Canvas& canvas, const PreviewRect& at, bool front, const Mat3& frame) {
    const Vec3 right = front ? Vec3{-1, 0, 0} : Vec3{1, 0, 0};
    const Vec3 left{-right.x, 0, 0};
    const int c = static_cast<int>(preview_sphere_centre), r = static_cast<int>(preview_sphere_radius);
    auto mark = [&](const Vec3& canonical, int x, int y) {
        const std::string name = axis_name(frame * canonical);
        if (!name.empty()) canvas.text(at.x + x - text_width(name, 1) / 2, at.y + y - 3, name, 1, ink);
    };
    mark(right, c + r + 6, c);
    mark(left, c - r - 6, c);
    mark({0, 1, 0}, c, c - r - 6);
    mark({0, -1, 0}, c, c + r + 7);
}

std::string format(const char* fmt, double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, fmt, v);
    return buf;
}

}  // namespace

PreviewRect preview_panel_rect(PreviewPanel panel) {
    switch (panel) {
        case PreviewPanel::source: return {margin, map_y, map_width, map_height};
        case PreviewPanel::irradiance: return {right_x, map_y, map_width, map_height};
        case PreviewPanel::sh_front: return {sphere_x(0), sphere_y, sphere_size, sphere_size};
        case PreviewPanel::sh_back: return {sphere_x(1), sphere_y, sphere_size, sphere_size};
        case PreviewPanel::reference_front: return {sphere_x(2), sphere_y, sphere_size, sphere_size};
        case PreviewPanel::reference_back: return {sphere_x(3), sphere_y, sphere_size, sphere_size};
    }
    return {};
}

PreviewRect preview_label_rect(PreviewPanel panel) {
    const PreviewRect p = preview_panel_rect(panel);
    if (panel == PreviewPanel::source || panel == PreviewPanel::irradiance) return {p.x, top_label_y, p.width, label_height};
    return {p.x, caption_y, p.width, label_height};
}

PreviewRect preview_group_label_rect(bool reference) { return {reference ? right_x : margin, group_label_y, map_width, label_height}; }

void srgb_display_transform(float* rgb, std::size_t pixels) {
    for (std::size_t i = 0; i < pixels * 3; ++i) {
        float v = rgb[i];
        v = std::isnan(v) ? 0.0f : std::clamp(v, 0.0f, 1.0f);
        rgb[i] = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
    }
}

namespace {

// L̄ = E_00 Y_00 / π in luminance; 0 when it is not positive and finite.
double mean_radiance(const SHCoefficients& irradiance) {
    if (irradiance.values.empty()) return 0;
    const double y00 = 0.5 / std::sqrt(pi);
    const double l = luminance(irradiance.values[0]) * y00 / pi;
    return l > 0 && std::isfinite(l) ? l : 0;
}

void irradiance_rows(const SHCoefficients& irradiance, const Mat3& frame_matrix, int width, int height, const Work& work, float* out) {
    work.rows(height, [&](int y) {
        for (int x = 0; x < width; ++x)
            store(&out[(static_cast<std::size_t>(y) * width + x) * 3], evaluate(irradiance, frame_matrix * map_direction(x, y, width, height)), 1.0);
    });
}

}  // namespace

double preview_scale(const SHCoefficients& irradiance, double exposure_ev) {
    const double gain = std::exp2(exposure_ev);
    const double l = mean_radiance(irradiance);
    return l > 0 ? gain * preview_key / l : gain;
}

std::vector<float> irradiance_latlong(const SHCoefficients& irradiance, const Mat3& frame_matrix, int width, int height) {
    std::vector<float> out(static_cast<std::size_t>(width) * height * 3);
    irradiance_rows(irradiance, frame_matrix, width, height, Work{}, out.data());
    return out;
}

PreviewImage render_preview(const PreviewInputs& in, const PreviewOptions& options) {
    if (in.irradiance.values.empty() || in.irradiance.values.size() != static_cast<std::size_t>(coefficient_count(in.irradiance.order)))
        throw_usage("preview: irradiance: expected (order+1)^2 coefficients, got " + std::to_string(in.irradiance.values.size()));
    if (in.source) {
        const RadianceGrid& g = *in.source;
        if (g.width < 1 || g.height < 1 || g.rgb.size() != static_cast<std::size_t>(g.width) * g.height * 3)
            throw_usage("preview: source: a " + std::to_string(g.width) + "x" + std::to_string(g.height) + " grid needs " +
                        std::to_string(static_cast<long long>(g.width) * g.height * 3) + " values, got " + std::to_string(g.rgb.size()));
    }
    const DisplayTransform display = options.display ? options.display : DisplayTransform(srgb_display_transform);
    const double k = preview_scale(in.irradiance, options.exposure_ev);
    const Mat3& M = in.frame_matrix;
    const Work work{detail::resolve_threads(options.threads), &options.cancelled};

    Canvas canvas(preview_width, preview_height, preview_background);

    // The irradiance map (E/π), and its brightest pixel (first in row order among equals).
    Panel irr{map_width, map_height, std::vector<float>(static_cast<std::size_t>(map_width) * map_height * 3), {}, {}};
    irradiance_rows(in.irradiance, M, map_width, map_height, work, irr.rgb.data());
    std::size_t brightest = 0;
    for (std::size_t i = 0; i < static_cast<std::size_t>(map_width) * map_height; ++i)
        if (luminance({irr.rgb[i * 3], irr.rgb[i * 3 + 1], irr.rgb[i * 3 + 2]}) >
            luminance({irr.rgb[brightest * 3], irr.rgb[brightest * 3 + 1], irr.rgb[brightest * 3 + 2]}))
            brightest = i;
    for (float& v : irr.rgb) v = static_cast<float>(v * (k / pi));
    apply_display(irr, display);
    blit(canvas, irr, preview_panel_rect(PreviewPanel::irradiance));

    const PreviewRect src_rect = preview_panel_rect(PreviewPanel::source);
    if (in.source) {
        Panel src = source_panel(*in.source, k, work);
        apply_display(src, display);
        blit(canvas, src, src_rect);
    } else {
        for (int y = src_rect.y; y < src_rect.y + src_rect.height; ++y)
            for (int x = src_rect.x; x < src_rect.x + src_rect.width; ++x) canvas.put(x, y, 0.06f);
        const std::string note = "source not available";
        canvas.text(src_rect.x + (src_rect.width - text_width(note, 2)) / 2, src_rect.y + src_rect.height / 2 - 7, note, 2, dim_ink);
    }

    const auto sh = [&](std::span<const Vec3> n, std::span<RGB> out) {
        for (std::size_t i = 0; i < n.size(); ++i) out[i] = evaluate(in.irradiance, M * n[i]);
    };
    const std::pair<PreviewPanel, bool> sh_spheres[] = {{PreviewPanel::sh_front, true}, {PreviewPanel::sh_back, false}};
    const std::pair<PreviewPanel, bool> ref_spheres[] = {{PreviewPanel::reference_front, true}, {PreviewPanel::reference_back, false}};
    for (const auto& [panel, front] : sh_spheres) {
        Panel p = sphere_panel(front, sh, k, work);
        apply_display(p, display);
        blit(canvas, p, preview_panel_rect(panel));
    }
    if (in.reference) {
        for (const auto& [panel, front] : ref_spheres) {
            Panel p = sphere_panel(front, in.reference, k, work);
            apply_display(p, display);
            blit(canvas, p, preview_panel_rect(panel));
        }
    } else {
        const PreviewRect a = preview_panel_rect(PreviewPanel::reference_front);
        const std::string note = "reference not computed";
        canvas.text(a.x + (2 * sphere_size + margin - text_width(note, 2)) / 2, a.y + sphere_size / 2 - 7, note, 2, dim_ink);
    }

    // Labels, marks and the caption line, in display values.
    const int order = in.irradiance.order;
    auto label = [&](const PreviewRect& r, const std::string& s) { canvas.text(r.x + 2, r.y + 6, s, 2, ink); };
    label(preview_label_rect(PreviewPanel::source), "source");
    {
        const PreviewRect r = preview_label_rect(PreviewPanel::source);
        const std::string legend = "ticks: max E; hatched: <0";
        canvas.text(r.x + r.width - 2 - text_width(legend, 2), r.y + 6, legend, 2, ink);
    }
    label(preview_label_rect(PreviewPanel::irradiance), "irradiance E/pi, SH order " + std::to_string(order));
    label(preview_group_label_rect(false), "diffuse sphere lit by the SH");
    label(preview_group_label_rect(true), "diffuse sphere lit by the reference");
    const std::string front_axis = axis_name(M * Vec3{0, 0, 1}), back_axis = axis_name(M * Vec3{0, 0, -1});
    const std::string front = front_axis.empty() ? "front (map centre)" : "front, from " + front_axis;
    const std::string back = back_axis.empty() ? "back (map edge)" : "back, from " + back_axis;
    for (const auto& [panel, is_front] : {std::pair{PreviewPanel::sh_front, true}, std::pair{PreviewPanel::sh_back, false},
                                          std::pair{PreviewPanel::reference_front, true}, std::pair{PreviewPanel::reference_back, false}}) {
        const PreviewRect r = preview_label_rect(panel);
        const std::string& s = is_front ? front : back;
        canvas.text(r.x + (r.width - text_width(s, 2)) / 2, r.y + 4, s, 2, ink);
        if (panel == PreviewPanel::sh_front || panel == PreviewPanel::sh_back || in.reference)
            draw_sphere_marks(canvas, preview_panel_rect(panel), is_front, M);
    }
    draw_axis_marks(canvas, src_rect, M);
    draw_axis_marks(canvas, preview_panel_rect(PreviewPanel::irradiance), M);
    const double bx = static_cast<double>(brightest % map_width) + 0.5, by = static_cast<double>(brightest / map_width) + 0.5;
    for (PreviewPanel panel : {PreviewPanel::source, PreviewPanel::irradiance}) {
        const PreviewRect r = preview_panel_rect(panel);
        canvas.crosshair(r.x + bx, r.y + by, r);
    }
    // At 2x when it fits the width, else at 1x (a configuration's long display and view names), cut
    // short only beyond that.
    std::string footer = format("%+.2f EV", options.exposure_ev) + "; 18% = mean radiance " + format("%.4g", mean_radiance(in.irradiance)) +
                         "; albedo 0.8; " + options.display_name;
    const int footer_room = preview_width - 2 * margin;
    const int footer_scale = text_width(footer, 2) <= footer_room ? 2 : 1;
    const std::size_t most = static_cast<std::size_t>((footer_room + 1) / glyph_advance);
    if (footer.size() > most) footer = footer.substr(0, most - 3) + "...";
    canvas.text(margin, footer_y + (footer_scale == 2 ? 4 : 8), footer, footer_scale, ink);

    PreviewImage image{preview_width, preview_height, std::vector<unsigned char>(canvas.rgb.size())};
    for (std::size_t i = 0; i < canvas.rgb.size(); ++i)
        image.rgb[i] = static_cast<unsigned char>(std::lround(std::clamp(canvas.rgb[i], 0.0f, 1.0f) * 255.0f));
    return image;
}

std::string encode_png(const PreviewImage& image) {
    // An 8-bit RGB PNG written here with zlib (no OpenImageIO, so a preview never loads the module):
    // the signature, IHDR, one IDAT of the rows (each with filter type 0) deflated at level 9, IEND.
    // The bytes depend only on the pixels.
    const std::size_t stride = static_cast<std::size_t>(image.width) * 3;
    if (image.width <= 0 || image.height <= 0 || image.rgb.size() != stride * static_cast<std::size_t>(image.height))
        throw Error(ExitCode::internal, "preview: encode_png: the image is empty or its pixels do not match its size");
    std::string raw;
    raw.reserve((stride + 1) * static_cast<std::size_t>(image.height));
    for (int y = 0; y < image.height; ++y) {
        raw.push_back('\0');
        raw.append(reinterpret_cast<const char*>(image.rgb.data()) + static_cast<std::size_t>(y) * stride, stride);
    }
    uLongf packed_size = compressBound(static_cast<uLong>(raw.size()));
    std::string packed(packed_size, '\0');
    if (compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size, reinterpret_cast<const Bytef*>(raw.data()),
                  static_cast<uLong>(raw.size()), 9) != Z_OK)
        throw Error(ExitCode::internal, "preview: encode_png: zlib could not compress the image");
    packed.resize(packed_size);

    std::string png("\x89PNG\r\n\x1a\n", 8);
    const auto put32 = [](std::string& out, std::uint32_t v) {
        for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<char>((v >> shift) & 0xffu));
    };
    const auto chunk = [&](const char* type, const std::string& data) {
        put32(png, static_cast<std::uint32_t>(data.size()));
        const std::string body = std::string(type, 4) + data;
        png += body;
        put32(png, static_cast<std::uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(body.data()), static_cast<uInt>(body.size()))));
    };
    std::string header;
    put32(header, static_cast<std::uint32_t>(image.width));
    put32(header, static_cast<std::uint32_t>(image.height));
    header += std::string("\x08\x02\x00\x00\x00", 5);  // 8 bits, RGB, deflate, filter 0, no interlace
    chunk("IHDR", header);
    chunk("IDAT", packed);
    chunk("IEND", "");
    return png;
}

std::string preview_display_name(const DisplayProcessor& display) { return display.display() + " / " + display.view(); }

std::string preview_png(const PreviewSource& source, double exposure_ev, int threads, const std::function<bool()>& cancelled) {
    PreviewInputs inputs;
    inputs.irradiance = source.irradiance;
    inputs.frame_matrix = source.frame_matrix;
    std::shared_ptr<const ReferenceIrradiance> reference;
    if (source.grid) {
        inputs.source = *source.grid;
        if (source.reference) {
            reference = std::make_shared<const ReferenceIrradiance>(*source.grid);
            inputs.reference = [reference](std::span<const Vec3> d, std::span<RGB> out) { reference->evaluate(d, out); };
        }
    }
    PreviewOptions options;
    options.exposure_ev = exposure_ev;
    options.threads = threads;
    options.cancelled = cancelled;
    const ColourConfig config = source.config ? *source.config : ColourConfig::builtin();
    const auto display = std::make_shared<const DisplayProcessor>(config, source.working_space, 0.0, source.display, source.view);
    options.display = [display](float* rgb, std::size_t n) { display->apply(rgb, n); };
    options.display_name = preview_display_name(*display);
    return encode_png(render_preview(inputs, options));
}

}  // namespace shprobe
