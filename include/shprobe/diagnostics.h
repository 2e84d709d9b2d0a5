// shprobe — what the coefficients say about themselves: the lowest irradiance they reconstruct
// (ringing), how much of the irradiance an order-N truncation leaves out, and (measured against the
// brute-force reference, reconstruct.h) how far the reconstruction is from the source.
#pragma once

#include <shprobe/sh.h>

#include <array>
#include <iosfwd>

namespace shprobe {

struct ChannelMinimum {
    double value = 0;
    Vec3 direction;
};

// The minimum over the sphere of E_c(n) = Σ_lm E_lm,c Y_lm(n), per channel, for irradiance
// coefficients E. Found by a real minimisation: a dense deterministic scan (the 4096-point Fibonacci
// lattice of directions.h), then a shrinking pattern search in the tangent plane from the best few
// candidates down to a step of 1e-9 rad, or at most 1000 moves from each (a diagnostic: along a long flat
// valley the search stops at the bound instead of crawling). Deterministic.
std::array<ChannelMinimum, 3> minimum_irradiance(const SHCoefficients& irradiance);

// The order-N truncation of irradiance, estimated from the radiance bands N+1 … K that were projected
// (K = radiance.order):
//   relative_rms:   √(Σ_{N<l≤K} Â_l² Σ_m L_lm²) / √(Σ_{l≤K} Â_l² Σ_m L_lm²)  — RMS over the sphere of
//                   the error, relative to the RMS of the irradiance (Parseval);
//   max_abs_bound:  Σ_{N<l≤K} |Â_l| √((2l+1)/(4π)) √(Σ_m L_lm²) — a bound on |ΔE(n)| for every n
//                   (Cauchy–Schwarz with the addition theorem Σ_m Y_lm(n)² = (2l+1)/(4π));
//   relative_max_bound: max_abs_bound over the mean irradiance Â_0 L_00 / √(4π).
// Bands above K are not seen: for irradiance they fall as Â_l² ~ l⁻⁵, which is why K defaults to 8.
struct TruncationEstimate {
    int order = 2;            // N
    int estimated_from = 8;   // K
    RGB relative_rms{};
    RGB max_abs_bound{};
    RGB relative_max_bound{};
};
TruncationEstimate truncation_estimate(const SHCoefficients& radiance, int order);

std::ostream& operator<<(std::ostream& os, const ChannelMinimum& m);

// The measured error of the order-N irradiance against the brute-force reference (reconstruct.h,
// measure_reconstruction_error), per channel.
struct ChannelError {
    double mean_abs = 0, rms = 0, max_abs = 0;
    double worst = 0;      // the signed relative error where |r| is largest
    Vec3 worst_direction;  // output frame
};

struct ReconstructionError {
    int order = 2;
    int directions = 0;
    RGB floor{};  // f per channel
    std::array<ChannelError, 3> per_channel{};
    int grid_width = 0, grid_height = 0;
};
std::ostream& operator<<(std::ostream& os, const ReconstructionError& e);

}  // namespace shprobe
