// shprobe — the fixed set of directions every measurement over the sphere samples: compare's
// irradiance metric (compare.h), the ringing diagnostic (minimum_irradiance, diagnostics.h) and the
// reconstruction error (reconstruct.h) all evaluate on one Fibonacci lattice, so their numbers refer to
// the same points.
//
// The Fibonacci (golden-angle) spiral of `count` points on the unit sphere, for i = 0 … count − 1:
//     z_i = 1 − (2i + 1)/count,   φ_i = i · π(3 − √5),
//     n_i = (√(1 − z_i²) cos φ_i,  √(1 − z_i²) sin φ_i,  z_i)
// in whatever frame the caller evaluates in (the callers above use the output frame). The z_i split
// [−1, 1] into `count` equal slices, so by Archimedes' hat-box theorem each point stands for an equal
// area, 4π/count sr; the golden-angle turn between successive points keeps neighbours about
// √(4π/count) rad apart with no seams or pole clusters. Deterministic: the same bits on every call
// (plain IEEE double arithmetic, no fused multiply-add: CMakeLists.txt builds with -ffp-contract=off).
//
// References: Swinbank & Purser, "Fibonacci grids: A novel approach to global modelling", QJRMS 2006;
// González, "Measurement of areas on a sphere using Fibonacci and latitude–longitude lattices",
// Mathematical Geosciences 2010.
#pragma once

#include <shprobe/sh.h>

#include <vector>

namespace shprobe {

// The lattice size the measurements above use. Neighbours are ≈ 0.055 rad apart: several samples per
// lobe up to order ~16, about two at order 32, where Â_l < 1e-3 leaves little irradiance.
inline constexpr int measurement_direction_count = 4096;

// The lattice n_0 … n_{count−1} above; empty for count ≤ 0.
std::vector<Vec3> fibonacci_directions(int count);

}  // namespace shprobe
