// The direct Radiance RGBE reader (radiance.h): the header parsed as the format defines it, scanlines
// decoded a band at a time (the next band decoded on a second thread while the caller projects this
// one), so that a .hdr map is read at its decode speed in memory bounded by two bands.
#include "radiance.h"

#include "band_prefetch.h"
#include "image_reading.h"
#include "parallel.h"

#include <shprobe/error.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fcntl.h>
#include <unistd.h>
#include <vector>

namespace shprobe::radiance {

std::pair<int, int> Orientation::stored(int row, int column) const {
    const int y_up = height - 1 - row;  // along +Y, from the bottom
    const int first = x_major ? column : y_up, second = x_major ? y_up : column;
    return {first_decreasing ? scanlines - 1 - first : first, second_decreasing ? scanline_length - 1 - second : second};
}

namespace {

bool parse_axis(std::string_view& s, char& sign, char& axis) {
    if (s.size() < 2 || (s[0] != '+' && s[0] != '-') || (s[1] != 'X' && s[1] != 'Y')) return false;
    sign = s[0];
    axis = s[1];
    s.remove_prefix(2);
    return true;
}

bool parse_size(std::string_view& s, int& n) {
    if (s.empty() || s[0] != ' ') return false;
    while (!s.empty() && s[0] == ' ') s.remove_prefix(1);
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), n);
    if (ec != std::errc() || end == s.data() || n < 0) return false;
    s.remove_prefix(static_cast<std::size_t>(end - s.data()));
    return true;
}

}  // namespace

std::optional<Orientation> parse_resolution(std::string_view line) {
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r' || line.back() == ' ')) line.remove_suffix(1);
    Orientation o;
    o.text = std::string(line);
    char s1, a1, s2, a2;
    if (!parse_axis(line, s1, a1) || !parse_size(line, o.scanlines)) return std::nullopt;
    if (line.empty() || line[0] != ' ') return std::nullopt;
    while (!line.empty() && line[0] == ' ') line.remove_prefix(1);
    if (!parse_axis(line, s2, a2) || !parse_size(line, o.scanline_length) || !line.empty() || a1 == a2) return std::nullopt;
    o.x_major = a1 == 'X';
    o.first_decreasing = s1 == '-';
    o.second_decreasing = s2 == '-';
    o.width = o.x_major ? o.scanlines : o.scanline_length;
    o.height = o.x_major ? o.scanline_length : o.scanlines;
    return o;
}

bool is_radiance_file(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) return false;
    char magic[2] = {};
    const bool yes = ::read(fd, magic, 2) == 2 && magic[0] == '#' && magic[1] == '?';
    ::close(fd);
    return yes;
}

namespace {

using namespace reading;

constexpr std::size_t max_header_bytes = 1 << 16;

// 2^(e − 136) for e > 0 and 0 for e = 0, so that m · scale[e] is a channel: exact in float for every
// m and e (the smallest, 2^-135, is a float subnormal).
const std::array<float, 256> exponent_scale = [] {
    std::array<float, 256> t{};
    for (int e = 1; e < 256; ++e) t[static_cast<std::size_t>(e)] = std::ldexp(1.0f, e - 136);
    return t;
}();

// A file read front to back through a buffer of its own, knowing the offset of every byte.
class Input {
public:
    Input(const std::string& path) : path_(path) {
        fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd_ < 0) throw_bad_input("read: " + quote(path) + ": " + std::strerror(errno));
    }
    ~Input() { ::close(fd_); }
    Input(const Input&) = delete;
    Input& operator=(const Input&) = delete;

