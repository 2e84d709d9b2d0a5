// Writes one procedural environment (a sky gradient, a ground, a small bright sun and a faint texture)
// in every layout shprobe reads, each at nearly the same number of texels as a W×W/2 lat-long map:
//   make_layouts OUT_DIR W {exr-half|exr-float|hdr|pfm} [--grey]
// writes OUT_DIR/latlong.EXT, hcross, vcross, hstrip, vstrip (the image holds ≈ W²/2 texels), faces/
// {px,nx,py,ny,pz,nz}.EXT and exrcube.exr (six faces of ≈ W²/12 texels each), angular and mirrorball
// (≈ W²/2 texels). The OpenEXR cube (envmap = cube, OpenEXR's own orientation) is written for the EXR
// formats only. --grey writes one Y channel instead of R, G, B. Each texel is the environment at the
// texel's centre direction in its layout's mapping, so every file describes the same scene.
// For the layouts benchmark (bench/layouts.sh) and for comparing the results of two builds
// (scripts/compare-builds.sh).
#include <shprobe/cube.h>
#include <shprobe/disc.h>
#include <shprobe/latlong.h>
#include <shprobe/layout.h>

#include <ImfChannelList.h>
#include <ImfCompression.h>
#include <ImfEnvmapAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <ImfStandardAttributes.h>
#include <Imath/half.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using shprobe::Vec3;

void environment(const Vec3& d, float* p) {
    const Vec3 sun = shprobe::normalized({0.4, 0.6, 0.7});
    const double c = d.x * sun.x + d.y * sun.y + d.z * sun.z;
    const double s = (c > 0.9995 ? 5000.0 : 0.0) + 3 * std::pow(std::max(0.0, c), 40);
    const double sky = d.y > 0 ? 1 - 0.6 * d.y : 0.2;
    const double texture = 0.05 * std::sin(9 * d.x) * std::cos(7 * d.z);
    p[0] = static_cast<float>(0.4 * sky + s + texture);
    p[1] = static_cast<float>(0.6 * sky + 0.9 * s + texture);
    p[2] = static_cast<float>(1.0 * sky + 0.7 * s);
}

struct Image {
    int width = 0, height = 0;
    std::vector<float> rgb;
};

// Every texel at its direction; `direction` false leaves a texel black (the blank parts of a cross,
// the corners outside a disc).
Image render(int w, int h, const std::function<bool(int, int, Vec3&)>& direction) {
    Image im{w, h, std::vector<float>(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3, 0.0f)};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            Vec3 d;
            if (direction(x, y, d)) environment(d, &im.rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)) * 3]);
        }
    return im;
}

struct Format {
    std::string name;  // exr-half, exr-float, hdr, pfm
    bool grey = false;
    bool exr() const { return name.rfind("exr", 0) == 0; }
    std::string extension() const { return exr() ? ".exr" : "." + name; }
};

void write_exr(const std::string& path, const Image& im, const Format& f, bool cube_envmap) {
    const bool half = f.name == "exr-half";
    const Imf::PixelType type = half ? Imf::HALF : Imf::FLOAT;
    Imf::Header header(im.width, im.height, 1, Imath::V2f(0, 0), 1, Imf::INCREASING_Y, Imf::ZIP_COMPRESSION);
    const std::vector<std::string> names = f.grey ? std::vector<std::string>{"Y"} : std::vector<std::string>{"R", "G", "B"};
    for (const std::string& c : names) header.channels().insert(c, Imf::Channel(type));
    if (cube_envmap) Imf::addEnvmap(header, Imf::ENVMAP_CUBE);
    const std::size_t n = static_cast<std::size_t>(im.width) * static_cast<std::size_t>(im.height);
    const std::size_t channels = names.size();
    std::vector<float> fv(n * channels);
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t c = 0; c < channels; ++c)
            fv[i * channels + c] = f.grey ? (im.rgb[i * 3] + im.rgb[i * 3 + 1] + im.rgb[i * 3 + 2]) / 3 : im.rgb[i * 3 + c];
    std::vector<Imath::half> hv(half ? fv.size() : 0);
    for (std::size_t i = 0; i < hv.size(); ++i) hv[i] = Imath::half(fv[i]);
    const std::size_t texel = channels * (half ? sizeof(Imath::half) : sizeof(float));
    char* base = half ? reinterpret_cast<char*>(hv.data()) : reinterpret_cast<char*>(fv.data());
    Imf::FrameBuffer fb;
    for (std::size_t c = 0; c < channels; ++c)
        fb.insert(names[c], Imf::Slice(type, base + c * (texel / channels), texel, texel * static_cast<std::size_t>(im.width)));
    Imf::OutputFile out(path.c_str(), header);
    out.setFrameBuffer(fb);
    out.writePixels(im.height);
}

void write_oiio(const std::string& path, const Image& im, const Format& f) {
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw std::runtime_error("no writer for " + path);
    const int channels = f.grey ? 1 : 3;
    OIIO::ImageSpec spec(im.width, im.height, channels, OIIO::TypeDesc::FLOAT);
    std::vector<float> data;
    if (f.grey) {
        data.resize(im.rgb.size() / 3);
        for (std::size_t i = 0; i < data.size(); ++i) data[i] = (im.rgb[i * 3] + im.rgb[i * 3 + 1] + im.rgb[i * 3 + 2]) / 3;
    }
    if (!out->open(path, spec) || !out->write_image(OIIO::TypeDesc::FLOAT, f.grey ? data.data() : im.rgb.data()) || !out->close())
        throw std::runtime_error(out->geterror());
}

