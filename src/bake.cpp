#include <shprobe/bake.h>

#include <shprobe/error.h>
#include <shprobe/sha256.h>

#include <algorithm>
#include <cmath>
#include <future>
#include <thread>

namespace shprobe {

void validate(const BakeOptions& o) {
    if (o.order < 0 || o.order > max_bake_order)
        throw_usage("--order: " + std::to_string(o.order) + " is outside 0.." + std::to_string(max_bake_order));
    if (o.threads < 0) throw_usage("--threads: must be at least 1 (or 0 for every core)");
    if (!std::isfinite(o.frame.yaw_degrees)) throw_usage("--yaw: must be a finite number of degrees");
    if (o.nonfinite.policy == NonFinitePolicy::clamp && !(std::isfinite(o.nonfinite.clamp_value) && o.nonfinite.clamp_value >= 0))
        throw_usage("--nonfinite: clamp=V needs a finite V >= 0");
}

SHCoefficients to_output_frame(const SHCoefficients& pole_frame, const FrameOptions& frame) {
    // canonical = Pᵀ · pole, output = M · canonical.
    const Mat3 t = frame_matrix(frame) * transpose(latlong_pole_from_canonical());
    return SHRotation(pole_frame.order, t).apply(pole_frame);
}

SHCoefficients project_latlong(const float* rgb, int width, int height, int order, int threads, const FrameOptions& frame,
                               LatLongConvention convention) {
    LatLongProjector projector(width, height, order, threads > 1 ? threads : 0, {NonFinitePolicy::error, 0}, convention);
    RowBand band;
    band.first_row = 0;
    band.rows = height;
    band.first_column = 0;
    band.end_column = width;
    band.channels = 3;
    band.row_stride = static_cast<std::size_t>(width) * 3;
    band.data = rgb;
    projector.project(band);
    return to_output_frame(projector.result().pole_frame, frame);
}

namespace {

int resolve_threads(int requested) {
    if (requested > 0) return requested;
    return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

std::string texel_name(const TexelPosition& p, const std::vector<std::string>& channels) {
    const std::string ch = p.channel < static_cast<int>(channels.size()) ? channels[static_cast<std::size_t>(p.channel)] : std::to_string(p.channel);
    return "(" + std::to_string(p.x) + ", " + std::to_string(p.y) + ", " + ch + ")";
}

}  // namespace

BakeResult bake(const BakeOptions& options) {
    validate(options);
    BakeResult result;
    result.options = options;
    result.options.progress = nullptr;
    result.options.note = nullptr;
    const int threads = resolve_threads(options.threads);

    ReadOptions read = options.read;
    read.threads = threads;
    std::unique_ptr<ImageSource> source = ImageSource::open(options.input, read);
    const ImageInfo& info = source->info();
    const std::string& path = options.input;

    LatLongConvention convention = LatLongConvention::cells;
    if (info.envmap == "cube")
        throw_bad_input("read: " + quote(path) + ": the OpenEXR envmap attribute says cube; only lat-long maps are baked so far");
    if (info.envmap == "latlong") {
        convention = LatLongConvention::openexr;
        if (options.note) options.note("layout: OpenEXR envmap attribute is latlong: using Imf::LatLongMap's mapping (+X left of +Z)");
    }
    if (info.width != 2 * info.height)
        throw_bad_input("read: " + quote(path) + ": " + std::to_string(info.width) + "x" + std::to_string(info.height) +
                        " is not a 2:1 lat-long map (width must be twice the height)");
    if (convention == LatLongConvention::openexr && (info.width < 2 || info.height < 2))
        throw_bad_input("read: " + quote(path) + ": an OpenEXR lat-long map needs at least 2x2 texels");

    // The content hash runs beside the decoder, on its own read of the file.
    std::future<std::string> hash = std::async(std::launch::async, [&path] { return sha256_file(path); });

    const int internal_order = options.estimate_truncation ? std::min(max_order, std::max(options.order + 2, 8)) : options.order;
    // One thread decodes; the others project (with one thread, the decoder projects between bands).
    LatLongProjector projector(info.width, info.height, internal_order, threads - 1, options.nonfinite, convention);
    std::vector<float> buffers[2];
    const int bands = source->band_count();
    try {
        for (int k = 0; k < bands; ++k) {
            const RowBand band = source->read_band(k, buffers[k % 2]);
            projector.submit(band);
            if (options.progress) options.progress(static_cast<double>(k + 1) / bands);
        }
        projector.wait();
    } catch (...) {
        try {
            hash.wait();
        } catch (...) {
        }
        throw;
    }
    Projection projection = projector.result();
    result.source.sha256 = hash.get();
    result.source.image = info;
    result.source.convention = convention;
    result.census = projection.census;

    if (projection.census.nonfinite > 0 && options.nonfinite.policy == NonFinitePolicy::error) {
        throw_bad_input("read: " + quote(path) + ": " + std::to_string(projection.census.nonfinite) +
                        " non-finite texel value(s) (NaN or infinity), the first at texel " +
                        texel_name(*projection.census.first_nonfinite, info.channels_used) +
                        "; use --nonfinite zero or --nonfinite clamp=V to bake anyway");
    }

    result.frame_matrix = frame_matrix(options.frame);
    const SHCoefficients full = to_output_frame(projection.pole_frame, options.frame);
    result.radiance = full.truncated(options.order);
    result.irradiance = irradiance_from_radiance(result.radiance);
    result.minimum = minimum_irradiance(result.irradiance);
    if (options.estimate_truncation) result.truncation = truncation_estimate(full, options.order);
    return result;
}

}  // namespace shprobe
