// shprobe — projection of streamed rows of radiance onto the SH basis.
//
// The projector consumes a lat-long map band by band (any band height, any order of arrival) and never
// holds more than the band it is given. Each row's contribution is computed by one thread alone, in a
// fixed order of columns; row contributions are added in row order with Neumaier's compensated sum.
// So the result is bit-identical for any number of threads and any band height.
#pragma once

#include <shprobe/latlong.h>
#include <shprobe/sh.h>

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>

namespace shprobe {

enum class NonFinitePolicy {
    error,  // fail, naming the count and the first texel
    zero,   // NaN and ±Inf become 0
    clamp,  // +Inf becomes +V, −Inf becomes −V, NaN becomes 0
};

struct NonFiniteOptions {
    NonFinitePolicy policy = NonFinitePolicy::error;
    double clamp_value = 0.0;
};
std::string to_string(const NonFiniteOptions& o);

// A band of rows of a W×H map, as 32-bit float texels.
// Texel (x, y), channel c is data[(y − first_row) · row_stride + (x − first_column) · channels + c]
// for first_column ≤ x < end_column; columns outside [first_column, end_column) are zero (an OpenEXR
// data window narrower than the display window). channels is 1 (grey: R = G = B) or 3 (R, G, B).
struct RowBand {
    int first_row = 0;
    int rows = 0;
    int first_column = 0;
    int end_column = 0;
    int channels = 3;
    std::size_t row_stride = 0;
    const float* data = nullptr;
};

struct TexelPosition {
    int x = 0, y = 0, channel = 0;
};

struct TexelCensus {
    std::uint64_t texels = 0;     // texels projected
    std::uint64_t nonfinite = 0;  // texel channels that were NaN or ±Inf
    std::uint64_t negative = 0;   // finite texel channels below zero
    std::optional<TexelPosition> first_nonfinite;
};
std::ostream& operator<<(std::ostream& os, const TexelCensus& c);

// The frame a projection's coefficients are in: a lat-long map's pole frame (latlong.h), whose polar
// axis is the map's up, or the canonical frame of DESIGN.md (cube and disc layouts). A bake turns
// either into the output frame with one exact rotation.
enum class CoefficientFrame { latlong_pole, canonical };

struct Projection {
    SHCoefficients coefficients;
    CoefficientFrame frame = CoefficientFrame::canonical;
    TexelCensus census;
};

// Projects bands of a lat-long map on `workers` background threads and on the caller: while wait()
// (or submit(), which waits for the previous band) waits for a band, the caller projects the band's
// rows no worker has taken yet, so T threads in all is T − 1 workers. With 0 workers submit()
// projects on the caller before it returns.
class LatLongProjector {
public:
    LatLongProjector(int width, int height, int order, int workers, NonFiniteOptions nonfinite = {},
                     LatLongConvention convention = LatLongConvention::cells);
    ~LatLongProjector();
    LatLongProjector(const LatLongProjector&) = delete;
    LatLongProjector& operator=(const LatLongProjector&) = delete;

    // Starts projecting a band; the band's memory must stay valid until the next wait() returns.
    // At most one band is in flight: submit() first waits for the previous one.
    void submit(const RowBand& band);
    // Waits for the band in flight (if any) and adds its rows to the sum.
    void wait();
    // Convenience: submit() and wait().
    void project(const RowBand& band);

    // Waits, then returns the sum so far, in the pole frame. Rows never submitted contribute zero.
    Projection result();

    // The geometry: its column factors, and the row factors of the rows projected so far.
    const LatLongGeometry& geometry() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Projects one row: out[(l(l+1)+m)·3 + c] = Σ over the row's texels of texel · pole-frame Y_lm integral.
// Exposed for benchmarks and tests; the projector calls it for every row.
struct RowScratch;
class RowKernel {
public:
    explicit RowKernel(const LatLongGeometry& g);
    ~RowKernel();
    RowKernel(RowKernel&&) noexcept;
    // Returns the census of the row; `out` receives 3·(order+1)² doubles. Non-finite texels are handled
    // by `nonfinite` (under `error` they are counted and the sums are meaningless).
    TexelCensus project_row(const RowBand& band, int row, const NonFiniteOptions& nonfinite, double* out);

private:
    const LatLongGeometry* geometry_;
    std::unique_ptr<RowScratch> scratch_;
};

}  // namespace shprobe
