// shprobe — writing outputs so that a failure never leaves a partial file or destroys the previous one.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace shprobe {

// Writes `content` to `path` atomically: a temporary file beside the target (same directory, so the
// rename stays on one file system), flushed and fsync'ed, then renamed over the target. "-" writes to
// stdout; an existing device or FIFO (/dev/null, a named pipe) is written through, never replaced.
// Throws Error(output_failed) naming the path; the temporary file is removed on failure.
//
// The temporary is named ".NAME.tmp-PID-XXXXXXXX" (PID the writer's process id). A process killed
// while writing (SIGKILL, a power cut) cannot remove its own; so after a successful write, temporaries
// of the same target left by processes that no longer exist (kill(PID, 0) fails with ESRCH) and last
// written more than stale_temporary_seconds ago are removed. The age guard keeps a writer in another
// PID namespace or on another host sharing the directory safe: nothing holds a temporary that long.
void write_file_atomically(const std::string& path, const std::string& content);

// Writes several files (path, content) as far as possible as one: every temporary is written and
// synced before the first rename, so a failure to write any of them (a full disk, a directory in the
// way, no permission) leaves every target as it was. The renames that follow are not atomic as a
// group: a crash between two of them leaves the earlier targets new and the later ones old.
void write_files_atomically(const std::vector<std::pair<std::string, std::string>>& files);

inline constexpr int stale_temporary_seconds = 600;

}  // namespace shprobe
