// Regenerates the small samples in testdata/ (run on purpose: `scripts/update-testdata.sh`).
//
// sample_sky.exr: 256×128 half-float ZIP lat-long map of a procedural sky — a blue gradient above the
// horizon, a warm sun 35° up toward +X+Z, a darker ground — small enough to commit, rich enough that
// every order-2 coefficient is non-zero.
// sample_cross.exr: the same sky as a 48×64 vertical cross (16×16 faces, −Z turned 180° as HDRShop
// stores it), half-float ZIP, for the golden results of the cube path.
#include <shprobe/cube.h>
#include <shprobe/latlong.h>
#include <shprobe/layout.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace {

// The procedural sky in direction d, as RGB.
void sky(const shprobe::Vec3& d, float* p) {
    const double elevation = 35.0 * M_PI / 180, azimuth = 40.0 * M_PI / 180;
    const shprobe::Vec3 sun{std::sin(azimuth) * std::cos(elevation), std::sin(elevation), std::cos(azimuth) * std::cos(elevation)};
    double r, g, b;
    if (d.y >= 0) {
        const double t = std::pow(1 - d.y, 3);
        r = 0.25 + 0.55 * t;
        g = 0.45 + 0.40 * t;
        b = 0.95 + 0.05 * t;
    } else {
        r = 0.18;
        g = 0.15;
        b = 0.12;
    }
    const double c = d.x * sun.x + d.y * sun.y + d.z * sun.z;
    const double disc = c > std::cos(2.5 * M_PI / 180) ? 400.0 : 0.0;
    const double glow = 2.0 * std::pow(std::max(0.0, c), 64);
    p[0] = static_cast<float>(r + disc * 1.00 + glow * 1.0);
    p[1] = static_cast<float>(g + disc * 0.85 + glow * 0.8);
    p[2] = static_cast<float>(b + disc * 0.65 + glow * 0.5);
}

bool write(const std::string& path, int w, int h, const std::vector<float>& px) {
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(w, h, 3, OIIO::TypeHalf);
    spec.attribute("compression", "zip");
    spec.attribute("oiio:ColorSpace", "Linear");
    spec.attribute("DateTime", "2026:12:14 00:00:00");  // fixed, so regenerating gives the same bytes
    if (!out || !out->open(path, spec) || !out->write_image(OIIO::TypeFloat, px.data()) || !out->close()) {
        std::fprintf(stderr, "make_testdata: cannot write %s\n", path.c_str());
        return false;
    }
    std::printf("wrote %s\n", path.c_str());
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_testdata DIR\n");
        return 2;
    }
    const std::string dir = argv[1];
    const int w = 256, h = 128;
    std::vector<float> px(static_cast<std::size_t>(w) * h * 3);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) sky(shprobe::latlong_direction((x + 0.5) / w, (y + 0.5) / h), &px[(static_cast<std::size_t>(y) * w + x) * 3]);
    if (!write(dir + "/sample_sky.exr", w, h, px)) return 1;

    const int face = 16;
    const shprobe::CubeArrangement cross = shprobe::cube_arrangement(shprobe::Layout::vcross, 3 * face, 4 * face, "sample_cross.exr");
    std::vector<float> cx(static_cast<std::size_t>(3 * face) * 4 * face * 3, 0.0f);
    for (const shprobe::FaceRegion& r : cross.faces)
        for (int b = 0; b < face; ++b)
            for (int a = 0; a < face; ++a)
                sky(shprobe::cube_texel_direction(r.frame, face, shprobe::CubeGrid::cells, a, b),
                    &cx[(static_cast<std::size_t>(r.y + b) * 3 * face + r.x + a) * 3]);
    if (!write(dir + "/sample_cross.exr", 3 * face, 4 * face, cx)) return 1;
    return 0;
}
