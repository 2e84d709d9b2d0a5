// Test support: BakeResults built in memory (no image), for the result reader and compare tests.
#pragma once

#include <shprobe/bake.h>
#include <shprobe/diagnostics.h>
#include <shprobe/frame.h>
#include <shprobe/result.h>
#include <shprobe/result_reader.h>

#include <cmath>
#include <string>

namespace shprobe::test {

// A lat-long bake of "sky.exr": L00 = 4, 5, 6 (r, g, b) and small smooth higher coefficients, so the
// irradiance stays well away from zero and one coefficient tolerance (rel · L00) is easy to reason about.
inline BakeResult sample_bake(int order = 2, const FrameOptions& frame = {}) {
    BakeResult r;
    r.options.inputs = {"sky.exr"};
    r.options.order = order;
    r.options.frame = frame;
    r.frame_matrix = frame_matrix(frame);
    r.source.layout = Layout::latlong;
    r.source.layout_reason = "aspect ratio 2:1";
    SourceFile f;
    f.path = "sky.exr";
    f.sha256 = std::string(64, 'a');
    f.image.format = "openexr";
    f.image.width = 64;
    f.image.height = 32;
    f.image.data_width = 64;
    f.image.data_height = 32;
    f.image.file_channels = {"R", "G", "B"};
    f.image.channels_used = {"R", "G", "B"};
    f.image.pixel_type = "float";
    r.source.files.push_back(f);
    r.radiance = SHCoefficients(order);
    for (std::size_t i = 0; i < r.radiance.values.size(); ++i)
        for (std::size_t c = 0; c < 3; ++c)
            r.radiance.values[i][c] = i == 0 ? 4.0 + static_cast<double>(c)
                                             : 0.1 * std::sin(1.7 * static_cast<double>(i) + 0.9 * static_cast<double>(c) + 0.3);
    r.irradiance = irradiance_from_radiance(r.radiance);
    r.census.texels = 64 * 32;
    r.minimum = minimum_irradiance(r.irradiance);
    return r;
}

inline ResultDocument sample_document(const BakeResult& r, const std::string& path = "expected.json") {
    return parse_result(to_text(r), path);
}

}  // namespace shprobe::test
