#include "json_strict.h"

#include <shprobe/error.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

namespace shprobe::detail {

namespace {

std::string hex_byte(unsigned char c) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "\\x%02x", c);
    return buf;
}

// "[json.exception.parse_error.101] parse error at line 3, column 12: …" → from "parse error".
std::string without_exception_id(std::string what) {
    const std::size_t at = what.find("] ");
    if (at != std::string::npos) what = what.substr(at + 2);
    return outside_text(what);  // "last read: '…'" quotes the offending input raw
}

}  // namespace

void JsonSource::fail(const std::string& pointer, const std::string& what) const {
    // The pointer's keys and the text (a value, nlohmann's "last read: '…'") come from the file.
    throw_bad_input(subject + ": " + quote(path) + ": " + outside_text(pointer.empty() ? "/" : pointer) + ": " + outside_text(what));
}

std::string pointer_token(const std::string& key) {
    std::string out;
    for (char ch : key) {
        const unsigned char c = static_cast<unsigned char>(ch);
        if (ch == '~')
            out += "~0";
        else if (ch == '/')
            out += "~1";
        else if (c < 0x20 || c == 0x7f)
            out += hex_byte(c);
        else
            out += ch;
    }
    return out;
}

template <class Json>
std::string describe(const Json& j) {
    std::string s = j.dump();
    if (s.size() > 40) {
        std::size_t cut = 37;
        while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xc0) == 0x80) --cut;
        s = s.substr(0, cut) + "...";
    }
    return s;
}

std::string number_text(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
}

// The DOM builder of nlohmann's SAX interface, watching every event for duplicate keys and depth.
// (Not Json::parse with a callback: nlohmann 3.11's callback parser scans the whole parent container
// for discarded values at the end of every object, so an array of N objects takes O(N²): an hour for
// a million lights.)
template <class Json>
class StrictSax : public nlohmann::detail::json_sax_dom_parser<Json> {
    using Base = nlohmann::detail::json_sax_dom_parser<Json>;
    struct Frame {
        bool array;
        int next_index = 0;
        std::string pointer, last_key;
        std::set<std::string> keys;
    };

public:
    StrictSax(Json& result, const JsonSource& source) : Base(result, true), source_(source) {}

    // The pointer of the value about to be parsed (the next element of an array, or the value of the
    // key just read).
    std::string value_pointer() const {
        if (frames_.empty()) return "";
        const Frame& p = frames_.back();
        if (p.array) return p.pointer + "/" + std::to_string(p.next_index);
        return p.pointer + "/" + pointer_token(p.last_key);
    }

    bool null() { return scalar(), Base::null(); }
    bool boolean(bool v) { return scalar(), Base::boolean(v); }
    bool number_integer(typename Json::number_integer_t v) { return scalar(), Base::number_integer(v); }
    bool number_unsigned(typename Json::number_unsigned_t v) { return scalar(), Base::number_unsigned(v); }
    bool number_float(typename Json::number_float_t v, const typename Json::string_t& text) { return scalar(), Base::number_float(v, text); }
    bool string(typename Json::string_t& v) { return scalar(), Base::string(v); }
    bool binary(typename Json::binary_t& v) { return scalar(), Base::binary(v); }
    bool start_object(std::size_t n) { return open(false), Base::start_object(n); }
    bool start_array(std::size_t n) { return open(true), Base::start_array(n); }
    bool end_object() { return frames_.pop_back(), Base::end_object(); }
    bool end_array() { return frames_.pop_back(), Base::end_array(); }
    bool key(typename Json::string_t& k) {
        Frame& f = frames_.back();
        f.last_key = k;
        if (!f.keys.insert(f.last_key).second) source_.fail(f.pointer + "/" + pointer_token(f.last_key), "duplicate key");
        return Base::key(k);
    }

private:
    void scalar() {
        if (!frames_.empty() && frames_.back().array) ++frames_.back().next_index;
    }
    void open(bool array) {
        const std::string ptr = value_pointer();
        scalar();
        frames_.push_back({array, 0, ptr, "", {}});
        if (frames_.size() > max_json_depth) source_.fail(ptr, "nested more than " + std::to_string(max_json_depth) + " levels deep");
    }

    const JsonSource& source_;
    std::vector<Frame> frames_;
};

