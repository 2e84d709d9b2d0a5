#include "json_strict.h"

#include <shprobe/error.h>

#include <algorithm>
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

std::string JsonPath::pointer(std::size_t n) const {
    std::string out;
    for (std::size_t i = 0; i < n; ++i) out += "/" + (is_index(i) ? std::to_string(index(i)) : pointer_token(key(i)));
    return out;
}

namespace {

// An object's keys, remembered to refuse a duplicate: a short list searched in order (most objects
// have a handful of keys), a set beyond it.
class KeySet {
public:
    bool insert(const std::string& key) {
        if (many_.empty()) {
            for (const std::string& k : few_)
                if (k == key) return false;
            if (few_.size() < 16) {
                few_.push_back(key);
                return true;
            }
            many_.insert(few_.begin(), few_.end());
            few_.clear();
        }
        return many_.insert(key).second;
    }
    std::size_t size() const { return few_.size() + many_.size(); }
    void clear() {
        few_.clear();
        many_.clear();
    }

private:
    std::vector<std::string> few_;
    std::set<std::string> many_;
};

}  // namespace

// The handler of nlohmann's SAX interface: builds what the plan keeps, and watches every event —
// kept or not — for duplicate keys, depth and the values held. (Not Json::parse with a callback:
// nlohmann 3.11's callback parser scans the whole parent container for discarded values at the end
// of every object, so an array of N objects takes O(N²): an hour for a million lights. Nor
// json_sax_dom_parser, which builds everything.)
template <class Json>
class StrictSax {
    enum class Mode { build, filter, skip };
    // An open container; its JsonLevel (the step into its current member) is levels_[depth].
    struct Frame {
        Mode mode = Mode::build;
        Json* container = nullptr;  // where its members go; null when skipped
        KeySet keys;
        bool stream = false;        // a streamed element, handed over when it closes
        std::size_t region = 0;     // steps in the path of the outermost value built or skipped with it
        std::size_t held_before = 0;
    };

public:
    StrictSax(Json& root, const JsonSource& source, const JsonPlan<Json>& plan) : root_(root), source_(source), plan_(plan) {}

    // The pointer of the value about to be read (the next element of an array, or the value of the key
    // just read).
    std::string value_pointer() const {
        if (depth_ == 0) return "";
        const JsonLevel& l = levels_[depth_ - 1];
        return path(depth_ - 1).pointer() + "/" + (l.array ? std::to_string(l.count) : pointer_token(l.last_key));
    }

    bool null() { return scalar(Json(nullptr)); }
    bool boolean(bool v) { return scalar(Json(v)); }
    bool number_integer(typename Json::number_integer_t v) { return scalar(Json(v)); }
    bool number_unsigned(typename Json::number_unsigned_t v) { return scalar(Json(v)); }
    bool number_float(typename Json::number_float_t v, const typename Json::string_t&) { return scalar(Json(v)); }
    bool string(typename Json::string_t& v) { return scalar(Json(std::move(v))); }
    bool binary(typename Json::binary_t& v) { return scalar(Json(typename Json::binary_t(std::move(v)))); }
    bool start_object(std::size_t) { return open(false); }
    bool start_array(std::size_t) { return open(true); }
    bool end_object() { return close(); }
    bool end_array() { return close(); }
    bool key(typename Json::string_t& k) {
        JsonLevel& l = levels_[depth_ - 1];
        Frame& f = frames_[depth_ - 1];
        l.last_key = k;
        if (!f.keys.insert(l.last_key)) source_.fail(path(depth_ - 1).pointer() + "/" + pointer_token(l.last_key), "duplicate key");
        hold(1, f.region);
        return true;
    }
    template <class Exception>
    bool parse_error(std::size_t, const std::string&, const Exception& e) {
        throw e;
    }

private:
    JsonPath path(std::size_t n) const { return JsonPath(levels_.data(), n); }

    // What the value about to be read becomes.
    struct Start {
        Mode mode;
        Json* target;  // null: not built
        bool stream;
        std::size_t region;
    };

