// Internal: the layout sinks of the band stream (band_stream.h) — one per layout family, each
// projecting at full resolution or, under --max-error, through shprobe's area-weighted downsample
// into a coarser projector.
//
//   lat-long    the band is the map's rows (LatLongProjector)
//   disc        the band is the image's rows (DiscProjector)
//   cube image  every image row is split into the rows of the faces it crosses, in face order
//   face files  a band of file f is rows of face f
//   (the two cube sinks project with one CubeProjector)
#pragma once

#include "band_stream.h"
#include "layout_plan.h"

#include <shprobe/max_error.h>

#include <memory>

namespace shprobe::detail {

struct SinkOptions {
    int order = 2;        // of the projection (the bake's internal order)
    int bound_order = 2;  // of the downsample's data bound (the bake's order)
    int threads = 1;      // in all, the caller included
    NonFiniteOptions nonfinite;
};

// The sink of `plan` at `coarsening` (a MIP level is projected at full resolution: it is the plan
// of that level). The sink keeps references to `plan` and `coarsening`, which must outlive it.
std::unique_ptr<LayoutSink> make_layout_sink(const LayoutPlan& plan, const Coarsening& coarsening, const SinkOptions& options);

}  // namespace shprobe::detail
