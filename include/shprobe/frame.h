// shprobe — the output frame and the options that adapt it to an engine.
//
// The canonical frame (DESIGN.md, "World frame"): +Y up; the centre of a lat-long map looks along +Z;
// +X is to the right of that centre (a left-handed view). It is the frame of Ramamoorthi & Hanrahan's
// prefilter.c, of cmft, of cmgen --no-mirror and of the OpenGL / KTX cube-map table.
//
// A map's own directions d (canonical frame) become output directions M·d, where
//     M = U · X · R_y(yaw)
//  * R_y(yaw) turns the environment about +Y by `yaw_degrees`, carrying +Z toward +X
//    (so a yaw of 360°·k/W equals shifting a W-wide lat-long map k columns to the right);
//  * X = diag(−1, 1, 1) when `mirror_x` is set (a left-right mirror of the environment);
//  * U = identity for up = y, and for up = z the rotation (x, y, z) → (x, −z, y) that takes the map's
//    up (+Y) to +Z; the map's centre then looks along −Y.
// The whole M is written into every result.
#pragma once

#include <shprobe/sh.h>

#include <string>

namespace shprobe {

enum class UpAxis { y, z };

struct FrameOptions {
    double yaw_degrees = 0.0;
    bool mirror_x = false;
    UpAxis up = UpAxis::y;
};

// M as above. Multiples of 90° are exact (sin 180° is 0, not 1.2e-16).
Mat3 frame_matrix(const FrameOptions& f);

// cos and sin of an angle in degrees, exact at multiples of 90°.
std::pair<double, double> cos_sin_degrees(double degrees);

std::string to_string(UpAxis up);

}  // namespace shprobe
