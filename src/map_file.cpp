// Output maps as OpenEXR bytes, for write_files_atomically. Written with OpenEXR itself rather than
// OpenImageIO, whose writer stamps every file with the time (capDate): a map must be byte-identical for
// identical inputs. OpenEXR stays in this file.
#include <shprobe/reconstruct.h>

#include <shprobe/error.h>

#include <ImfChannelList.h>
#include <ImfCompression.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfOutputFile.h>
#include <ImfStandardAttributes.h>
#include <Imath/half.h>

#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>

namespace shprobe {

namespace {

// The spellings of {face} a written face set uses: the first that resolve_face_pattern tries.
const std::array<const char*, 6> face_spellings = {"px", "nx", "py", "ny", "pz", "nz"};

bool ends_with_exr(const std::string& path) {
    if (path.size() < 4) return false;
    std::string ext = path.substr(path.size() - 4);
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return ext == ".exr";
}

// An Imf::OStream into memory.
class MemoryStream : public Imf::OStream {
public:
    MemoryStream() : Imf::OStream("(memory)") {}
    void write(const char c[], int n) override {
        const std::size_t end = position_ + static_cast<std::size_t>(n);
        if (end > bytes.size()) bytes.resize(end);
        std::memcpy(bytes.data() + position_, c, static_cast<std::size_t>(n));
        position_ = end;
    }
    std::uint64_t tellp() override { return position_; }
    void seekp(std::uint64_t pos) override { position_ = static_cast<std::size_t>(pos); }
    std::string bytes;

private:
    std::size_t position_ = 0;
};

template <typename T>
std::string write_exr(const std::vector<T>& rgb, const MapPlane& plane, const MapSpec& spec, Imf::PixelType type) {
    const Imath::Box2i data({0, 0}, {plane.width - 1, plane.height - 1});
    // OpenEXR's cube map: the data window holds the six faces, the display window is one face.
    const Imath::Box2i display = spec.layout == Layout::exr_cube ? Imath::Box2i({0, 0}, {spec.face_size - 1, spec.face_size - 1}) : data;
    Imf::Header header(display, data, 1, Imath::V2f(0, 0), 1, Imf::INCREASING_Y, Imf::ZIP_COMPRESSION);
    if (spec.layout == Layout::exr_cube) Imf::addEnvmap(header, Imf::ENVMAP_CUBE);
    const char* names[3] = {"R", "G", "B"};
    Imf::FrameBuffer fb;
    const std::size_t x_stride = 3 * sizeof(T), y_stride = x_stride * static_cast<std::size_t>(plane.width);
    for (int c = 0; c < 3; ++c) {
        header.channels().insert(names[c], Imf::Channel(type));
        fb.insert(names[c], Imf::Slice(type, const_cast<char*>(reinterpret_cast<const char*>(rgb.data() + c)), x_stride, y_stride));
    }
    MemoryStream stream;
    {
        Imf::OutputFile out(stream, header, 1);
        out.setFrameBuffer(fb);
        out.writePixels(plane.height);
    }
    return std::move(stream.bytes);
}

std::string encode_exr(const MapPlane& plane, const MapSpec& spec, const std::string& path) {
    const auto texel = [&](std::size_t i) {
        const std::size_t t = i / 3, w = static_cast<std::size_t>(plane.width);
        return "texel (" + std::to_string(t % w) + ", " + std::to_string(t / w) + ")";
    };
    try {
        if (spec.pixel_type == MapPixelType::float32) {
            // The texels were computed in double: one beyond a float's range became infinite.
            for (std::size_t i = 0; i < plane.rgb.size(); ++i)
                if (!std::isfinite(plane.rgb[i]))
                    throw_output_failed("write: " + quote(path) + ": " + texel(i) + " is beyond a float's range (" +
                                        shortest(std::numeric_limits<float>::max()) + "); the map cannot be written");
            return write_exr(plane.rgb, plane, spec, Imf::FLOAT);
        }
        std::vector<Imath::half> h(plane.rgb.size());
        for (std::size_t i = 0; i < plane.rgb.size(); ++i) {
            if (!(std::abs(plane.rgb[i]) <= 65504.0f))
                throw_output_failed("write: " + quote(path) + ": " + texel(i) + " holds " + std::to_string(plane.rgb[i]) + ", beyond a half's 65504; use float");
            h[i] = Imath::half(plane.rgb[i]);
        }
        return write_exr(h, plane, spec, Imf::HALF);
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw_output_failed("write: " + quote(path) + ": OpenEXR cannot encode the map: " + library_message(e.what()));
    }
}

}  // namespace

void check_map_path(const MapSpec& spec, const std::string& path, const std::string& flag) {
    if (path.empty()) throw_usage(flag + ": expected a path");
    if (!ends_with_exr(path)) throw_usage(flag + ": " + quote(path) + ": maps are written as OpenEXR; give a path ending in .exr");
    const bool placeholder = has_face_placeholder(path);
    if (spec.layout == Layout::faces && !placeholder)
        throw_usage(flag + ": " + quote(path) + ": a faces layout writes six files; put {face} in the path (it becomes px nx py ny pz nz)");
    if (spec.layout != Layout::faces && placeholder)
        throw_usage(flag + ": " + quote(path) + ": {face} names six files, which only the faces layout writes");
}

std::vector<std::string> map_file_paths(const MapSpec& spec, const std::string& path) {
    if (spec.layout != Layout::faces) return {path};
    std::vector<std::string> names;
    for (const char* face : face_spellings) {
        std::string name = path;
        for (std::size_t at; (at = name.find("{face}")) != std::string::npos;) name.replace(at, 6, face);
        names.push_back(name);
    }
    return names;
}

std::vector<std::pair<std::string, std::string>> encode_map_files(const EnvironmentMap& map, const std::string& path, const std::string& flag) {
    check_map_path(map.spec, path, flag);
    const std::vector<std::string> names = map_file_paths(map.spec, path);
    std::vector<std::pair<std::string, std::string>> files;
    for (std::size_t p = 0; p < map.planes.size(); ++p) files.emplace_back(names[p], encode_exr(map.planes[p], map.spec, names[p]));
    return files;
}

}  // namespace shprobe
