// shprobe — a whole bake: read a map, project it exactly, express the result in the output frame,
// and describe it (source, census, diagnostics).
#pragma once

#include <shprobe/diagnostics.h>
#include <shprobe/frame.h>
#include <shprobe/image_source.h>
#include <shprobe/latlong.h>
#include <shprobe/projection.h>
#include <shprobe/sh.h>

#include <functional>
#include <optional>
#include <string>

namespace shprobe {

struct BakeOptions {
    std::string input;  // path of the map
    int order = 2;      // 0 … max_order
    int threads = 0;    // 0 = every core; the result does not depend on it
    FrameOptions frame;
    NonFiniteOptions nonfinite;
    // Project bands above `order` too, up to max(order + 2, 8), for the truncation estimate.
    bool estimate_truncation = true;
    ReadOptions read;
    // Called after every band with the fraction of rows done (from the reading thread).
    std::function<void(double)> progress;
    // Called with notes worth telling a user who asked for -v (one line each, no newline).
    std::function<void(const std::string&)> note;
};

struct SourceDescription {
    ImageInfo image;
    std::string sha256;
    std::string layout = "latlong";
    LatLongConvention convention = LatLongConvention::cells;
};

struct BakeResult {
    BakeOptions options;  // as used (progress callbacks are not kept)
    Mat3 frame_matrix{};
    SourceDescription source;
    SHCoefficients radiance;    // order = options.order, output frame
    SHCoefficients irradiance;  // Â_l · radiance
    TexelCensus census;
    std::array<ChannelMinimum, 3> minimum{};
    std::optional<TruncationEstimate> truncation;
};

// The largest order a bake accepts (the truncation estimate projects two bands more).
inline constexpr int max_bake_order = max_order - 2;

// Checks the options before anything is read (Error(usage) naming the flag).
void validate(const BakeOptions& options);

// The whole bake. Throws Error: bad_input naming the file (and texel, rows) for unreadable or
// out-of-contract maps, including non-finite texels under NonFinitePolicy::error.
BakeResult bake(const BakeOptions& options);

// Projects an in-memory lat-long map (RGB floats, row-major, top row first) with the same pipeline
// as bake() but no file: the building block for tests and benchmarks.
SHCoefficients project_latlong(const float* rgb, int width, int height, int order, int threads = 1,
                               const FrameOptions& frame = {}, LatLongConvention convention = LatLongConvention::cells);

// Pole-frame coefficients of a lat-long map → output-frame coefficients.
SHCoefficients to_output_frame(const SHCoefficients& pole_frame, const FrameOptions& frame);

}  // namespace shprobe
