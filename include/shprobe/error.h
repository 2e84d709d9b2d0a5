// shprobe — the one error type of the library, and the process exit-code contract.
//
// The library never exits the process: it throws shprobe::Error, which carries the class of failure
// (mapped one-to-one onto the documented exit codes) and a one-line message that names the subject
// (file, texel, flag, JSON pointer) and the limit that was broken. Callers add context on the way up
// with Error::with_context; main() catches once and prints "shprobe: <message>".
#pragma once

#include <stdexcept>
#include <string>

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

// Quotes a path for messages: "sky.hdr" (JSON-style escaping of quotes and control characters).
std::string quote(const std::string& path);

// The shortest text that reads back to v (1e-09, not 1.0000000000000001e-09), for messages that echo
// a number the user gave.
std::string shortest(double v);

}  // namespace shprobe
