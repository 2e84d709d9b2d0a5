// shprobe — writing outputs so that a failure never leaves a partial file or destroys the previous one.
#pragma once

#include <string>

namespace shprobe {

// Writes `content` to `path` atomically: a temporary file beside the target (same directory, so the
// rename stays on one file system), flushed and fsync'ed, then renamed over the target. "-" writes to
// stdout; an existing device or FIFO (/dev/null, a named pipe) is written through, never replaced. Throws Error(output_failed) naming the path; the temporary file is removed on failure.
void write_file_atomically(const std::string& path, const std::string& content);

}  // namespace shprobe
