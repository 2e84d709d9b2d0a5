// The direct PFM reader (pfm.h): a band of picture rows is one block of the file (the rows are stored
// bottom up), read with one pread, turned the right way up and byte-swapped as the scale says.
#include "pfm.h"

#include "band_prefetch.h"
#include "image_reading.h"
#include "parallel.h"

#include <shprobe/error.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <unistd.h>

namespace shprobe::pfm {

namespace {
bool is_space(int c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }
}  // namespace

bool is_pfm_file(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) return false;
    char magic[3] = {};
    const bool yes = ::read(fd, magic, 3) == 3 && magic[0] == 'P' && (magic[1] == 'F' || magic[1] == 'f') && is_space(magic[2]);
    ::close(fd);
    return yes;
}

namespace {

using namespace reading;

constexpr std::size_t max_header_bytes = 4096;

class PfmSource final : public PrefetchingSource {
public:
    PfmSource(const std::string& path, const ReadOptions& options) {
        info_.path = path;
        info_.format = "pnm";  // OpenImageIO's name for the family, so that a result does not depend on the reader
        if (options.mip_level != 0) throw_bad_input("read: " + quote(path) + ": has no MIP level " + std::to_string(options.mip_level));
        fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd_ < 0) throw_bad_input("read: " + quote(path) + ": " + std::strerror(errno));
        file_bytes_ = std::filesystem::file_size(path);
        read_header();
        check_header_size(path, info_.width, info_.height, file_bytes_);
        info_.data_width = info_.width;
        info_.data_height = info_.height;
        check_display_size(path, info_.width, info_.height);
        info_.file_channels = channels_ == 3 ? std::vector<std::string>{"R", "G", "B"} : std::vector<std::string>{"Y"};
        info_.channels_used = colour_channels(info_);
        info_.pixel_type = "float";
        info_.colorspace = "Rec709";
        info_.colorspace_guessed = true;  // PFM has no colour metadata
        refuse_implausibly_large_file(path, file_bytes_, static_cast<double>(channels_) * info_.width * static_cast<double>(info_.height),
                                      info_.width, info_.height);
        band_rows_ = band_rows_for(path, info_.width, info_.height, 1, static_cast<std::size_t>(channels_) * sizeof(float), 1, options);
        allow_prefetch(detail::resolve_threads(options.threads) > 1);
    }
    ~PfmSource() override {
        wait();
        ::close(fd_);
    }

private:
    [[noreturn]] void header_error(const std::string& why) const { throw_bad_input("read: " + quote(info_.path) + ": header: " + why); }