template <class Json>
Json parse_strict(const std::string& text, const JsonSource& source) {
    Json result;
    StrictSax<Json> sax(result, source);
    try {
        Json::sax_parse(text, &sax);
        return result;
    } catch (const typename Json::out_of_range& e) {
        // 406, "number overflow parsing '1e999'": the lexer gives no position, but the value's pointer
        // is known.
        if (e.id == 406) source.fail(sax.value_pointer(), without_exception_id(e.what()));
        throw_bad_input(source.subject + ": " + quote(source.path) + ": " + without_exception_id(e.what()));
    } catch (const typename Json::exception& e) {
        throw_bad_input(source.subject + ": " + quote(source.path) + ": " + without_exception_id(e.what()));
    }
}

template <class Json>
Fields<Json>::Fields(const Json& obj, std::string pointer, const JsonSource& source)
    : obj_(obj), pointer_(std::move(pointer)), source_(source) {
    if (!obj.is_object()) source_.fail(pointer_, "expected an object, got " + describe(obj));
}

template <class Json>
const Json& Fields<Json>::at(const std::string& key) {
    used_.insert(key);
    return obj_.at(key);
}

template <class Json>
double Fields<Json>::number(const std::string& key, std::optional<double> fallback, double min, bool min_exclusive) {
    if (!has(key)) {
        if (fallback) return *fallback;
        source_.fail(where(key), "missing (a number)");
    }
    const Json& v = at(key);
    if (!v.is_number()) source_.fail(where(key), "expected a number, got " + describe(v));
    const double d = v.template get<double>();
    if (!std::isfinite(d)) source_.fail(where(key), "expected a finite number");
    if (d < min || (min_exclusive && d == min))
        source_.fail(where(key), "expected a number " + std::string(min_exclusive ? "> " : ">= ") + number_text(min) + ", got " +
                                     describe(v));
    return d;
}

template <class Json>
std::array<double, 3> Fields<Json>::triple(const std::string& key, std::optional<std::array<double, 3>> fallback) {
    if (!has(key)) {
        if (fallback) return *fallback;
        source_.fail(where(key), "missing (an array of 3 numbers)");
    }
    const Json& v = at(key);
    if (!v.is_array() || v.size() != 3) source_.fail(where(key), "expected an array of 3 numbers, got " + describe(v));
    std::array<double, 3> out{};
    for (std::size_t i = 0; i < 3; ++i) {
        if (!v[i].is_number()) source_.fail(where(key) + "/" + std::to_string(i), "expected a number, got " + describe(v[i]));
        out[i] = v[i].template get<double>();
        if (!std::isfinite(out[i])) source_.fail(where(key) + "/" + std::to_string(i), "expected a finite number");
    }
    return out;
}

template <class Json>
Vec3 Fields<Json>::direction(const std::string& key, std::optional<Vec3> fallback) {
    std::optional<std::array<double, 3>> fb;
    if (fallback) fb = std::array<double, 3>{fallback->x, fallback->y, fallback->z};
    const auto t = triple(key, fb);
    // The sum of squares overflows for [1e200, 1e200, 0] and underflows for [1e-200, 0, 0]: then
    // hypot, so that neither is mistaken for [0, 0, 0] (and ordinary directions keep their bits).
    double n = std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    if (!(n > 0) || !std::isfinite(n)) n = std::hypot(t[0], t[1], t[2]);
    if (!(n > 0) || !std::isfinite(n)) source_.fail(where(key), "expected a non-zero direction, got [0, 0, 0]");
    return {t[0] / n, t[1] / n, t[2] / n};
}

template <class Json>
RGB Fields<Json>::colour(const std::string& key, RGB fallback) {
    const auto t = triple(key, std::array<double, 3>{fallback[0], fallback[1], fallback[2]});
    for (int i = 0; i < 3; ++i)
        if (t[static_cast<std::size_t>(i)] < 0)
            source_.fail(where(key) + "/" + std::to_string(i), "expected a colour component >= 0");
    return {t[0], t[1], t[2]};
}

template <class Json>
bool Fields<Json>::boolean(const std::string& key) {
    if (!has(key)) return false;
    const Json& v = at(key);
    if (!v.is_boolean()) source_.fail(where(key), "expected true or false, got " + describe(v));
    return v.template get<bool>();
}

template <class Json>
std::string Fields<Json>::string(const std::string& key, std::optional<std::string> fallback) {
    if (!has(key)) {
        if (fallback) return *fallback;
        source_.fail(where(key), "missing (a string)");
    }
    const Json& v = at(key);
    if (!v.is_string()) source_.fail(where(key), "expected a string, got " + describe(v));
    return v.template get<std::string>();
}

