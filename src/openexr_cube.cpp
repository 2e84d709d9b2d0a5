// OpenEXR's cube-map orientation, read off OpenEXR's own functions rather than retyped: the only file
// besides image_source.cpp that sees an OpenEXR type.
#include <shprobe/layout.h>

#include <shprobe/error.h>

#include <ImfEnvmap.h>
#include <ImathBox.h>

#include <cmath>

namespace shprobe {

std::array<Mat3, 6> openexr_cube_frames() {
    // A probe cube of face size 3: the face's pixel centres are at −1, 0, +1 of its local square.
    // For stored pixel (a, b) of face f's block (a from the left, b down), find OpenEXR's direction and
    // express it as R_f · (u, v, 1) with u = a − 1, v = b − 1.
    constexpr int n = 3;
    const Imath::Box2i window({0, 0}, {n - 1, 6 * n - 1});
    std::array<Mat3, 6> frames{};
    for (int f = 0; f < 6; ++f) {
        const auto face = static_cast<Imf::CubeMapFace>(f);
        const Imath::Box2i block = Imf::CubeMap::dataWindowForFace(face, window);
        if (block.min.y != f * n) throw Error(ExitCode::internal, "OpenEXR cube faces are not stacked in face order");
        // Direction of the stored pixel (a, b): invert pixelPosition over the face's 3×3 pixels.
        auto direction_of = [&](int a, int b) {
            for (int px = 0; px < n; ++px)
                for (int py = 0; py < n; ++py) {
                    const Imath::V2f p = Imf::CubeMap::pixelPosition(face, window, Imath::V2f(float(px), float(py)));
                    if (std::lround(p.x) == block.min.x + a && std::lround(p.y) == block.min.y + b) {
                        const Imath::V3f d = Imf::CubeMap::direction(face, window, Imath::V2f(float(px), float(py)));
                        return Vec3{d.x, d.y, d.z};
                    }
                }
            throw Error(ExitCode::internal, "OpenEXR cube pixel not found");
        };
        const Vec3 centre = direction_of(1, 1), right = direction_of(2, 1), down = direction_of(1, 2);
        // The directions have a major component of ±1 and the others in [−1, 1]: already (u, v, 1)-scaled.
        const Vec3 eu{right.x - centre.x, right.y - centre.y, right.z - centre.z};
        const Vec3 ev{down.x - centre.x, down.y - centre.y, down.z - centre.z};
        frames[static_cast<std::size_t>(f)] = Mat3{{{eu.x, ev.x, centre.x}, {eu.y, ev.y, centre.y}, {eu.z, ev.z, centre.z}}};
    }
    return frames;
}

}  // namespace shprobe
