// shprobe — writing outputs so that a failure never leaves a partial file or destroys the previous one,
// and the plan that checks a run's outputs against its inputs before anything is read.
#pragma once

#include <shprobe/options.h>

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace shprobe {

// ---------------------------------------------------------------------------------------------
// Identities and the output plan

// What a path refers to, symbolic links followed: the (device, inode) of the file when it exists;
// otherwise those of its deepest existing ancestor directory and the rest of the path below it,
// lexically normal ("sub//x.json" and "sub/./x.json" are one file). Two paths name one file exactly
// when their identities are equal.
struct FileIdentity {
    std::uint64_t device = 0, inode = 0;
    std::string rest;  // "" when the file exists
    bool character_device = false;  // /dev/null, /dev/stdout: may be written by several outputs
    bool operator==(const FileIdentity& o) const { return device == o.device && inode == o.inode && rest == o.rest; }
};
FileIdentity file_identity(const std::string& path);

// Every file a run reads and writes, checked before anything is read: no output is an input, no two
// outputs are one file (character devices aside), and with a root (--output-dir) every output lies
// inside it, symbolic links followed. check() throws Error(usage) with one line naming both paths.
class OutputPlan {
public:
    // `what` names the input in messages: "the input map", "the lights file", "the manifest", …
    void read(const std::string& path, const std::string& what);
    // `inside_root` false: an output the root does not constrain (a depfile beside the build's files).
    void write(const std::string& path, Option option, bool inside_root = true);
    void within(const std::string& root);
    void check() const;

private:
    struct Entry {
        std::string path, what;
        Option option = Option::output;
        bool inside_root = true;
    };
    std::vector<Entry> reads_, writes_;
    std::string root_;
};

// ---------------------------------------------------------------------------------------------
// Atomic writes

// Asked while a write waits for a reader or for room (a FIFO, a full pipe): true gives up with
// Error(interrupted) — the way out of a write that would otherwise block for ever.
using CancelCheck = std::function<bool()>;

// What a file holds: bytes in memory, or a function that hands them over a piece at a time as it
// makes them (a result of a million lights, some 270 MiB, is never held whole). The function may be
// called more than once and must give the same bytes each time.
class FileContent {
public:
    using Sink = std::function<void(std::string_view piece)>;
    // From a std::string only (not from a C string), so that a braced list of strings still names the
    // std::string overload of write_files_atomically.
    template <class S, std::enable_if_t<std::is_same_v<std::decay_t<S>, std::string>, int> = 0>
    FileContent(S&& bytes) : bytes_(std::forward<S>(bytes)) {}
    explicit FileContent(std::function<void(const Sink&)> write) : write_(std::move(write)) {}
    void write(const Sink& sink) const {
        if (write_)
            write_(sink);
        else
            sink(bytes_);
    }

private:
    std::string bytes_;
    std::function<void(const Sink&)> write_;
};

// Writes several files (path, content) as one: either every target is replaced, or none is.
//
//   1. Each content is written to a temporary beside its target (same directory, so the rename stays
//      on one file system), flushed and fsync'ed. A failure (a full disk, a directory in the way, no
//      permission) removes the temporaries and leaves every target as it was.
//   2. A journal, ".shprobe-commit-PID-XXXXXXXX" in the first target's directory, lists every
//      temporary and its target; it is fsync'ed with its directory.
//   3. Each temporary is renamed over its target, then the journal is removed.
// A crash (SIGKILL, a power cut) before the journal is complete leaves every target as it was (and
// temporaries, see below); after it, some targets new and the rest old — and the journal. The next
// write to any of those targets first finishes such a journal of a process that no longer exists:
// it renames the temporaries still there over targets not written since the journal was, so every
// target of the crashed write ends up new; then it removes the journal.
//
// "-" writes to stdout; an existing device or FIFO (/dev/null, a named pipe) is written through, never
// replaced: after the temporaries are written and before the journal, so a stream that fails leaves
// every file target as it was (what a reader of a FIFO or a pipe has read cannot be taken back). A FIFO
// with no reader, or a pipe nobody empties, is waited for with `cancelled` asked every 50 ms, and a
// cancelled wait is Error(interrupted) with no target changed. Throws Error(output_failed) naming the
// path.
//
// Temporaries are named ".NAME.tmp-PID-XXXXXXXX" (PID the writer's process id), or, for a name too
// long for that, ".HASH.tmp-PID-XXXXXXXX" with HASH 16 hex digits of the name's SHA-256: any name a
// file system takes fits. After a successful write, temporaries of the same target left by processes
// that no longer exist (kill(PID, 0) fails with ESRCH) and last written more than
// stale_temporary_seconds ago are removed. The age guard keeps a writer in another PID namespace or on
// another host sharing the directory safe: nothing holds a temporary that long.
void write_files_atomically(const std::vector<std::pair<std::string, std::string>>& files, const CancelCheck& cancelled = nullptr);
void write_files_atomically(const std::vector<std::pair<std::string, FileContent>>& files, const CancelCheck& cancelled = nullptr);
void write_file_atomically(const std::string& path, const std::string& content, const CancelCheck& cancelled = nullptr);

// Throws Error(output_failed), as a write would, when no file can be created beside `path` (its
// directory missing or not writable); creates nothing that stays.
void check_writable(const std::string& path);

inline constexpr int stale_temporary_seconds = 600;

}  // namespace shprobe