template <class Json>
void Fields<Json>::reject_unknown(const std::string& what) const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it)
        if (!used_.count(it.key())) source_.fail(where(it.key()), "unknown field for " + what);
}

namespace {

// A named pipe is read (`--lights <(make_lights)` is a pipe too), but a plain open() of one blocks until
// a writer comes, for ever if none does. So it is opened without blocking and given fifo_wait_ms for a
// writer to bring data or hang up; then read to its end, at most one buffer past the bound. Every wait
// is a poll of poll_slice_ms, between which `cancelled` is asked.
constexpr int fifo_wait_ms = 10000;
constexpr int poll_slice_ms = 50;

std::string read_fifo_text(const JsonSource& source, std::uintmax_t max_bytes, const std::string& kind, const std::string& limit,
                           const std::function<bool()>& cancelled) {
    const auto fail = [&](const std::string& what) { throw_bad_input(source.subject + ": " + quote(source.path) + ": " + what); };
    const int fd = ::open(source.path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) fail(std::string("cannot open: ") + std::strerror(errno));
    struct Closer {
        int fd;
        ~Closer() { ::close(fd); }
    } closer{fd};
    // Waits for data (or the writer's end), up to `limit_ms` (< 0: for ever); false when it did not come.
    const auto wait = [&](int limit_ms) {
        for (int waited = 0; limit_ms < 0 || waited < limit_ms; waited += poll_slice_ms) {
            if (cancelled && cancelled()) throw Error(ExitCode::interrupted, source.subject + ": " + quote(source.path) + ": interrupted");
            pollfd p{fd, POLLIN, 0};
            const int ready = ::poll(&p, 1, poll_slice_ms);
            if (ready > 0) return true;
            if (ready < 0 && errno != EINTR) fail(std::string("cannot read: ") + std::strerror(errno));
        }
        return false;
    };
    if (!wait(fifo_wait_ms)) fail("a FIFO that nothing wrote to for " + std::to_string(fifo_wait_ms / 1000) + " s");
    std::string text;
    char buf[1 << 16];
    for (;;) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0 && errno == EAGAIN) {
            wait(-1);
            continue;
        }
        if (n < 0) fail(std::string("cannot read: ") + std::strerror(errno));
        if (n == 0) break;
        text.append(buf, static_cast<std::size_t>(n));
        if (text.size() > max_bytes) fail("more than " + std::to_string(max_bytes) + " bytes; " + kind + " may hold at most " + limit);
    }
    return text;
}

}  // namespace

std::string read_json_text(const JsonSource& source, std::uintmax_t max_bytes, const std::function<bool()>& cancelled) {
    const auto fail = [&](const std::string& what) { throw_bad_input(source.subject + ": " + quote(source.path) + ": " + what); };
    const std::string kind = "a " + source.subject + " file";
    const std::string limit = std::to_string(max_bytes) + " (" + std::to_string(max_bytes >> 20) + " MiB)";
    std::error_code ec;
    const auto status = std::filesystem::status(source.path, ec);
    if (!ec && std::filesystem::is_directory(status)) fail("is a directory, not " + kind);
    if (!ec && std::filesystem::is_regular_file(status)) {
        const std::uintmax_t size = std::filesystem::file_size(source.path, ec);
        if (!ec && size > max_bytes) fail(std::to_string(size) + " bytes; " + kind + " may hold at most " + limit);
    }
    if (!ec && std::filesystem::is_fifo(status)) return read_fifo_text(source, max_bytes, kind, limit, cancelled);
    errno = 0;
    std::ifstream in(source.path, std::ios::binary);
    if (!in) fail(std::string("cannot open: ") + std::strerror(errno ? errno : ENOENT));
    // At most one buffer past the limit is read, so a file that grows is refused too.
    std::string text;
    char buf[1 << 16];
    while (in.read(buf, sizeof buf) || in.gcount() > 0) {
        text.append(buf, static_cast<std::size_t>(in.gcount()));
        if (text.size() > max_bytes) fail("more than " + std::to_string(max_bytes) + " bytes; " + kind + " may hold at most " + limit);
    }
    if (in.bad()) fail(std::string("cannot read: ") + std::strerror(errno ? errno : EIO));
    return text;
}

template std::string describe(const nlohmann::json&);
template std::string describe(const nlohmann::ordered_json&);
template nlohmann::json parse_strict(const std::string&, const JsonSource&);
template nlohmann::ordered_json parse_strict(const std::string&, const JsonSource&);
template class Fields<nlohmann::json>;
template class Fields<nlohmann::ordered_json>;

}  // namespace shprobe::detail
