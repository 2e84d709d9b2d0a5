#include "layout_sinks.h"

#include "row_pool.h"
#include "texel_sums.h"

#include <shprobe/cube.h>
#include <shprobe/disc.h>
#include <shprobe/error.h>

#include <optional>
#include <utility>

namespace shprobe::detail {

namespace {

// A band projector (LatLongProjector, DiscProjector): the band is the region's rows; the projector
// itself projects on the caller and its workers while the caller reads on.
template <typename Projector>
class BandProjectorSink final : public LayoutSink {
public:
    template <typename... Args>
    explicit BandProjectorSink(Args&&... args) : projector_(std::forward<Args>(args)...) {}

    void split(const SourceBand& band, std::vector<RegionRows>& out) const override { out.push_back({0, band.rows}); }
    void submit(std::span<const RegionRows> rows) override {
        if (rows.empty()) return projector_.wait();
        projector_.submit(rows.front().rows);
    }
    SinkResult finish() override {
        SinkResult r;
        r.projection = projector_.result();
        if (r.projection.census.first_nonfinite) r.first_nonfinite = FileTexel{0, *r.projection.census.first_nonfinite};
        return r;
    }
    void drain() noexcept override {
        try {
            projector_.wait();
        } catch (...) {
        }
    }

private:
    Projector projector_;
};

// A lat-long map downsampled while it streams: the fine rows go through the area-weighted
// downsampler, whose coarse rows a one-thread projector sums as they are completed. With more than one
// thread, each band is downsampled and projected in one job beside the reading thread (which decodes
// the next band meanwhile), in band order.
class DownsampledLatLongSink final : public LayoutSink {
public:
    DownsampledLatLongSink(const LayoutPlan& plan, const Coarsening& c, const SinkOptions& o)
        : coarse_(plan.width / c.factor, plan.height / c.factor, o.order, 0, o.nonfinite, plan.convention),
          downsampler_(*c.geometry, o.bound_order, o.nonfinite, [this](const RowBand& b) { coarse_.project(b); }, nullptr),
          pool_(o.threads > 1 ? 1 : 0) {}
    ~DownsampledLatLongSink() override { drain(); }

    void split(const SourceBand& band, std::vector<RegionRows>& out) const override { out.push_back({0, band.rows}); }
    void submit(std::span<const RegionRows> rows) override {
        pool_.wait();
        pending_.assign(rows.begin(), rows.end());
        pool_.submit(1, [this](int, int) {
            for (const RegionRows& r : pending_) downsampler_.add_latlong_band(r.rows);
        });
    }
    SinkResult finish() override {
        pool_.wait();
        downsampler_.finish();
        SinkResult r;
        r.projection = coarse_.result();
        r.projection.census = downsampler_.census();
        if (r.projection.census.first_nonfinite) r.first_nonfinite = FileTexel{0, *r.projection.census.first_nonfinite};
        r.downsample_bound = downsampler_.relative();
        return r;
    }
    void drain() noexcept override {
        try {
            pool_.wait();
        } catch (...) {
        }
    }

private:
    LatLongProjector coarse_;
    AreaDownsampler downsampler_;
    std::vector<RegionRows> pending_;
    RowPool pool_;  // last: destroyed (drained) first
};

// Cube faces: at full resolution the projector projects the face rows of each band on the caller and
// its workers while the caller reads on; a downsample runs in one job beside the reading thread (with
// more than one thread), in the order split() gave the rows.
class CubeSink final : public LayoutSink {
public:
    CubeSink(const LayoutPlan& plan, const Coarsening& c, const SinkOptions& o)
        : plan_(plan), pool_(c.kind == Coarsening::Kind::downsample && o.threads > 1 ? 1 : 0) {
        if (c.kind == Coarsening::Kind::downsample) {
            coarse_.emplace(plan.face_size / c.factor, o.order, plan.face_frames, plan.grid, o.nonfinite);
            downsampler_.emplace(*c.geometry, o.bound_order, o.nonfinite, nullptr,
                                 [this](int face, const RowBand& b) { coarse_->add_face_rows(face, b); });
        } else {
            full_.emplace(plan.face_size, o.order, plan.face_frames, plan.grid, o.nonfinite, o.threads - 1);
        }
    }
    ~CubeSink() override { drain(); }

