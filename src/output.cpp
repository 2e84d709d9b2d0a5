#include <shprobe/output.h>

#include <shprobe/error.h>
#include <shprobe/sha256.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <climits>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string_view>
#include <thread>

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

namespace shprobe {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Identities and the plan

FileIdentity file_identity(const std::string& path) {
    FileIdentity id;
    fs::path p = fs::path(path).lexically_normal();
    if (p.empty()) p = ".";
    fs::path rest;
    for (;;) {
        struct stat st {};
        if (::stat(p.empty() ? "." : p.c_str(), &st) == 0) {
            id.device = static_cast<std::uint64_t>(st.st_dev);
            id.inode = static_cast<std::uint64_t>(st.st_ino);
            id.rest = rest.lexically_normal().string();
            id.character_device = rest.empty() && S_ISCHR(st.st_mode);
            return id;
        }
        if (!p.has_relative_path() || p == p.root_path()) break;
        rest = p.filename() / rest;
        p = p.parent_path();
        if (p.empty()) p = ".";
    }
    id.rest = fs::path(path).lexically_normal().string();  // nothing of it exists (a missing root): its text
    return id;
}

void OutputPlan::read(const std::string& path, const std::string& what) { reads_.push_back({path, what, Option::map, false}); }
void OutputPlan::write(const std::string& path, Option option, bool inside_root) { writes_.push_back({path, "", option, inside_root}); }
void OutputPlan::within(const std::string& root) { root_ = root; }

void OutputPlan::check() const {
    std::vector<FileIdentity> read_ids, write_ids;
    for (const Entry& r : reads_) read_ids.push_back(file_identity(r.path));
    for (const Entry& w : writes_) write_ids.push_back(file_identity(w.path));
    for (std::size_t i = 0; i < writes_.size(); ++i) {
        const Entry& w = writes_[i];
        const std::string option = flag(w.option);
        for (std::size_t j = 0; j < reads_.size(); ++j)
            if (write_ids[i] == read_ids[j] && !write_ids[i].character_device)
                throw_usage(option + ": " + quote(w.path) + " is " + reads_[j].what + " " + quote(reads_[j].path) + "; refusing to overwrite it");
        for (std::size_t j = 0; j < i; ++j)
            if (write_ids[i] == write_ids[j] && !write_ids[i].character_device)
                throw_usage(option + ": " + quote(w.path) + " is also written by " + flag(writes_[j].option) + " " + quote(writes_[j].path));
    }
    if (root_.empty()) return;
    std::error_code ec;
    const fs::path root = fs::weakly_canonical(root_, ec);
    for (const Entry& w : writes_) {
        if (!w.inside_root) continue;
        const fs::path p = fs::weakly_canonical(w.path, ec);
        const auto [r, q] = std::mismatch(root.begin(), root.end(), p.begin(), p.end());
        if (ec || r != root.end())
            throw_usage(std::string(flag(w.option)) + ": " + quote(w.path) + " lies outside " + flag(Option::output_dir) + " " + quote(root_) +
                        " (it resolves to " + quote(p.string()) + ")");
    }
}

// ---------------------------------------------------------------------------------------------
// Atomic writes

namespace {

constexpr int journal_guard_seconds = 60;  // a complete journal this old has no live writer

bool write_all(int fd, std::string_view content) {
    const char* p = content.data();
    std::size_t left = content.size();
    while (left > 0) {
        const ssize_t n = ::write(fd, p, left);
        if (n < 0) {
            if (errno == EINTR) continue;
            return false;
        }
        p += n;
        left -= static_cast<std::size_t>(n);
    }
    return true;
}

// Every piece of the content, until one fails (errno tells why).
bool write_all(int fd, const FileContent& content) {
    bool ok = true;
    content.write([&](std::string_view piece) { ok = ok && write_all(fd, piece); });
    return ok;
}

[[noreturn]] void fail_write(const std::string& path, int error) {
    throw_output_failed("write: " + (path == "-" ? std::string("standard output") : quote(path)) + ": " + std::strerror(error));
}

void check_cancel(const CancelCheck& cancelled, const std::string& path) {
    if (cancelled && cancelled())
        throw Error(ExitCode::interrupted, "write: " + (path == "-" ? std::string("standard output") : quote(path)) + ": interrupted");
}

// Writes to a stream (stdout, a FIFO, a device) in pieces no larger than PIPE_BUF, each when poll()
// says there is room, so that a reader that stops reading leaves the write waiting in poll, where
// `cancelled` is asked every 50 ms.
void write_stream(int fd, const std::string& path, std::string_view content, const CancelCheck& cancelled) {
    const char* p = content.data();
    std::size_t left = content.size();
    while (left > 0) {
        pollfd pfd{fd, POLLOUT, 0};
        const int ready = ::poll(&pfd, 1, 50);
        if (ready < 0 && errno != EINTR) fail_write(path, errno);
        if (ready <= 0) {
            check_cancel(cancelled, path);
            continue;
        }
        if ((pfd.revents & (POLLERR | POLLHUP)) && !(pfd.revents & POLLOUT)) fail_write(path, EPIPE);
        const ssize_t n = ::write(fd, p, std::min<std::size_t>(left, PIPE_BUF));
        if (n < 0) {
            if (errno == EINTR || errno == EAGAIN) continue;
            fail_write(path, errno);
        }
        p += n;
        left -= static_cast<std::size_t>(n);
    }
}

void write_stream(int fd, const std::string& path, const FileContent& content, const CancelCheck& cancelled) {
    content.write([&](std::string_view piece) { write_stream(fd, path, piece, cancelled); });
}

void write_through(const std::string& path, const FileContent& content, const CancelCheck& cancelled) {
    if (path == "-") return write_stream(STDOUT_FILENO, path, content, cancelled);
    // O_NONBLOCK: opening a FIFO without a reader fails with ENXIO at once instead of blocking; it is
    // tried again every 50 ms until a reader comes or the write is cancelled.
    int fd = -1;
    for (;;) {
        fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
        if (fd >= 0) break;
        if (errno == EINTR) continue;
        if (errno != ENXIO) fail_write(path, errno);
        check_cancel(cancelled, path);
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    try {
        write_stream(fd, path, content, cancelled);
    } catch (...) {
        ::close(fd);
        throw;
    }
    if (::close(fd) != 0 && errno != EINTR) fail_write(path, errno);
}

std::string hex16(const std::string& name) {
    Sha256 h;
    h.update(name.data(), name.size());
    return Sha256::hex(h.finish()).substr(0, 16);
}

// The prefixes of a target's temporaries: ".NAME.tmp-" and, for names too long for it, ".HASH.tmp-".
std::pair<std::string, std::string> temporary_prefixes(const std::string& name) {
    std::string long_prefix(".");
    long_prefix.append(name).append(".tmp-");
    std::string short_prefix(".");
    short_prefix.append(hex16(name)).append(".tmp-");
    return {long_prefix, short_prefix};
}

// The process id in a temporary's name "PREFIXPID-XXXXXXXX", or 0 when `entry` is not such a name.
pid_t temporary_owner(const std::string& entry, const std::string& prefix) {
    if (entry.size() <= prefix.size() + 9 || entry.compare(0, prefix.size(), prefix) != 0) return 0;
    const std::string rest = entry.substr(prefix.size());  // PID-XXXXXXXX
    const std::size_t dash = rest.find('-');
    if (dash == 0 || dash == std::string::npos || dash > 9 || rest.size() != dash + 9) return 0;
    long long pid = 0;
    for (std::size_t i = 0; i < dash; ++i) {
        if (rest[i] < '0' || rest[i] > '9') return 0;
        pid = pid * 10 + (rest[i] - '0');
    }
    for (std::size_t i = dash + 1; i < rest.size(); ++i)
        if (!std::isxdigit(static_cast<unsigned char>(rest[i]))) return 0;
    return pid > 0 && pid <= 0x3fffffff ? static_cast<pid_t>(pid) : 0;
}

bool process_gone(pid_t pid) { return pid != ::getpid() && ::kill(pid, 0) != 0 && errno == ESRCH; }

std::chrono::system_clock::time_point modified(const struct stat& st) {
    return std::chrono::system_clock::from_time_t(st.st_mtim.tv_sec) + std::chrono::nanoseconds(st.st_mtim.tv_nsec);
}

const std::string journal_prefix = ".shprobe-commit-";
const std::string journal_end = "end";

// A journal's lines: "shprobe commit 1", then "TEMPORARY\tTARGET" (absolute, tabs and line breaks
// escaped), then "end" when complete.
std::string escape_journal(const std::string& path) {
    std::string out;
    for (char c : path) {
        if (c == '\\') out += "\\\\";
        else if (c == '\t') out += "\\t";
        else if (c == '\n') out += "\\n";
        else out += c;
    }
    return out;
}

std::string unescape_journal(const std::string& s) {
    std::string out;
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (s[i] != '\\' || i + 1 == s.size()) {
            out += s[i];
            continue;
        }
        const char c = s[++i];
        out += c == 't' ? '\t' : c == 'n' ? '\n' : c;
    }
    return out;
}

// Finishes a complete journal of a process that no longer exists (see output.h) and removes it; an
// incomplete one (the process died before any rename) is only removed, once stale.
void finish_journal(const fs::path& journal, const struct stat& journal_stat, const std::chrono::system_clock::time_point now) {
    std::ifstream in(journal);
    std::string line;
    std::vector<std::pair<std::string, std::string>> entries;
    bool complete = false;
    if (!std::getline(in, line) || line != "shprobe commit 1") return;
    while (std::getline(in, line)) {
        if (line == journal_end) {
            complete = true;
            break;
        }
        const std::size_t tab = line.find('\t');
        if (tab == std::string::npos) return;
        entries.emplace_back(unescape_journal(line.substr(0, tab)), unescape_journal(line.substr(tab + 1)));
    }
    if (!complete) {
        if (now - modified(journal_stat) >= std::chrono::seconds(stale_temporary_seconds)) ::unlink(journal.c_str());
        return;
    }
    if (now - modified(journal_stat) < std::chrono::seconds(journal_guard_seconds)) return;
    for (const auto& [temporary, target] : entries) {
        struct stat t {};
        if (::lstat(temporary.c_str(), &t) != 0 || !S_ISREG(t.st_mode)) continue;  // renamed already
        struct stat g {};
        // A target written after the journal holds something newer than the crashed write's.
        if (::stat(target.c_str(), &g) == 0 && modified(g) > modified(journal_stat)) {
            ::unlink(temporary.c_str());
            continue;
        }
        ::rename(temporary.c_str(), target.c_str());
    }
    ::unlink(journal.c_str());
}

// What a scan of a directory found: the stale temporaries (of processes that no longer exist, and
// stale_temporary_seconds old), by entry name. Journals found are finished during the scan.
struct DirectoryScan {
    std::chrono::steady_clock::time_point at;
    std::vector<std::string> stale;
};

// A directory is scanned at most once a second (a batch of many maps into one directory would
// otherwise read the whole directory once per map, a cost quadratic in the batch); what a scan found
// stays known until the next one.
constexpr auto rescan_interval = std::chrono::seconds(1);
std::mutex scans_mutex;
std::map<std::string, DirectoryScan> scans;

DirectoryScan& scan_directory(const fs::path& dir) {
    const std::string key = dir.lexically_normal().string();
    const auto now_steady = std::chrono::steady_clock::now();
    auto found = scans.find(key);
    if (found != scans.end() && now_steady - found->second.at < rescan_interval) return found->second;
    DirectoryScan scan{now_steady, {}};
    std::error_code ec;
    const auto now = std::chrono::system_clock::now();
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string entry = it->path().filename().string();
        const bool journal = entry.compare(0, journal_prefix.size(), journal_prefix) == 0;
        // ".NAME.tmp-PID-XXXXXXXX": the PID is what follows the last ".tmp-".
        const std::size_t tmp = entry.rfind(".tmp-");
        const pid_t pid = journal ? temporary_owner(entry, journal_prefix)
                          : entry.size() > 1 && entry[0] == '.' && tmp != std::string::npos && tmp > 0 ? temporary_owner(entry, entry.substr(0, tmp + 5))
                                                                                                      : 0;
        if (pid == 0 || !process_gone(pid)) continue;
        struct stat st {};
        if (::lstat(it->path().c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
        if (journal)
            finish_journal(it->path(), st, now);
        else if (now - modified(st) >= std::chrono::seconds(stale_temporary_seconds))
            scan.stale.push_back(entry);
    }
    return scans[key] = std::move(scan);
}

// Before a write into `dir`: journals of writers that died between their renames are finished.
void recover_directory(const fs::path& dir) {
    std::lock_guard lock(scans_mutex);
    scan_directory(dir);
}

// After a successful write of `name` in `dir`: its stale temporaries go (see output.h). Best effort.
void remove_stale_temporaries(const fs::path& dir, const std::string& name) {
    std::lock_guard lock(scans_mutex);
    DirectoryScan& scan = scan_directory(dir);
    const auto [long_prefix, short_prefix] = temporary_prefixes(name);
    std::erase_if(scan.stale, [&](const std::string& entry) {
        if (temporary_owner(entry, long_prefix) == 0 && temporary_owner(entry, short_prefix) == 0) return false;
        ::unlink((dir / entry).c_str());
        return true;
    });
}

fs::path directory_of(const std::string& path) {
    const fs::path target(path);
    return target.has_parent_path() ? target.parent_path() : fs::path(".");
}

std::string random_suffix() {
    std::random_device rd;
    char suffix[48];
    std::snprintf(suffix, sizeof suffix, "%ld-%08x", static_cast<long>(::getpid()), static_cast<unsigned>(rd()));
    return suffix;
}

// A file created beside `path` with a fresh name starting `prefix`: its descriptor and name.
std::pair<int, std::string> create_beside(const fs::path& dir, const std::string& prefix, const std::string& path) {
    for (int attempt = 0; attempt < 16; ++attempt) {
        const std::string name = (dir / (prefix + random_suffix())).string();
        const int fd = ::open(name.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd >= 0) return {fd, name};
        if (errno != EEXIST) break;
    }
    throw_output_failed("write: " + quote(path) + ": cannot create a file in " + quote(dir.string()) + ": " + std::strerror(errno));
}

void sync_directory(const fs::path& dir) {
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return;
    ::fsync(fd);
    ::close(fd);
}

// A target checked and its content in a synced temporary beside it (or, for stdout, a device or a
// FIFO, nothing yet: those are written through).
struct Staged {
    std::string path;
    std::string temporary;  // empty: written through
};

void discard(const Staged& s) {
    if (!s.temporary.empty()) ::unlink(s.temporary.c_str());
}

Staged stage(const std::string& path, const FileContent& content) {
    if (path == "-") return {path, ""};
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (fs::is_directory(st)) throw_output_failed("write: " + quote(path) + ": is a directory");
    // A device or a FIFO (/dev/null, /dev/stdout, a named pipe): write through it. Renaming a file over
    // it would replace the device itself.
    if (fs::exists(st) && !fs::is_regular_file(st)) return {path, ""};
    const fs::path dir = directory_of(path);
    const std::string name = fs::path(path).filename().string();
    const auto [long_prefix, short_prefix] = temporary_prefixes(name);
    // The long form, when its name fits what a file system takes (NAME_MAX, 255 on Linux).
    const std::string prefix = long_prefix.size() + 20 <= NAME_MAX ? long_prefix : short_prefix;
    const auto [fd, tmp] = create_beside(dir, prefix, path);
    bool ok = false;
    try {
        ok = write_all(fd, content) && ::fsync(fd) == 0;
    } catch (...) {  // the content failed to be made: no temporary left behind
        ::close(fd);
        ::unlink(tmp.c_str());
        throw;
    }
    const int saved = errno;
    if (::close(fd) != 0 || !ok) {
        const int e = ok ? errno : saved;
        ::unlink(tmp.c_str());
        fail_write(path, e);
    }
    return {path, tmp};
}

std::string absolute(const std::string& path) {
    std::error_code ec;
    const fs::path a = fs::absolute(path, ec);
    return ec ? path : a.lexically_normal().string();
}

}  // namespace

void write_files_atomically(const std::vector<std::pair<std::string, FileContent>>& files, const CancelCheck& cancelled) {
    // Journals left by writers that died between their renames, in the directories written now.
    std::vector<fs::path> dirs;
    for (const auto& [path, content] : files)
        if (path != "-" && std::find(dirs.begin(), dirs.end(), directory_of(path)) == dirs.end()) dirs.push_back(directory_of(path));
    for (const fs::path& d : dirs) recover_directory(d);
    std::vector<Staged> staged;
    staged.reserve(files.size());
    std::string journal;
    try {
        for (const auto& [path, content] : files) {
            check_cancel(cancelled, path);
            staged.push_back(stage(path, content));
        }
        // Streams before any rename: a reader that fails or a cancelled wait leaves every file target
        // as it was.
        for (std::size_t i = 0; i < staged.size(); ++i)
            if (staged[i].temporary.empty()) write_through(staged[i].path, files[i].second, cancelled);
        check_cancel(cancelled, files.empty() ? std::string("-") : files.front().first);
        std::vector<const Staged*> renamed;
        for (const Staged& s : staged)
            if (!s.temporary.empty()) renamed.push_back(&s);
        if (renamed.size() > 1) {
            std::string text = "shprobe commit 1\n";
            for (const Staged* s : renamed) text += escape_journal(absolute(s->temporary)) + "\t" + escape_journal(absolute(s->path)) + "\n";
            text += journal_end + "\n";
            const fs::path dir = directory_of(renamed.front()->path);
            const auto [fd, name] = create_beside(dir, journal_prefix, renamed.front()->path);
            journal = name;
            const bool ok = write_all(fd, std::string_view(text)) && ::fsync(fd) == 0;
            const int saved = errno;
            if (::close(fd) != 0 || !ok) fail_write(journal, ok ? errno : saved);
            sync_directory(dir);
        }
    } catch (...) {
        for (const Staged& s : staged) discard(s);
        if (!journal.empty()) ::unlink(journal.c_str());
        throw;
    }
    // From here the journal finishes what a crash interrupts. A rename failing here (the directory
    // changed under the run) leaves the rest to the next write.
    for (std::size_t i = 0; i < staged.size(); ++i) {
        const Staged& s = staged[i];
        if (s.temporary.empty()) continue;
        if (::rename(s.temporary.c_str(), s.path.c_str()) != 0) {
            const int e = errno;
            if (journal.empty()) ::unlink(s.temporary.c_str());
            fail_write(s.path, e);
        }
    }
    for (const Staged& s : staged)
        if (!s.temporary.empty()) sync_directory(directory_of(s.path));
    if (!journal.empty()) ::unlink(journal.c_str());
    for (const Staged& s : staged)
        if (!s.temporary.empty()) remove_stale_temporaries(directory_of(s.path), fs::path(s.path).filename().string());
}

void check_writable(const std::string& path) {
    if (path == "-") return;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (fs::is_directory(st)) throw_output_failed("write: " + quote(path) + ": is a directory");
    if (fs::exists(st) && !fs::is_regular_file(st)) return;
    const auto [fd, name] = create_beside(directory_of(path), temporary_prefixes(fs::path(path).filename().string()).second, path);
    ::close(fd);
    ::unlink(name.c_str());
}

void write_files_atomically(const std::vector<std::pair<std::string, std::string>>& files, const CancelCheck& cancelled) {
    std::vector<std::pair<std::string, FileContent>> contents;
    contents.reserve(files.size());
    for (const auto& [path, bytes] : files) contents.emplace_back(path, FileContent([&bytes = bytes](const FileContent::Sink& sink) { sink(bytes); }));
    write_files_atomically(contents, cancelled);
}

void write_file_atomically(const std::string& path, const std::string& content, const CancelCheck& cancelled) {
    write_files_atomically(std::vector<std::pair<std::string, std::string>>{{path, content}}, cancelled);
}

}  // namespace shprobe