    std::uint64_t offset() const { return offset_; }
    void seek(std::uint64_t offset) {
        offset_ = offset;
        begin_ = end_ = 0;
    }
    // The next byte, or -1 at the end of the file.
    int get() {
        if (begin_ == end_ && !fill()) return -1;
        ++offset_;
        return buffer_[begin_++];
    }
    // n bytes into out; false when the file ends first.
    bool read(std::uint8_t* out, std::size_t n) {
        while (n > 0) {
            if (begin_ == end_ && !fill()) return false;
            const std::size_t k = std::min(n, end_ - begin_);
            std::memcpy(out, buffer_.data() + begin_, k);
            begin_ += k;
            offset_ += k;
            out += k;
            n -= k;
        }
        return true;
    }

private:
    bool fill() {
        for (;;) {
            const ssize_t n = ::pread(fd_, buffer_.data(), buffer_.size(), static_cast<off_t>(offset_));
            if (n < 0 && errno == EINTR) continue;
            if (n < 0) throw_bad_input("read: " + quote(path_) + ": at byte " + std::to_string(offset_) + ": " + std::strerror(errno));
            begin_ = 0;
            end_ = static_cast<std::size_t>(n);
            return n > 0;
        }
    }

    std::string path_;
    int fd_ = -1;
    std::vector<std::uint8_t> buffer_ = std::vector<std::uint8_t>(std::size_t{1} << 20);
    std::size_t begin_ = 0, end_ = 0;
    std::uint64_t offset_ = 0;
};

// Why a scanline could not be decoded (the caller names the rows).
struct ScanlineError {
    std::string why;
};

class RadianceSource final : public PrefetchingSource {
public:
    RadianceSource(const std::string& path, const ReadOptions& options) : input_(path) {
        info_.path = path;
        info_.format = "hdr";
        if (options.mip_level != 0) throw_bad_input("read: " + quote(path) + ": has no MIP level " + std::to_string(options.mip_level));
        read_header();
        if (orientation_.scanlines == 0 || orientation_.scanline_length == 0)
            throw_bad_input("read: " + quote(path) + ": the image has no texels (" + std::to_string(orientation_.width) + "x" +
                            std::to_string(orientation_.height) + ", 3 channels)");
        const std::uintmax_t file_bytes = std::filesystem::file_size(path);
        check_header_size(path, orientation_.scanline_length, orientation_.scanlines, file_bytes);
        info_.width = info_.data_width = orientation_.width;
        info_.height = info_.data_height = orientation_.height;
        check_display_size(path, info_.width, info_.height);
        info_.file_channels = {"R", "G", "B"};
        info_.channels_used = colour_channels(info_);
        info_.pixel_type = "float";
        refuse_implausibly_large_file(path, file_bytes, 3.0 * info_.width * static_cast<double>(info_.height), info_.width, info_.height);
        band_rows_ = band_rows_for(path, info_.width, info_.height, 1, 3 * sizeof(float), 1, options);
        if (!orientation_.standard()) {
            // Read whole, as RGBE bytes: a picture row is not one stored scanline.
            const double bytes = 4.0 * info_.width * static_cast<double>(info_.height);
            const double bound = 4.0 * static_cast<double>(options.max_band_bytes);
            if (bytes > bound)
                throw_bad_input("read: " + quote(path) + ": an image in the orientation " + quote(orientation_.text) + " is read whole: " +
                                std::to_string(static_cast<long long>(bytes / 1048576)) + " MiB, more than the bound of " +
                                std::to_string(static_cast<long long>(bound / 1048576)) + " MiB");
        }
        band_offsets_.push_back(input_.offset());
        allow_prefetch(detail::resolve_threads(options.threads) > 1);
    }

    ~RadianceSource() override { wait(); }

private:
    [[noreturn]] void header_error(const std::string& why) const { throw_bad_input("read: " + quote(info_.path) + ": header: " + why); }

    // One header line (without its newline), or nullopt at the end of the file.
    std::optional<std::string> header_line() {
        std::string line;
        for (;;) {
            const int c = input_.get();
            if (c < 0) return line.empty() ? std::nullopt : std::optional(line);
            if (input_.offset() > max_header_bytes)
                header_error("no end within its first " + std::to_string(max_header_bytes >> 10) + " KiB (a blank line ends it)");
            if (c == '\n') return line;
            line.push_back(static_cast<char>(c));
        }
    }