    void split(const SourceBand& band, std::vector<RegionRows>& out) const override {
        const RowBand& b = band.rows;
        if (plan_.face_files()) {
            out.push_back({band.file, b});
            return;
        }
        // Row by row across the faces side by side, so that they share each row's geometry.
        const int size = plan_.face_size;
        for (int y = b.first_row; y < b.first_row + b.rows; ++y)
            for (const FaceRegion& r : plan_.arrangement.faces) {
                if (y < r.y || y >= r.y + size) continue;
                RowBand fb;
                fb.first_row = y - r.y;
                fb.rows = 1;
                fb.first_column = 0;
                fb.end_column = size;
                fb.channels = b.channels;
                fb.row_stride = b.row_stride;
                fb.data = b.data + static_cast<std::size_t>(y - b.first_row) * b.row_stride + static_cast<std::size_t>(r.x) * b.channels;
                out.push_back({r.face, fb});
            }
    }
    void submit(std::span<const RegionRows> rows) override {
        wait();
        if (full_) {
            face_rows_.clear();
            for (const RegionRows& r : rows) face_rows_.push_back({r.region, r.rows});
            full_->submit(face_rows_);
            return;
        }
        pending_.assign(rows.begin(), rows.end());
        pool_.submit(1, [this](int, int) {
            for (const RegionRows& r : pending_) downsampler_->add_face_rows(r.region, r.rows);
        });
    }
    SinkResult finish() override {
        wait();
        SinkResult r;
        if (downsampler_) {
            downsampler_->finish();
            r.projection = coarse_->result();
            r.projection.census = {};  // counts only, as CubeProjector::result() gives them
            for (int f = 0; f < 6; ++f) add_census_counts(r.projection.census, downsampler_->face_census(f));
            r.downsample_bound = downsampler_->relative();
        } else {
            r.projection = full_->result();
        }
        if (r.projection.census.nonfinite > 0) r.first_nonfinite = first_nonfinite();
        return r;
    }
    void drain() noexcept override {
        try {
            wait();
        } catch (...) {
        }
    }

private:
    void wait() {
        pool_.wait();
        if (full_) full_->wait();
    }
    const TexelCensus& face_census(int face) const { return downsampler_ ? downsampler_->face_census(face) : full_->face_census(face); }

    // Face files: the first face (in face order) with one, in its file. One image: the first in the
    // image's row order.
    std::optional<FileTexel> first_nonfinite() const {
        std::optional<FileTexel> first;
        for (int f = 0; f < 6; ++f) {
            const std::optional<TexelPosition>& p = face_census(f).first_nonfinite;
            if (!p) continue;
            if (plan_.face_files()) return FileTexel{f, *p};
            const FaceRegion& r = plan_.arrangement.faces[static_cast<std::size_t>(f)];
            const TexelPosition at{r.x + p->x, r.y + p->y, p->channel};
            if (!first || std::pair(at.y, at.x) < std::pair(first->position.y, first->position.x)) first = FileTexel{0, at};
        }
        return first;
    }

    const LayoutPlan& plan_;
    std::optional<CubeProjector> full_, coarse_;
    std::optional<AreaDownsampler> downsampler_;
    std::vector<RegionRows> pending_;
    std::vector<CubeProjector::FaceRows> face_rows_;
    RowPool pool_;  // last: destroyed (drained) first
};

}  // namespace

std::unique_ptr<LayoutSink> make_layout_sink(const LayoutPlan& plan, const Coarsening& coarsening, const SinkOptions& o) {
    const bool downsample = coarsening.kind == Coarsening::Kind::downsample;
    if (plan.layout == Layout::latlong) {
        if (downsample) return std::make_unique<DownsampledLatLongSink>(plan, coarsening, o);
        return std::make_unique<BandProjectorSink<LatLongProjector>>(plan.width, plan.height, o.order, o.threads - 1, o.nonfinite, plan.convention);
    }
    if (is_cube_layout(plan.layout)) return std::make_unique<CubeSink>(plan, coarsening, o);
    if (downsample) throw Error(ExitCode::internal, "layout sink: the " + to_string(plan.layout) + " layout has no downsample");
    return std::make_unique<BandProjectorSink<DiscProjector>>(plan.width, o.order, plan.mapping, o.threads - 1, o.nonfinite);
}

}  // namespace shprobe::detail
