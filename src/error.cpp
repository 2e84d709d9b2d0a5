#include <shprobe/error.h>

#include <charconv>
#include <cstdio>

namespace shprobe {

Error::Error(ExitCode code, std::string message) : std::runtime_error(std::move(message)), code_(code) {}

Error Error::with_context(const std::string& context) const { return Error(code_, context + ": " + what()); }

void throw_usage(const std::string& message) { throw Error(ExitCode::usage, message); }
void throw_bad_input(const std::string& message) { throw Error(ExitCode::bad_input, message); }
void throw_output_failed(const std::string& message) { throw Error(ExitCode::output_failed, message); }

std::string quote(const std::string& path) {
    std::string out = "\"";
    for (unsigned char c : path) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += static_cast<char>(c);
        } else if (c < 0x20 || c == 0x7f) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\x%02x", c);
            out += buf;
        } else {
            out += static_cast<char>(c);
        }
    }
    out += '"';
    return out;
}

std::string shortest(double v) {
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

}  // namespace shprobe
