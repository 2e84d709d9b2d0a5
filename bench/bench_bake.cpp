// bake against a plain OpenImageIO decode of the same file, side by side in one run.
//
// For each generated map (a procedural sky with a sun, written once into a scratch directory), the
// median of N runs of:
//   decode: ImageInput::open + read_image of R, G, B as float (what any tool must do at least);
//   bands:  shprobe's streaming reader alone, every band decoded and dropped (the floor for bake);
//   bake:   shprobe::bake() with default options (order 2, truncation estimate, every core).
// Prints a markdown table and writes CSV to the path given by --csv. --generate only writes the maps.
#include <shprobe/bake.h>
#include <shprobe/latlong.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void write_sky(const std::string& path, int w, int h, const char* pixel_type, const char* compression) {
    std::vector<float> px(static_cast<std::size_t>(w) * h * 3);
    const shprobe::Vec3 sun = shprobe::normalized({0.4, 0.6, 0.7});
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const shprobe::Vec3 d = shprobe::latlong_direction((x + 0.5) / w, (y + 0.5) / h);
            const double c = d.x * sun.x + d.y * sun.y + d.z * sun.z;
            const double s = (c > 0.9995 ? 5000.0 : 0.0) + 3 * std::pow(std::max(0.0, c), 40);
            const double sky = d.y > 0 ? 1 - 0.6 * d.y : 0.2;
            float* p = &px[(static_cast<std::size_t>(y) * w + x) * 3];
            p[0] = static_cast<float>(0.4 * sky + s + 0.01 * std::sin(x * 0.37) * std::cos(y * 0.23));
            p[1] = static_cast<float>(0.6 * sky + 0.9 * s);
            p[2] = static_cast<float>(1.0 * sky + 0.7 * s);
        }
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(w, h, 3, std::strcmp(pixel_type, "half") == 0 ? OIIO::TypeHalf : OIIO::TypeFloat);
    if (compression[0]) spec.attribute("compression", compression);
    out->open(path, spec);
    out->write_image(OIIO::TypeFloat, px.data());
    out->close();
}

double decode(const std::string& path) {
    const auto t0 = std::chrono::steady_clock::now();
    auto in = OIIO::ImageInput::open(path);
    const OIIO::ImageSpec& spec = in->spec();
    std::vector<float> px(static_cast<std::size_t>(spec.width) * spec.height * 3);
    in->read_image(0, 0, 0, 3, OIIO::TypeFloat, px.data());
    in->close();
    return seconds_since(t0);
}

// shprobe's own band reader with nothing done to the bands: the decode floor of a streaming bake.
double decode_bands(const std::string& path) {
    const auto t0 = std::chrono::steady_clock::now();
    shprobe::ReadOptions o;
    o.threads = static_cast<int>(std::thread::hardware_concurrency());
    auto src = shprobe::ImageSource::open(path, o);
    std::vector<float> buf;
    double sink = 0;
    for (int k = 0; k < src->band_count(); ++k) sink += src->read_band(k, buf).data[0];
    if (!(sink >= 0)) std::abort();
    return seconds_since(t0);
}

double bake(const std::string& path) {
    const auto t0 = std::chrono::steady_clock::now();
    shprobe::BakeOptions o;
    o.inputs = {path};
    const shprobe::BakeResult r = shprobe::bake(o);
    if (!(r.radiance.values[0][0] > 0)) std::abort();
    return seconds_since(t0);
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
    std::string dir = "bench-maps", csv;
    int runs = 5;
    bool generate_only = false;
    std::vector<int> heights = {2048};
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--dir" && i + 1 < argc) dir = argv[++i];
        else if (a == "--csv" && i + 1 < argc) csv = argv[++i];
        else if (a == "--runs" && i + 1 < argc) runs = std::atoi(argv[++i]);
        else if (a == "--large") heights = {2048, 4096};
        else if (a == "--generate") generate_only = true;
        else if (a == "--decode" && i + 1 < argc) {
            // A process that only decodes one file with OpenImageIO (bench/readers.sh measures it).
            std::printf("%.3f\n", decode(argv[i + 1]));
            return 0;
        }
        else {
            std::fprintf(stderr, "usage: bench_bake [--dir DIR] [--csv FILE] [--runs N] [--large] [--generate] | --decode FILE\n");
            return 2;
        }
    }
    std::filesystem::create_directories(dir);
    struct Kind {
        const char* name;
        const char* ext;
        const char* type;
        const char* compression;
    };
    const Kind kinds[] = {{"half ZIP EXR", "exr", "half", "zip"}, {"float PIZ EXR", "exr", "float", "piz"}, {"Radiance .hdr", "hdr", "float", ""}};
    if (!generate_only) std::printf("| map | size | decode (s) | bands (s) | bake (s) | bake / decode | bake / bands |\n|---|---|---|---|---|---|---|\n");
    std::ofstream out_csv;
    if (!csv.empty()) {
        out_csv.open(csv);
        out_csv << "map,width,height,decode_s,bands_s,bake_s,bake_over_decode,bake_over_bands\n";
    }
    for (int h : heights)
        for (const Kind& k : kinds) {
            const int w = 2 * h;
            const std::string path = dir + "/sky_" + std::to_string(w) + "x" + std::to_string(h) + "_" + k.type + "_" +
                                     (k.compression[0] ? k.compression : "rle") + "." + k.ext;
            if (!std::filesystem::exists(path)) write_sky(path, w, h, k.type, k.compression);
            if (generate_only) continue;
            std::vector<double> d, s, b;
            decode(path);  // warm the page cache
            for (int r = 0; r < runs; ++r) {
                d.push_back(decode(path));
                s.push_back(decode_bands(path));
                b.push_back(bake(path));
            }
            const double md = median(d), ms = median(s), mb = median(b);
            std::printf("| %s | %dx%d | %.3f | %.3f | %.3f | %.2f | %.2f |\n", k.name, w, h, md, ms, mb, mb / md, mb / ms);
            std::fflush(stdout);
            if (out_csv)
                out_csv << '"' << k.name << "\"," << w << ',' << h << ',' << md << ',' << ms << ',' << mb << ',' << mb / md << ',' << mb / ms
                        << '\n';
        }
    return 0;
}