// PFM: "PF" (RGB) or "Pf" (grey), the size, a negative scale for little-endian floats, then the rows
// from the bottom up.
void write_pfm(const std::string& path, const Image& im, const Format& f) {
    std::FILE* out = std::fopen(path.c_str(), "wb");
    if (!out) throw std::runtime_error("cannot write " + path);
    std::fprintf(out, "%s\n%d %d\n-1.0\n", f.grey ? "Pf" : "PF", im.width, im.height);
    std::vector<float> row;
    for (int y = im.height - 1; y >= 0; --y) {
        const float* src = im.rgb.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(im.width) * 3;
        row.clear();
        for (int x = 0; x < im.width; ++x)
            if (f.grey)
                row.push_back((src[3 * x] + src[3 * x + 1] + src[3 * x + 2]) / 3);
            else
                row.insert(row.end(), src + 3 * x, src + 3 * x + 3);
        std::fwrite(row.data(), sizeof(float), row.size(), out);
    }
    if (std::fclose(out) != 0) throw std::runtime_error("cannot write " + path);
}

void write(const std::string& path, const Image& im, const Format& f, bool cube_envmap = false) {
    if (f.exr())
        write_exr(path, im, f, cube_envmap);
    else if (f.name == "pfm")
        write_pfm(path, im, f);
    else
        write_oiio(path, im, f);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 4 || argc > 5 || (argc == 5 && std::strcmp(argv[4], "--grey") != 0)) {
        std::fprintf(stderr, "usage: make_layouts OUT_DIR W {exr-half|exr-float|hdr|pfm} [--grey]\n");
        return 2;
    }
    const fs::path dir = argv[1];
    const int w = std::atoi(argv[2]);
    Format f{argv[3], argc == 5};
    if (w < 8 || w % 2 != 0 || (f.name != "exr-half" && f.name != "exr-float" && f.name != "hdr" && f.name != "pfm")) {
        std::fprintf(stderr, "make_layouts: bad arguments (W even, at least 8)\n");
        return 2;
    }
    try {
        fs::create_directories(dir / "faces");
        const double texels = static_cast<double>(w) * w / 2;
        const std::string ext = f.extension();
        write((dir / ("latlong" + ext)).string(), render(w, w / 2, [&](int x, int y, Vec3& d) {
                  d = shprobe::latlong_direction((x + 0.5) / w, (y + 0.5) / (w / 2));
                  return true;
              }),
              f);
        // Crosses hold 12 faces' room, strips and face sets 6.
        const int cross_face = std::max(1, static_cast<int>(std::lround(std::sqrt(texels / 12)))),
                  face = std::max(1, static_cast<int>(std::lround(std::sqrt(texels / 6))));
        const struct {
            shprobe::Layout layout;
            const char* name;
            int cols, rows, size;
        } images[] = {{shprobe::Layout::hcross, "hcross", 4, 3, cross_face},
                      {shprobe::Layout::vcross, "vcross", 3, 4, cross_face},
                      {shprobe::Layout::hstrip, "hstrip", 6, 1, face},
                      {shprobe::Layout::vstrip, "vstrip", 1, 6, face}};
        for (const auto& c : images) {
            const shprobe::CubeArrangement a = shprobe::cube_arrangement(c.layout, c.cols * c.size, c.rows * c.size, c.name);
            write((dir / (c.name + ext)).string(), render(c.cols * c.size, c.rows * c.size, [&](int x, int y, Vec3& d) {
                      for (const shprobe::FaceRegion& r : a.faces)
                          if (x >= r.x && x < r.x + c.size && y >= r.y && y < r.y + c.size) {
                              d = shprobe::cube_texel_direction(r.frame, c.size, shprobe::CubeGrid::cells, x - r.x, y - r.y);
                              return true;
                          }
                      return false;
                  }),
                  f);
        }
        const char* spellings[6] = {"px", "nx", "py", "ny", "pz", "nz"};
        for (int fi = 0; fi < 6; ++fi) {
            const shprobe::Mat3 frame = shprobe::standard_face_frame(fi);
            write((dir / "faces" / (spellings[fi] + ext)).string(), render(face, face, [&](int x, int y, Vec3& d) {
                      d = shprobe::cube_texel_direction(frame, face, shprobe::CubeGrid::cells, x, y);
                      return true;
                  }),
                  f);
        }
        if (f.exr()) {
            const std::array<shprobe::Mat3, 6> frames = shprobe::openexr_cube_frames();
            write((dir / "exrcube.exr").string(), render(face, 6 * face, [&](int x, int y, Vec3& d) {
                      d = shprobe::cube_texel_direction(frames[static_cast<std::size_t>(y / face)], face, shprobe::CubeGrid::points, x, y % face);
                      return true;
                  }),
                  f, true);
        }
        const int disc = static_cast<int>(std::lround(std::sqrt(texels)));
        for (const auto mapping : {shprobe::DiscMapping::angular, shprobe::DiscMapping::mirrorball})
            write((dir / (shprobe::to_string(mapping) + ext)).string(), render(disc, disc, [&](int x, int y, Vec3& d) {
                      const double u = -1 + (2.0 * x + 1) / disc, v = 1 - (2.0 * y + 1) / disc;
                      if (u * u + v * v > 1) return false;
                      d = shprobe::disc_direction(mapping, u, v);
                      return true;
                  }),
                  f);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_layouts: %s\n", e.what());
        return 1;
    }
    return 0;
}
