#include "band_observers.h"

#include <algorithm>

namespace shprobe::detail {

namespace {

RadianceGridBuilder grid_for(const LayoutPlan& plan) {
    const bool cells_latlong = plan.layout == Layout::latlong && plan.convention == LatLongConvention::cells;
    const auto [w, h] = reference_grid_size(plan.layout, plan.width, plan.height, cells_latlong);
    return RadianceGridBuilder(w, h);
}

}  // namespace

ReferenceGridObserver::ReferenceGridObserver(const LayoutPlan& plan, NonFiniteOptions nonfinite)
    : plan_(plan), nonfinite_(nonfinite), grid_(grid_for(plan)) {
    if (plan.layout == Layout::latlong) solid_angles_.emplace(plan.width, plan.height, 0, plan.convention);
    if (is_cube_layout(plan.layout)) lines_ = cube_grid_lines(plan.face_size, plan.grid);
}

void ReferenceGridObserver::observe(const SourceBand&, std::span<const RegionRows> regions) {
    for (const RegionRows& r : regions) {
        if (solid_angles_)
            add_latlong_band(grid_, r.rows, *solid_angles_, nonfinite_);
        else if (plan_.disc())
            add_disc_band(grid_, r.rows, plan_.width, plan_.mapping, nonfinite_);
        else
            add_face_band(grid_, r.rows, plan_.face_frames[static_cast<std::size_t>(r.region)], plan_.grid, lines_, nonfinite_);
    }
}

LevelBoundObserver::LevelBoundObserver(const LayoutPlan& plan, const CoarseGeometry& geometry, int order, StorageRounding rounding)
    : cube_(is_cube_layout(plan.layout)), bound_(geometry, order, rounding) {}

void LevelBoundObserver::observe(const SourceBand&, std::span<const RegionRows> regions) {
    for (const RegionRows& r : regions) {
        if (cube_)
            bound_.add_face_rows(r.region, r.rows);
        else
            bound_.add_latlong_band(r.rows);
    }
}

BlankRegionObserver::BlankRegionObserver(const CubeArrangement& arrangement)
    : arrangement_(arrangement), nonzero_(arrangement.blanks.size(), 0) {}

void BlankRegionObserver::observe(const SourceBand& band, std::span<const RegionRows>) {
    const RowBand& b = band.rows;
    for (std::size_t i = 0; i < arrangement_.blanks.size(); ++i) {
        const BlankRegion& br = arrangement_.blanks[i];
        const int r0 = std::max(b.first_row, br.y), r1 = std::min(b.first_row + b.rows, br.y + br.height);
        for (int y = r0; y < r1; ++y) {
            const float* row = b.data + static_cast<std::size_t>(y - b.first_row) * b.row_stride + static_cast<std::size_t>(br.x) * b.channels;
            for (int t = 0; t < br.width * b.channels; t += b.channels) {
                bool nonzero = false;
                for (int c = 0; c < b.channels; ++c) nonzero = nonzero || row[t + c] != 0.0f;
                nonzero_[i] += nonzero ? 1 : 0;
            }
        }
    }
}

}  // namespace shprobe::detail
