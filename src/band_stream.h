// Internal: the one loop of a bake. A map is one or more image files (one, or six cube faces) read
// band by band; every band is converted to the working space, split into the rows of the layout's
// regions, shown to the observers and handed to one layout sink:
//
//     files ──► bands of rows ──► colour conversion ──► split into region rows ──► observers
//                                                                              └─► layout sink
//
// The loop decodes band k+1 while the sink projects band k (a sink's submit() may return before its
// work is done). Observers run on the reading thread, in band order and, within a band, in the order
// of its region rows; a sink sees the rows in that same order. Whatever thread projects them, every
// sum is taken in that order, so the result does not depend on the thread count.
#pragma once

#include <shprobe/colour.h>
#include <shprobe/image_source.h>
#include <shprobe/projection.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <vector>

namespace shprobe::detail {

// A band of rows of one of the stream's files, in the working space (RGB, or grey: R = G = B).
struct SourceBand {
    int file = 0;
    RowBand rows;
};

// Rows of one region of a layout, in the region's own coordinates: the whole map (region 0) for
// lat-long and disc layouts, or cube face `region` (face-local rows, columns 0 … F−1).
struct RegionRows {
    int region = 0;
    RowBand rows;
};

// Sees every band before it is projected (the reference grid, a MIP level's bound, a cross's blank
// regions). `regions` is the band as the sink splits it.
class BandObserver {
public:
    virtual ~BandObserver() = default;
    virtual void observe(const SourceBand& band, std::span<const RegionRows> regions) = 0;
};

// Where the texels of a non-finite value were found, in the coordinates of the file that holds it.
struct FileTexel {
    int file = 0;
    TexelPosition position;
};

struct SinkResult {
    Projection projection;
    std::optional<FileTexel> first_nonfinite;  // set when the census counted any
    // A sink that downsampled (--max-error): the data bound of its downsample (AreaDownsampler).
    std::optional<double> downsample_bound;
};

// The layout's end of the stream: splits bands into region rows and projects them.
class LayoutSink {
public:
    virtual ~LayoutSink() = default;
    // Appends the rows of `band` to `out`, region by region, in the order they must be summed.
    virtual void split(const SourceBand& band, std::vector<RegionRows>& out) const = 0;
    // Starts projecting `rows`; they point into the band's memory, which stays valid until the next
    // submit() or finish() returns. At most one band is in flight: submit() waits for the previous one.
    virtual void submit(std::span<const RegionRows> rows) = 0;
    // Waits for the band in flight and returns the projection.
    virtual SinkResult finish() = 0;
    // Waits for the band in flight, if any, and discards its outcome (a failing stream calls it
    // before the band's memory goes).
    virtual void drain() noexcept = 0;
};

// One file of a stream: its reader and the transform of its texels to the working space.
struct StreamFile {
    ImageSource* source = nullptr;
    const ColourConversion* conversion = nullptr;  // null: the texels are used as read
};

struct StreamControl {
    // Asked before every band: true stops the stream with Error(interrupted) naming the file.
    std::function<bool()> cancelled;
    // Told after every band the fraction of the stream's bands done.
    std::function<void(double)> progress;
};

struct StreamResult {
    SinkResult sink;
    std::vector<std::uint64_t> decoded_floats;  // per file: the floats its reader handed out
};

// Streams every band of every file, in file order, through the observers and the sink; returns
// what the sink projected. On any failure the sink is drained before the exception leaves.
StreamResult stream_bands(std::span<const StreamFile> files, std::span<BandObserver* const> observers, LayoutSink& sink,
                          const StreamControl& control);

}  // namespace shprobe::detail
