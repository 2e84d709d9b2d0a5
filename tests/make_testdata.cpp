// Regenerates the small samples in testdata/ (run on purpose: `scripts/update-testdata.sh`).
//
// sample_sky.exr: 256×128 half-float ZIP lat-long map of a procedural sky — a blue gradient above the
// horizon, a warm sun 35° up toward +X+Z, a darker ground — small enough to commit, rich enough that
// every order-2 coefficient is non-zero.
#include <shprobe/latlong.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_testdata DIR\n");
        return 2;
    }
    const std::string dir = argv[1];
    const int w = 256, h = 128;
    std::vector<float> px(static_cast<std::size_t>(w) * h * 3);
    const double elevation = 35.0 * M_PI / 180, azimuth = 40.0 * M_PI / 180;
    const shprobe::Vec3 sun{std::sin(azimuth) * std::cos(elevation), std::sin(elevation), std::cos(azimuth) * std::cos(elevation)};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const shprobe::Vec3 d = shprobe::latlong_direction((x + 0.5) / w, (y + 0.5) / h);
            const double up = d.y;
            double r, g, b;
            if (up >= 0) {
                const double t = std::pow(1 - up, 3);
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
            float* p = &px[(static_cast<std::size_t>(y) * w + x) * 3];
            p[0] = static_cast<float>(r + disc * 1.00 + glow * 1.0);
            p[1] = static_cast<float>(g + disc * 0.85 + glow * 0.8);
            p[2] = static_cast<float>(b + disc * 0.65 + glow * 0.5);
        }
    const std::string path = dir + "/sample_sky.exr";
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(w, h, 3, OIIO::TypeHalf);
    spec.attribute("compression", "zip");
    spec.attribute("oiio:ColorSpace", "Linear");
    if (!out || !out->open(path, spec) || !out->write_image(OIIO::TypeFloat, px.data()) || !out->close()) {
        std::fprintf(stderr, "make_testdata: cannot write %s\n", path.c_str());
        return 1;
    }
    std::printf("wrote %s\n", path.c_str());
    return 0;
}
