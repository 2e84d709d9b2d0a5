// Internal: the driver of every projector that streams a map as bands of rows (LatLongProjector,
// DiscProjector), over the row kernel that is all a layout adds. It checks each band against the map,
// runs its rows on a RowPool (one kernel per thread), and adds the row results in row order with a
// compensated sum, so the sum is bit-identical for any worker count and any band height: a row's
// result is computed by one kernel alone and does not depend on which, and the order of the additions
// is the order of the rows.
#pragma once

#include <shprobe/error.h>
#include <shprobe/projection.h>
#include <shprobe/sh.h>

#include "row_pool.h"
#include "texel_sums.h"

#include <algorithm>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace shprobe::detail {

// Kernel: TexelCensus project_row(const RowBand& band, int row, const NonFiniteOptions&, double* out)
// writes out[(l(l+1)+m)·3 + c] for every coefficient of the order (3·(order+1)² doubles) and returns
// the row's census. Each kernel is used by one thread at a time; it may keep scratch memory.
template <typename Kernel>
class BandProjector {
public:
    // A map of width × height texels, projected to `order` on `workers` background threads and the
    // caller; make_kernel() is called once per thread (RowPool::thread_count()). `band_error` is the
    // message of the error a band outside the map raises.
    template <typename MakeKernel>
    BandProjector(int width, int height, int order, int workers, NonFiniteOptions nonfinite, std::string band_error,
                  MakeKernel&& make_kernel)
        : width_(width),
          height_(height),
          order_(order),
          nonfinite_(nonfinite),
          band_error_(std::move(band_error)),
          values_per_row_(static_cast<std::size_t>(3 * coefficient_count(order))),
          sums_(values_per_row_),
          pool_(std::max(0, workers)) {
        kernels_.reserve(static_cast<std::size_t>(pool_.thread_count()));
        for (int i = 0; i < pool_.thread_count(); ++i) kernels_.push_back(make_kernel());
    }

    // Starts projecting a band (after waiting for the one in flight); its memory must stay valid until
    // the next wait() returns. Throws Error(internal) for a band outside the map or with 2 channels.
    void submit(const RowBand& b) {
        wait();
        if (b.rows <= 0) return;
        if (b.first_row < 0 || b.rows > height_ - b.first_row || b.first_column < 0 || b.end_column > width_ ||
            b.first_column > b.end_column || (b.channels != 1 && b.channels != 3))
            throw Error(ExitCode::internal, band_error_);
        out_.assign(static_cast<std::size_t>(b.rows) * values_per_row_, 0.0);
        census_.assign(static_cast<std::size_t>(b.rows), TexelCensus{});
        rows_in_flight_ = b.rows;
        pool_.submit(b.rows, [this, b](int thread, int i) {
            const std::size_t r = static_cast<std::size_t>(i);
            census_[r] = kernels_[static_cast<std::size_t>(thread)].project_row(b, b.first_row + i, nonfinite_,
                                                                                out_.data() + r * values_per_row_);
        });
    }

    // Waits for the band in flight (if any) and adds its rows to the sum, in row order. If a row threw,
    // rethrows its exception (the lowest row's: RowPool) and the band adds nothing.
    void wait() {
        const int rows = std::exchange(rows_in_flight_, 0);
        pool_.wait();
        for (int i = 0; i < rows; ++i) {
            const double* r = out_.data() + static_cast<std::size_t>(i) * values_per_row_;
            for (std::size_t k = 0; k < values_per_row_; ++k) sums_[k].add(r[k]);
            add_census(census_total_, census_[static_cast<std::size_t>(i)]);
        }
    }

    // Waits, then returns the sum so far, its coefficients said to be in `frame`.
    Projection result(CoefficientFrame frame) {
        wait();
        Projection p;
        p.coefficients = SHCoefficients(order_);
        p.frame = frame;
        for (std::size_t i = 0; i < p.coefficients.values.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) p.coefficients.values[i][c] = sums_[i * 3 + c].value();
        p.census = census_total_;
        return p;
    }

private:
    int width_, height_, order_;
    NonFiniteOptions nonfinite_;
    std::string band_error_;
    std::size_t values_per_row_;
    std::vector<CompensatedSum> sums_;
    TexelCensus census_total_;
    int rows_in_flight_ = 0;
    std::vector<double> out_;          // the band's rows: values_per_row_ doubles each
    std::vector<TexelCensus> census_;  // the band's rows' censuses
    std::vector<Kernel> kernels_;      // one per thread of the pool
    RowPool pool_;                     // last: destroyed (drained) before the kernels and rows it uses
};

}  // namespace shprobe::detail