    static std::optional<std::vector<double>> numbers(std::string_view text, std::size_t count) {
        std::vector<double> v;
        while (!text.empty()) {
            while (!text.empty() && (text[0] == ' ' || text[0] == '\t')) text.remove_prefix(1);
            if (text.empty()) break;
            double x = 0;
            const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
            if (ec != std::errc() || end == text.data()) return std::nullopt;
            v.push_back(x);
            text.remove_prefix(static_cast<std::size_t>(end - text.data()));
        }
        if (v.size() != count) return std::nullopt;
        return v;
    }

    void read_header() {
        const std::optional<std::string> first = header_line();
        if (!first || first->rfind("#?", 0) != 0) header_error("does not start with the Radiance signature #?");
        std::array<double, 3> divide{1, 1, 1};
        std::string applied;
        for (;;) {
            const std::optional<std::string> line = header_line();
            if (!line) header_error("the file ends before the blank line that ends the header");
            if (line->empty()) break;
            const std::string& l = *line;
            const auto value = [&](const char* key) -> std::optional<std::string_view> {
                const std::size_t n = std::strlen(key);
                if (l.compare(0, n, key) != 0) return std::nullopt;
                return std::string_view(l).substr(n);
            };
            if (auto f = value("FORMAT=")) {
                std::string_view v = *f;
                while (!v.empty() && v.back() == ' ') v.remove_suffix(1);
                if (v == "32-bit_rle_xyze")
                    header_error("FORMAT=32-bit_rle_xyze (CIE XYZ texels) is not read; convert the file to 32-bit_rle_rgbe (Radiance's ra_xyze -r)");
                if (v != "32-bit_rle_rgbe") header_error(quote(l) + " is not a format shprobe reads (FORMAT=32-bit_rle_rgbe)");
            } else if (auto e = value("EXPOSURE=")) {
                const auto x = numbers(*e, 1);
                if (!x || !std::isfinite((*x)[0]) || (*x)[0] <= 0) header_error(quote(l) + ": EXPOSURE must be one positive number");
                for (double& d : divide) d *= (*x)[0];
                applied += (applied.empty() ? "" : ", ") + l;
            } else if (auto c = value("COLORCORR=")) {
                const auto x = numbers(*c, 3);
                bool ok = x.has_value();
                for (std::size_t i = 0; ok && i < 3; ++i) ok = std::isfinite((*x)[i]) && (*x)[i] > 0;
                if (!ok) header_error(quote(l) + ": COLORCORR must be three positive numbers");
                for (std::size_t i = 0; i < 3; ++i) divide[i] *= (*x)[i];
                applied += (applied.empty() ? "" : ", ") + l;
            } else if (auto g = value("GAMMA=")) {
                // OpenImageIO's reading of the line, so that a file's colour space does not depend on
                // the reader: 1/GAMMA rounded to hundredths, "linear" when that is 1.
                const auto x = numbers(*g, 1);
                if (!x || !std::isfinite((*x)[0]) || (*x)[0] <= 0) header_error(quote(l) + ": GAMMA must be one positive number");
                const float inverse = std::round(100.0f * static_cast<float>(1.0 / (*x)[0])) / 100.0f;
                char name[32];
                std::snprintf(name, sizeof name, "Gamma%.2g", static_cast<double>(inverse));
                info_.colorspace = inverse == 1.0f ? "linear" : name;
            }
        }
        if (info_.colorspace.empty()) info_.colorspace = "linear";
        if (!applied.empty()) {
            for (std::size_t i = 0; i < 3; ++i) {
                info_.decode_scale[i] = 1.0 / divide[i];
                scale_[i] = static_cast<float>(info_.decode_scale[i]);
                if (!std::isfinite(scale_[i]) || scale_[i] == 0)
                    header_error(applied + " divide the texels by " + std::to_string(divide[i]) + ", beyond the range of a float");
            }
            info_.decode_scale_origin = applied;
            scaled_ = true;
        }
        std::optional<std::string> res;
        res = header_line();
        if (!res) header_error("missing image size specifier (a resolution line such as \"-Y 1024 +X 2048\" after the blank line)");
        const std::optional<Orientation> o = parse_resolution(*res);
        if (!o)
            header_error("missing image size specifier: " + quote(*res) + " is not a resolution line (such as \"-Y 1024 +X 2048\")");
        orientation_ = *o;
    }

