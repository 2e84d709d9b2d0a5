#include <shprobe/frame.h>

#include <cmath>
#include <numbers>

namespace shprobe {

std::pair<double, double> cos_sin_degrees(double degrees) {
    double r = std::fmod(degrees, 360.0);
    if (r < 0) r += 360.0;
    if (r >= 360.0) r = 0.0;  // −1e-20 + 360 rounds to 360
    if (r == 0.0) return {1.0, 0.0};
    if (r == 90.0) return {0.0, 1.0};
    if (r == 180.0) return {-1.0, 0.0};
    if (r == 270.0) return {0.0, -1.0};
    const double rad = r * std::numbers::pi / 180.0;
    return {std::cos(rad), std::sin(rad)};
}

Mat3 frame_matrix(const FrameOptions& f) {
    const auto [c, s] = cos_sin_degrees(f.yaw_degrees);
    const Mat3 yaw{{{c, 0, s}, {0, 1, 0}, {-s, 0, c}}};
    const Mat3 mirror{{{f.mirror_x ? -1.0 : 1.0, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    const Mat3 up = f.up == UpAxis::z ? Mat3{{{1, 0, 0}, {0, 0, -1}, {0, 1, 0}}} : Mat3{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    return up * (mirror * yaw);
}

std::string to_string(UpAxis up) { return up == UpAxis::z ? "z" : "y"; }

}  // namespace shprobe