    void read_header() {
        char text[max_header_bytes];
        const ssize_t n = ::pread(fd_, text, sizeof text, 0);
        if (n < 3) header_error("too short for a PFM header");
        const std::string_view all(text, static_cast<std::size_t>(n));
        channels_ = all[1] == 'F' ? 3 : 1;
        std::size_t at = 2;
        // White space and comments, then one token.
        const auto token = [&](const char* what) {
            for (;;) {
                while (at < all.size() && is_space(all[at])) ++at;
                if (at < all.size() && all[at] == '#') {
                    while (at < all.size() && all[at] != '\n') ++at;
                    continue;
                }
                break;
            }
            const std::size_t begin = at;
            while (at < all.size() && !is_space(all[at])) ++at;
            if (at == begin || at == all.size()) {
                if (all.size() < max_header_bytes)
                    header_error("the file ends (at byte " + std::to_string(all.size()) + ") inside the header, at its " + what);
                header_error(std::string("no ") + what + " within its first " + std::to_string(max_header_bytes) + " bytes");
            }
            return all.substr(begin, at - begin);
        };
        const auto size = [&](const char* what) {
            const std::string_view t = token(what);
            int v = 0;
            const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
            if (ec != std::errc() || end != t.data() + t.size() || v < 0)
                header_error(std::string("the ") + what + " " + quote(std::string(t)) + " is not a size");
            return v;
        };
        info_.width = size("width");
        info_.height = size("height");
        const std::string_view s = token("scale");
        double scale = 0;
        const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), scale);
        if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(scale) || scale == 0)
            header_error("the scale " + quote(std::string(s)) + " is not a non-zero number (its sign says the byte order)");
        little_endian_ = scale < 0;
        scale_ = static_cast<float>(std::fabs(scale));
        if (!std::isfinite(scale_) || scale_ == 0) header_error("the scale " + quote(std::string(s)) + " is beyond the range of a float");
        if (scale_ != 1.0f) {
            info_.decode_scale = {scale_, scale_, scale_};
            info_.decode_scale_origin = "PFM scale " + std::string(s);
        }
        data_offset_ = at + 1;  // the one white-space byte after the scale
        if (info_.width == 0 || info_.height == 0)
            throw_bad_input("read: " + quote(info_.path) + ": the image has no texels (" + std::to_string(info_.width) + "x" +
                            std::to_string(info_.height) + ", " + std::to_string(channels_) + " channels)");
    }

    RowBand crop(int k, const std::vector<float>& buffer) const override {
        const int y0 = k * band_rows_;
        return crop_to_display(info_, y0, std::min(info_.height, y0 + band_rows_), channels_, buffer);
    }

    void decode(int k, std::vector<float>& buffer) override {
        const int y0 = k * band_rows_, y1 = std::min(info_.height, y0 + band_rows_);
        const std::size_t row_floats = static_cast<std::size_t>(info_.width) * static_cast<std::size_t>(channels_);
        const std::size_t row_bytes = row_floats * sizeof(float);
        // Picture rows y0..y1-1 are stored rows H-y1..H-y0-1, one block.
        const std::uint64_t first = data_offset_ + static_cast<std::uint64_t>(info_.height - y1) * row_bytes;
        const std::uint64_t bytes = static_cast<std::uint64_t>(y1 - y0) * row_bytes;
        if (first + bytes > file_bytes_)
            throw_bad_input(rows_message(info_, y0, y1, "truncated: the file ends at byte " + std::to_string(file_bytes_) + ", these rows need bytes " +
                                                            std::to_string(first) + "-" + std::to_string(first + bytes - 1)));
        block_.resize(static_cast<std::size_t>(bytes));
        std::size_t done = 0;
        while (done < block_.size()) {
            const ssize_t n = ::pread(fd_, block_.data() + done, block_.size() - done, static_cast<off_t>(first + done));
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0)
                throw_bad_input(rows_message(info_, y0, y1, n == 0 ? "truncated: the file ends at byte " + std::to_string(first + done) : std::strerror(errno)));
            done += static_cast<std::size_t>(n);
        }
        buffer.resize(static_cast<std::size_t>(y1 - y0) * row_floats);
        const bool swap = little_endian_ != (std::endian::native == std::endian::little);
        for (int r = y0; r < y1; ++r) {
            const unsigned char* src = block_.data() + static_cast<std::size_t>(y1 - 1 - r) * row_bytes;
            float* dst = buffer.data() + static_cast<std::size_t>(r - y0) * row_floats;
            for (std::size_t i = 0; i < row_floats; ++i) {
                std::uint32_t u;
                std::memcpy(&u, src + 4 * i, 4);
                if (swap) u = __builtin_bswap32(u);
                float f;
                std::memcpy(&f, &u, 4);
                dst[i] = scale_ * f;
            }
        }
    }

    int fd_ = -1;
    std::uintmax_t file_bytes_ = 0;
    std::uint64_t data_offset_ = 0;
    int channels_ = 3;
    bool little_endian_ = true;
    float scale_ = 1;
    std::vector<unsigned char> block_;
};

}  // namespace

std::unique_ptr<ImageSource> open_pfm(const std::string& path, const ReadOptions& options) { return std::make_unique<PfmSource>(path, options); }

}  // namespace shprobe::pfm