    // One stored scanline of n texels into rgbe (4n bytes, interleaved).
    void scanline(std::uint8_t* rgbe, int n) {
        const auto ends = [&] { return ScanlineError{"truncated: the file ends at byte " + std::to_string(input_.offset())}; };
        std::uint8_t head[4];
        if (!input_.read(head, 4)) throw ends();
        if (n >= 8 && n <= 0x7fff && head[0] == 2 && head[1] == 2 && !(head[2] & 0x80)) {
            if ((head[2] << 8 | head[3]) != n)
                throw ScanlineError{"a run-length-encoded scanline of " + std::to_string(head[2] << 8 | head[3]) + " texels where the image has " +
                                    std::to_string(n) + " (byte " + std::to_string(input_.offset() - 4) + ")"};
            for (int c = 0; c < 4; ++c) {
                int x = 0;
                while (x < n) {
                    const int count = input_.get();
                    if (count < 0) throw ends();
                    const bool run = count > 128;
                    const int length = run ? count - 128 : count;
                    if (length == 0 || length > n - x)
                        throw ScanlineError{"a run of " + std::to_string(length) + " texels where " + std::to_string(n - x) +
                                            " remain in the scanline (byte " + std::to_string(input_.offset() - 1) + ")"};
                    if (run) {
                        const int v = input_.get();
                        if (v < 0) throw ends();
                        for (int i = 0; i < length; ++i) rgbe[4 * (x + i) + c] = static_cast<std::uint8_t>(v);
                    } else {
                        for (int i = 0; i < length; ++i) {
                            const int v = input_.get();
                            if (v < 0) throw ends();
                            rgbe[4 * (x + i) + c] = static_cast<std::uint8_t>(v);
                        }
                    }
                    x += length;
                }
            }
            return;
        }
        // Flat texels, where (1, 1, 1, k) repeats the texel before it k·2^(8·r) times, r counting the
        // repeat texels just before it (the format's old run-length encoding).
        int x = 0, shift = 0;
        std::uint8_t t[4] = {head[0], head[1], head[2], head[3]};
        for (;;) {
            if (t[0] == 1 && t[1] == 1 && t[2] == 1) {
                if (x == 0) throw ScanlineError{"a repeat texel (1 1 1 n) with no texel before it (byte " + std::to_string(input_.offset() - 4) + ")"};
                const std::uint64_t count = static_cast<std::uint64_t>(t[3]) << shift;
                if (shift > 24 || count > static_cast<std::uint64_t>(n - x))
                    throw ScanlineError{"a repeat of more texels than remain in the scanline (byte " + std::to_string(input_.offset() - 4) + ")"};
                for (std::uint64_t i = 0; i < count; ++i, ++x) std::memcpy(rgbe + 4 * x, rgbe + 4 * (x - 1), 4);
                shift += 8;
            } else {
                std::memcpy(rgbe + 4 * x, t, 4);
                ++x;
                shift = 0;
            }
            if (x == n) return;
            if (!input_.read(t, 4)) throw ends();
        }
    }

    void to_float(const std::uint8_t* rgbe, float* out, int n) const {
        for (int i = 0; i < n; ++i, rgbe += 4, out += 3) {
            const float f = exponent_scale[rgbe[3]];
            out[0] = static_cast<float>(rgbe[0]) * f;
            out[1] = static_cast<float>(rgbe[1]) * f;
            out[2] = static_cast<float>(rgbe[2]) * f;
            if (scaled_) {
                out[0] *= scale_[0];
                out[1] *= scale_[1];
                out[2] *= scale_[2];
            }
        }
    }

