#include "structure_files.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfMultiPartOutputFile.h>
#include <ImfOutputPart.h>
#include <ImfPartType.h>

#include <OpenImageIO/imageio.h>

#include <stdexcept>
#include <vector>

namespace shprobe::test {

void write_exr_parts(const std::string& path, int parts) {
    std::vector<Imf::Header> headers;
    headers.reserve(static_cast<std::size_t>(parts));
    for (int p = 0; p < parts; ++p) {
        Imf::Header h(2, 1);
        h.channels().insert("Y", Imf::Channel(Imf::FLOAT));
        std::string name = "p";  // (not "p" + to_string: GCC 12 warns falsely, -Wrestrict)
        name += std::to_string(p);
        h.setName(name);
        h.setType(Imf::SCANLINEIMAGE);
        headers.push_back(std::move(h));
    }
    Imf::MultiPartOutputFile file(path.c_str(), headers.data(), parts);
    float one[2] = {1.0f, 1.0f};
    for (int p = 0; p < parts; ++p) {
        Imf::OutputPart part(file, p);
        Imf::FrameBuffer fb;
        fb.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(one), sizeof(float), 2 * sizeof(float)));
        part.setFrameBuffer(fb);
        part.writePixels(1);
    }
}

void write_tiff_subimages(const std::string& path, int directories) {
    auto out = OIIO::ImageOutput::create("tiff");
    if (!out) throw std::runtime_error("no TIFF writer: " + OIIO::geterror());
    const OIIO::ImageSpec spec(2, 1, 1, OIIO::TypeFloat);
    const std::vector<OIIO::ImageSpec> specs(static_cast<std::size_t>(directories), spec);
    const float one[2] = {1.0f, 1.0f};
    if (!out->open(path, directories, specs.data())) throw std::runtime_error(path + ": " + out->geterror());
    for (int d = 0; d < directories; ++d) {
        if ((d > 0 && !out->open(path, spec, OIIO::ImageOutput::AppendSubimage)) || !out->write_image(OIIO::TypeFloat, one))
            throw std::runtime_error(path + ": " + out->geterror());
    }
    if (!out->close()) throw std::runtime_error(path + ": " + out->geterror());
}

}  // namespace shprobe::test