    Start begin() {
        Start s{Mode::build, nullptr, false, depth_};
        if (depth_ == 0) {
            JsonRead read;
            if (plan_.decide) read = plan_.decide(path(0));
            s.mode = read.take == JsonTake::build ? Mode::build : read.take == JsonTake::filter ? Mode::filter : Mode::skip;
            if (s.mode != Mode::skip) s.target = &root_;
        } else {
            JsonLevel& l = levels_[depth_ - 1];
            Frame& f = frames_[depth_ - 1];
            if (l.array) ++l.count;
            if (f.mode != Mode::filter) {
                s.mode = f.mode;
                s.region = f.region;
                if (f.container) s.target = place(f, l);
            } else {
                JsonRead read;
                if (plan_.decide) read = plan_.decide(path(depth_));
                s.stream = read.stream && l.array && !streaming_;
                s.mode = read.take == JsonTake::build ? Mode::build : read.take == JsonTake::filter ? Mode::filter : Mode::skip;
                if (s.stream) {
                    scratch_ = Json();
                    if (s.mode != Mode::skip) s.target = &scratch_;
                } else if (read.take == JsonTake::name_only && !l.array) {
                    (*f.container)[l.last_key] = nullptr;
                    hold(1, s.region);
                } else if (s.mode != Mode::skip) {
                    s.target = place(f, l);
                }
            }
        }
        if (s.target) hold(1, s.region);
        return s;
    }

    // A new member of a built container.
    static Json* place(Frame& f, const JsonLevel& l) {
        if (l.array) {
            f.container->push_back(Json());
            return &f.container->back();
        }
        return &(*f.container)[l.last_key];
    }

    bool scalar(Json&& v) {
        const std::size_t held = held_;
        const Start s = begin();
        if (s.target) *s.target = std::move(v);
        if (s.stream) hand_over(levels_[depth_ - 1].count - 1, held);
        return true;
    }

    bool open(bool array) {
        const std::size_t held = held_;
        const Start s = begin();
        if (depth_ + 1 > max_json_depth) source_.fail(path(depth_).pointer(), "nested more than " + std::to_string(max_json_depth) + " levels deep");
        if (s.target) *s.target = Json(array ? Json::value_t::array : Json::value_t::object);
        if (frames_.size() <= depth_) {
            frames_.emplace_back();
            levels_.emplace_back();
        }
        Frame& f = frames_[depth_];
        JsonLevel& l = levels_[depth_];
        ++depth_;
        l.array = array;
        l.count = 0;
        l.last_key.clear();
        f.mode = s.mode;
        f.container = s.target;
        f.keys.clear();
        f.stream = s.stream;
        f.region = s.region;
        f.held_before = held;
        if (s.stream) streaming_ = true;
        return true;
    }

    bool close() {
        Frame& f = frames_[--depth_];
        held_ -= f.keys.size();
        if (f.stream) {
            streaming_ = false;
            hand_over(levels_[depth_ - 1].count - 1, f.held_before);
        }
        return true;
    }

    // A streamed element is complete: hand it over, then drop it and what it held.
    void hand_over(std::size_t index, std::size_t held_before) {
        if (plan_.element) plan_.element(index, scratch_);
        scratch_ = Json();
        held_ = held_before;
    }

    void hold(std::size_t n, std::size_t region) {
        held_ += n;
        if (held_ > max_json_values)
            source_.fail(path(region).pointer(), "more than " + std::to_string(max_json_values) +
                                                      " JSON values to hold at once (keys counted); a JSON input may hold at most " +
                                                      std::to_string(max_json_values));
    }

    Json& root_;
    const JsonSource& source_;
    const JsonPlan<Json>& plan_;
    std::vector<Frame> frames_;      // frames_[0 .. depth_) are open; the rest kept for their storage
    std::vector<JsonLevel> levels_;  // beside frames_, so that a JsonPath can walk them
    std::size_t depth_ = 0;
    Json scratch_;  // the streamed element being read
    bool streaming_ = false;
    std::size_t held_ = 0;
};

template <class Json>
Json parse_strict(const std::string& text, const JsonSource& source, const JsonPlan<Json>& plan) {
    Json result;
    StrictSax<Json> sax(result, source, plan);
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
    if (std::find(used_.begin(), used_.end(), key) == used_.end()) used_.push_back(key);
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
        if (std::find(used_.begin(), used_.end(), it.key()) == used_.end()) source_.fail(where(it.key()), "unknown field for " + what);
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
template nlohmann::json parse_strict(const std::string&, const JsonSource&, const JsonPlan<nlohmann::json>&);
template nlohmann::ordered_json parse_strict(const std::string&, const JsonSource&, const JsonPlan<nlohmann::ordered_json>&);
template class Fields<nlohmann::json>;
template class Fields<nlohmann::ordered_json>;

}  // namespace shprobe::detail
