// ImageSource::open: OpenEXR files (by their magic number) go to OpenEXR itself (exr_source.cpp),
// Radiance files (by their "#?" signature) to shprobe's RGBE reader (radiance_source.cpp), PFM files
// (by "PF" or "Pf") to its PFM reader (pfm_source.cpp); every other format to OpenImageIO, in the module loaded on first use (oiio_module.h).
#include <shprobe/image_source.h>

#include <shprobe/error.h>

#include "exr_source.h"
#include "image_reading.h"
#include "oiio_module.h"
#include "pfm.h"
#include "radiance.h"

namespace shprobe {

namespace {

class ModuleSource final : public ImageSource {
public:
    explicit ModuleSource(std::unique_ptr<oiio_module::Reader> reader) : reader_(std::move(reader)) {
        info_ = reader_->info();
        band_rows_ = reader_->band_rows();
    }

    RowBand read_band(int k, std::vector<float>& buffer) override {
        RowBand band;
        oiio_module::Failure failure;
        if (!reader_->read_band(k, buffer, band, failure)) throw Error(failure.code, failure.message);
        return band;
    }

private:
    std::unique_ptr<oiio_module::Reader> reader_;
};

}  // namespace

ImageSource::~ImageSource() = default;

int ImageSource::band_count() const { return (info_.data_height + band_rows_ - 1) / band_rows_; }

std::unique_ptr<ImageSource> ImageSource::open(const std::string& path, const ReadOptions& options) {
    reading::check_regular_readable_file(path);
    if (is_openexr_file(path)) return open_openexr(path, options);
    if (radiance::is_radiance_file(path)) return radiance::open_radiance(path, options);
    if (pfm::is_pfm_file(path)) return pfm::open_pfm(path, options);
    const oiio_module::Api& oiio = oiio_module::api("read: " + quote(path));
    oiio_module::Failure failure;
    std::unique_ptr<oiio_module::Reader> reader(oiio.open(path, options, failure));
    if (!reader) throw Error(failure.code, failure.message);
    return std::make_unique<ModuleSource>(std::move(reader));
}

}  // namespace shprobe
