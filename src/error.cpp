#include <shprobe/error.h>

#include <charconv>
#include <cstdio>

namespace shprobe {

Error::Error(ExitCode code, std::string message) : std::runtime_error(std::move(message)), code_(code) {}

Error Error::with_context(const std::string& context) const { return Error(code_, context + ": " + what()); }

void throw_usage(const std::string& message) { throw Error(ExitCode::usage, message); }
void throw_bad_input(const std::string& message) { throw Error(ExitCode::bad_input, message); }
void throw_output_failed(const std::string& message) { throw Error(ExitCode::output_failed, message); }

namespace {

// The length of the well-formed UTF-8 sequence at text[i], or 0 (RFC 3629: no overlong forms, no
// surrogates, nothing above U+10FFFF); `code` receives its code point.
std::size_t utf8_sequence(std::string_view text, std::size_t i, char32_t& code) {
    const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(text[k]); };
    const unsigned char c = byte(i);
    if (c < 0x80) {
        code = c;
        return 1;
    }
    std::size_t n = 0;
    unsigned char lo = 0x80, hi = 0xbf;  // the range of the second byte
    if (c >= 0xc2 && c <= 0xdf) {
        n = 2;
        code = c & 0x1fu;
    } else if (c >= 0xe0 && c <= 0xef) {
        n = 3;
        code = c & 0x0fu;
        if (c == 0xe0) lo = 0xa0;
        if (c == 0xed) hi = 0x9f;
    } else if (c >= 0xf0 && c <= 0xf4) {
        n = 4;
        code = c & 0x07u;
        if (c == 0xf0) lo = 0x90;
        if (c == 0xf4) hi = 0x8f;
    } else {
        return 0;
    }
    if (i + n > text.size() || byte(i + 1) < lo || byte(i + 1) > hi) return 0;
    for (std::size_t k = 1; k < n; ++k) {
        if (byte(i + k) < 0x80 || byte(i + k) > 0xbf) return 0;
        code = (code << 6) | (byte(i + k) & 0x3fu);
    }
    return n;
}

// The characters a terminal may take as a command, a new line or a change of direction (error.h).
bool escaped_code_point(char32_t c) {
    return c < 0x20 || (c >= 0x7f && c <= 0x9f) || c == 0x061c || c == 0x200e || c == 0x200f || (c >= 0x2028 && c <= 0x202e) ||
           (c >= 0x2066 && c <= 0x2069) || c == 0xfeff;
}

void append_escaped(std::string_view text, bool quoting, std::string& out) {
    char buf[16];
    for (std::size_t i = 0; i < text.size();) {
        char32_t code = 0;
        const std::size_t n = utf8_sequence(text, i, code);
        const unsigned char c = static_cast<unsigned char>(text[i]);
        if (n == 0 || c < 0x20 || c == 0x7f) {
            std::snprintf(buf, sizeof buf, "\\x%02x", c);
            out += buf;
            ++i;
        } else if (quoting && (c == '"' || c == '\\')) {
            out += '\\';
            out += static_cast<char>(c);
            ++i;
        } else if (escaped_code_point(code)) {
            std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(code));
            out += buf;
            i += n;
        } else {
            out.append(text, i, n);
            i += n;
        }
    }
}

}  // namespace

std::string quote(std::string_view text) {
    std::string out = "\"";
    append_escaped(text, true, out);
    out += '"';
    return out;
}

std::string outside_text(std::string_view text) {
    std::string out;
    append_escaped(text, false, out);
    return out;
}

std::string library_message(std::string_view text) {
    std::string out;
    while (!text.empty()) {
        // One line: up to "\n" (a "\r" before it belongs to the break; any other "\r" is escaped).
        const std::size_t end = text.find('\n');
        std::string_view line = text.substr(0, end);
        text = end == std::string_view::npos ? std::string_view() : text.substr(end + 1);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        while (!line.empty() && line.back() == ' ') line.remove_suffix(1);
        if (line.empty()) continue;
        if (!out.empty()) out += "; ";
        append_escaped(line, false, out);
    }
    return out;
}

std::string shortest(double v) {
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

}  // namespace shprobe
