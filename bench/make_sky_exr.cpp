// Writes a procedural sky with a small bright sun as a lat-long OpenEXR map of any size, a band of
// rows at a time (a 16384x8192 float map is 1.6 GB of texels; this never holds more than 32 rows).
//   make_sky_exr OUT.exr WIDTH HEIGHT {half|float} {zip|piz|none}
// The texel values are rounded to 10 bits of mantissa (what a half holds) even in a float file, so
// that the file stays small on disk (ZIP and PIZ find the zero low bits) while every texel is decoded
// as float: the decoder's work and memory are those of any float map of that size.
#include <shprobe/latlong.h>

#include <ImfChannelList.h>
#include <ImfCompression.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfThreading.h>
#include <Imath/half.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <thread>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 6) {
        std::fprintf(stderr, "usage: make_sky_exr OUT.exr WIDTH HEIGHT {half|float} {zip|piz|none}\n");
        return 2;
    }
    const std::string path = argv[1];
    const int w = std::atoi(argv[2]), h = std::atoi(argv[3]);
    const bool half = std::strcmp(argv[4], "half") == 0;
    const std::string comp = argv[5];
    const Imf::Compression compression = comp == "zip" ? Imf::ZIP_COMPRESSION : comp == "piz" ? Imf::PIZ_COMPRESSION : Imf::NO_COMPRESSION;
    if (w <= 0 || h <= 0 || (!half && std::strcmp(argv[4], "float") != 0) || (comp != "zip" && comp != "piz" && comp != "none")) {
        std::fprintf(stderr, "make_sky_exr: bad arguments\n");
        return 2;
    }
    try {
        Imf::setGlobalThreadCount(static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
        const Imf::PixelType type = half ? Imf::HALF : Imf::FLOAT;
        Imf::Header header(w, h, 1, Imath::V2f(0, 0), 1, Imf::INCREASING_Y, compression);
        for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(type));
        Imf::OutputFile out(path.c_str(), header);
        const shprobe::Vec3 sun = shprobe::normalized({0.4, 0.6, 0.7});
        constexpr int rows = 32;
        std::vector<float> f(static_cast<std::size_t>(w) * rows * 3);
        std::vector<Imath::half> hv(half ? f.size() : 0);
        for (int y0 = 0; y0 < h; y0 += rows) {
            const int n = std::min(rows, h - y0);
            for (int y = y0; y < y0 + n; ++y)
                for (int x = 0; x < w; ++x) {
                    const shprobe::Vec3 d = shprobe::latlong_direction((x + 0.5) / w, (y + 0.5) / h);
                    const double c = d.x * sun.x + d.y * sun.y + d.z * sun.z;
                    const double s = (c > 0.9995 ? 5000.0 : 0.0) + 3 * std::pow(std::max(0.0, c), 40);
                    const double sky = d.y > 0 ? 1 - 0.6 * d.y : 0.2;
                    float* p = &f[(static_cast<std::size_t>(y - y0) * w + x) * 3];
                    p[0] = static_cast<float>(Imath::half(static_cast<float>(0.4 * sky + s + 0.01 * std::sin(x * 0.37) * std::cos(y * 0.23))));
                    p[1] = static_cast<float>(Imath::half(static_cast<float>(0.6 * sky + 0.9 * s)));
                    p[2] = static_cast<float>(Imath::half(static_cast<float>(1.0 * sky + 0.7 * s)));
                }
            Imf::FrameBuffer fb;
            const std::size_t texel = 3 * (half ? sizeof(Imath::half) : sizeof(float));
            char* base = half ? reinterpret_cast<char*>(hv.data()) : reinterpret_cast<char*>(f.data());
            if (half)
                for (std::size_t i = 0; i < f.size(); ++i) hv[i] = Imath::half(f[i]);
            const char* names[3] = {"R", "G", "B"};
            for (int c = 0; c < 3; ++c)
                fb.insert(names[c], Imf::Slice::Make(type, base + c * (texel / 3), Imath::V2i(0, y0), w, n, texel, texel * static_cast<std::size_t>(w)));
            out.setFrameBuffer(fb);
            out.writePixels(n);
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_sky_exr: %s: %s\n", path.c_str(), e.what());
        return 1;
    }
    return 0;
}
