// shprobe — the one error type of the library, and the process exit-code contract.
//
// The library never exits the process: it throws shprobe::Error, which carries the class of failure
// (mapped one-to-one onto the documented exit codes) and a one-line message that names the subject
// (file, texel, flag, JSON pointer) and the limit that was broken. Callers add context on the way up
// with Error::with_context; main() catches once and prints "shprobe: <message>".
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace shprobe {

// The exit status contract, documented in man/shprobe.1 (EXIT STATUS) and pinned by tests.
enum class ExitCode : int {
    success = 0,
    internal = 1,          // a bug or an unexpected system failure (out of memory, ...)
    usage = 2,             // bad flags or arguments: nothing was read
    bad_input = 3,         // an input file is missing, unreadable, malformed or out of contract
    output_failed = 4,     // an output could not be written (the previous output is left intact)
    comparison_failed = 5, // `compare` / `--check`: the results differ
    interrupted = 130,     // stopped by SIGINT (the CLI exits 128 + the signal's number: 130, or 143 for SIGTERM)
};

class Error : public std::runtime_error {
public:
    Error(ExitCode code, std::string message);

    ExitCode code() const noexcept { return code_; }

    // Returns a copy whose message is "<context>: <message>".
    Error with_context(const std::string& context) const;

private:
    ExitCode code_;
};

[[noreturn]] void throw_usage(const std::string& message);
[[noreturn]] void throw_bad_input(const std::string& message);
[[noreturn]] void throw_output_failed(const std::string& message);

// Text from outside shprobe — a path, a name read from a file, a library's message — reaches a
// terminal through one of the two functions below, which share one escaping rule: well-formed UTF-8
// (RFC 3629) is kept as it is, except the characters that could break or rewrite the line: the C0
// controls and DEL (written \x1b, \x0a, ...), the C1 controls U+0080-U+009F (a terminal takes
// U+009B as ESC [), the line and paragraph separators U+2028 and U+2029, the bidirectional
// embeddings, overrides, isolates and marks (U+061C, U+200E, U+200F, U+202A-U+202E, U+2066-U+2069)
// and the byte-order mark U+FEFF, written \u009b, \u202e, ...; every byte that is not part of
// well-formed UTF-8 is written \xff. The result is one line of valid UTF-8 whatever the input.

// Quotes a path or a name for a message: "sky.hdr", with '"' and '\\' escaped by a backslash too.
std::string quote(std::string_view text);

// A name or text from outside, unquoted ("has 2 channels (R, G)"): the rule above, '"' and '\\'
// left as they are. Applying it to its own output, or to a message made with quote(), changes nothing.
std::string outside_text(std::string_view text);

// A library's message text (an exception's what(), OpenImageIO's geterror()), which may span lines:
// trailing line breaks and spaces dropped, the lines joined by "; ", then outside_text.
std::string library_message(std::string_view text);

// The shortest text that reads back to v (1e-09, not 1.0000000000000001e-09), for messages that echo
// a number the user gave.
std::string shortest(double v);

}  // namespace shprobe
