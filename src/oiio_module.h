// The boundary between libshprobe and its OpenImageIO module (shprobe-oiio.so).
//
// OpenImageIO brings some 260 shared libraries with it on Debian 12 (OpenVDB, GDAL, FFmpeg, ...):
// linking it costs every run of shprobe about 100 MiB of resident memory and half a second of dynamic
// loading, even `shprobe --version`. So it lives in a module that libshprobe loads (dlopen) the first
// time a file needs it — an image that is not OpenEXR (OpenEXR is read by OpenEXR itself,
// exr_source.cpp) — and never otherwise. Reading is all it does: the preview's PNG is written with zlib
// (preview.cpp), so a preview never loads it.
//
// The module is built from the same sources in the same build as libshprobe, and it is found beside
// the program (oiio_loader.cpp). Nothing is thrown across the boundary: each call reports a failure as
// an exit code and a message, and libshprobe throws its own Error. The structs that cross are checked
// by size and by abi_version when the module is loaded.
#pragma once

#include <shprobe/error.h>
#include <shprobe/image_source.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace shprobe::oiio_module {

// Raised whenever a declaration below or a struct it uses changes meaning (3: the console lock).
inline constexpr int abi_version = 3;

struct Failure {
    ExitCode code = ExitCode::success;
    std::string message;
};

// An image opened by OpenImageIO, read in bands (ImageSource's contract).
class Reader {
public:
    virtual ~Reader() = default;
    virtual const ImageInfo& info() const = 0;
    virtual int band_rows() const = 0;
    // Returns false and fills `failure` when the band cannot be decoded.
    virtual bool read_band(int k, std::vector<float>& buffer, RowBand& band, Failure& failure) = 0;
};

struct Api {
    int abi_version;
    std::size_t image_info_size, read_options_size, row_band_size;
    // nullptr and `failure` filled when the file cannot be opened.
    Reader* (*open)(const std::string& path, const ReadOptions& options, Failure& failure);
    // The lock that shprobe's console output takes (console_mutex()), held while libraries may print.
    void (*set_console_mutex)(std::mutex* mutex);
};

// The module's one exported symbol.
inline constexpr const char* entry_point = "shprobe_oiio_module_api";
using EntryPoint = const Api* (*)();

// The module's file name, and where it is looked for (oiio_loader.cpp).
inline constexpr const char* file_name = "shprobe-oiio.so";

// Loads the module on first use (thread-safe) and returns its functions. Throws Error(internal) naming
// `what_for` (e.g. "read: \"sky.hdr\"") and every place looked in when it cannot be loaded.
const Api& api(const std::string& what_for);

}  // namespace shprobe::oiio_module