    RowBand crop(int k, const std::vector<float>& buffer) const override {
        const int y0 = k * band_rows_;
        return crop_to_display(info_, y0, std::min(info_.height, y0 + band_rows_), 3, buffer);
    }

    // Band k into buffer: the standard orientation scanline by scanline from the band's offset, any
    // other from the whole image read once.
    void decode(int k, std::vector<float>& buffer) override {
        const int y0 = k * band_rows_, y1 = std::min(info_.height, y0 + band_rows_);
        const int w = info_.width;
        buffer.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(y1 - y0) * 3);
        int row = y0;  // the stored scanline being decoded
        try {
            if (orientation_.standard()) {
                // Bands are decoded in order; one already passed is found again by its offset.
                while (static_cast<int>(band_offsets_.size()) <= k) decode_rows(static_cast<int>(band_offsets_.size()) - 1, nullptr, row);
                input_.seek(band_offsets_[static_cast<std::size_t>(k)]);
                decode_rows(k, buffer.data(), row);
                return;
            }
            if (whole_.empty()) read_whole(row);
            for (int r = y0; r < y1; ++r) {
                float* out = buffer.data() + static_cast<std::size_t>(r - y0) * static_cast<std::size_t>(w) * 3;
                for (int x = 0; x < w; ++x) {
                    const auto [s, i] = orientation_.stored(r, x);
                    to_float(whole_.data() + 4 * (static_cast<std::size_t>(s) * static_cast<std::size_t>(orientation_.scanline_length) +
                                                  static_cast<std::size_t>(i)),
                             out + 3 * x, 1);
                }
            }
        } catch (const ScanlineError& e) {
            throw_bad_input(rows_message(info_, y0, y1, "scanline " + std::to_string(row) + ": " + e.why));
        }
    }

    // The rows of band k (standard orientation, the input at the band's offset) into out, or skipped
    // when out is null; records where the next band starts. `row` follows the scanline decoded.
    void decode_rows(int k, float* out, int& row) {
        const int y0 = k * band_rows_, y1 = std::min(info_.height, y0 + band_rows_);
        const int w = info_.width;
        input_.seek(band_offsets_[static_cast<std::size_t>(k)]);
        rgbe_.resize(4 * static_cast<std::size_t>(w));
        for (row = y0; row < y1; ++row) {
            scanline(rgbe_.data(), w);
            if (!out) continue;
            float* dst = out + static_cast<std::size_t>(row - y0) * static_cast<std::size_t>(w) * 3;
            to_float(rgbe_.data(), dst, w);
        }
        if (static_cast<int>(band_offsets_.size()) == k + 1) band_offsets_.push_back(input_.offset());
    }

    void read_whole(int& row) {
        const int n = orientation_.scanline_length;
        whole_.resize(4 * static_cast<std::size_t>(n) * static_cast<std::size_t>(orientation_.scanlines));
        input_.seek(band_offsets_.front());
        for (int s = 0; s < orientation_.scanlines; ++s) {
            row = s;
            scanline(whole_.data() + 4 * static_cast<std::size_t>(n) * static_cast<std::size_t>(s), n);
        }
    }

    Input input_;
    Orientation orientation_;
    std::array<float, 3> scale_{1, 1, 1};
    bool scaled_ = false;
    std::vector<std::uint64_t> band_offsets_;  // where band b's first scanline starts, for the bands reached
    std::vector<std::uint8_t> rgbe_, whole_;
};

}  // namespace

std::unique_ptr<ImageSource> open_radiance(const std::string& path, const ReadOptions& options) {
    return std::make_unique<RadianceSource>(path, options);
}

}  // namespace shprobe::radiance
