// Internal: the observers of the band stream (band_stream.h) — what a bake learns from the texels
// besides their projection.
#pragma once

#include "band_stream.h"
#include "layout_plan.h"

#include <shprobe/max_error.h>
#include <shprobe/reconstruct.h>

#include <cstdint>
#include <optional>
#include <vector>

namespace shprobe::detail {

// Collects the source's radiance into the reference grid (reconstruct.h), each texel at its centre
// with its exact solid angle. The grid's size follows the plan (reference_grid_size).
class ReferenceGridObserver final : public BandObserver {
public:
    ReferenceGridObserver(const LayoutPlan& plan, NonFiniteOptions nonfinite);
    void observe(const SourceBand& band, std::span<const RegionRows> regions) override;
    RadianceGridBuilder& grid() { return grid_; }

private:
    const LayoutPlan& plan_;
    NonFiniteOptions nonfinite_;
    RadianceGridBuilder grid_;
    std::optional<LatLongGeometry> solid_angles_;  // lat-long
    std::vector<double> lines_;                    // cube faces
};

// The data bound of a MIP level being read (BoxLevelBound, max_error.h).
class LevelBoundObserver final : public BandObserver {
public:
    LevelBoundObserver(const LayoutPlan& plan, const CoarseGeometry& geometry, int order, StorageRounding rounding);
    void observe(const SourceBand& band, std::span<const RegionRows> regions) override;
    const BoxLevelBound& bound() const { return bound_; }

private:
    bool cube_;
    BoxLevelBound bound_;
};

// Counts the non-zero texels in the unused regions of a cross (what they hold is not part of the map).
class BlankRegionObserver final : public BandObserver {
public:
    explicit BlankRegionObserver(const CubeArrangement& arrangement);
    void observe(const SourceBand& band, std::span<const RegionRows> regions) override;
    const std::vector<std::uint64_t>& nonzero_texels() const { return nonzero_; }

private:
    const CubeArrangement& arrangement_;
    std::vector<std::uint64_t> nonzero_;  // per blank region
};

}  // namespace shprobe::detail
