#include <shprobe/output.h>

#include <shprobe/error.h>

#include <cctype>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace shprobe {

namespace {

namespace fs = std::filesystem;

bool write_all(int fd, const std::string& content) {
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

void write_through(const std::string& path, const std::string& content) {
    if (path == "-") {
        if (!write_all(STDOUT_FILENO, content)) throw_output_failed("write: standard output: " + std::string(std::strerror(errno)));
        return;
    }
    const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) throw_output_failed("write: " + quote(path) + ": " + std::strerror(errno));
    const bool ok = write_all(fd, content);
    const int saved = errno;
    ::close(fd);
    if (!ok) throw_output_failed("write: " + quote(path) + ": " + std::strerror(saved));
}

// The process id in a temporary's name ".NAME.tmp-PID-XXXXXXXX" of the target NAME, or 0 when `entry`
// is not such a name.
pid_t temporary_owner(const std::string& entry, const std::string& name) {
    std::string prefix(".");
    prefix.append(name).append(".tmp-");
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

// Removes temporaries of `target` left by dead processes (see output.h). Best effort: errors are ignored.
void remove_stale_temporaries(const fs::path& dir, const std::string& name) {
    std::error_code ec;
    const auto now = std::chrono::system_clock::now();
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string entry = it->path().filename().string();
        const pid_t pid = temporary_owner(entry, name);
        if (pid == 0 || pid == ::getpid()) continue;
        if (::kill(pid, 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to judge (EPERM)
        struct stat st {};
        if (::lstat(it->path().c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
        const auto written = std::chrono::system_clock::from_time_t(st.st_mtime);
        if (now - written < std::chrono::seconds(stale_temporary_seconds)) continue;
        ::unlink(it->path().c_str());
    }
}

// A target checked and its content in a synced temporary beside it (or, for stdout, a device or a
// FIFO, nothing yet: those are written through when committed).
struct Staged {
    std::string path;
    std::string temporary;  // empty: written through
};

void discard(const Staged& s) {
    if (!s.temporary.empty()) ::unlink(s.temporary.c_str());
}

Staged stage(const std::string& path, const std::string& content) {
    if (path == "-") return {path, ""};
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (fs::is_directory(st)) throw_output_failed("write: " + quote(path) + ": is a directory");
    // A device or a FIFO (/dev/null, /dev/stdout, a named pipe): write through it. Renaming a file over
    // it would replace the device itself.
    if (fs::exists(st) && !fs::is_regular_file(st)) return {path, ""};
    const fs::path target(path);
    const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    std::random_device rd;
    std::string tmp;
    int fd = -1;
    for (int attempt = 0; attempt < 16 && fd < 0; ++attempt) {
        char suffix[48];
        std::snprintf(suffix, sizeof suffix, ".tmp-%ld-%08x", static_cast<long>(::getpid()), static_cast<unsigned>(rd()));
        std::string name(".");
        name.append(target.filename().string()).append(suffix);
        tmp = (dir / name).string();
        fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd < 0 && errno != EEXIST) break;
    }
    if (fd < 0) throw_output_failed("write: " + quote(path) + ": cannot create a file in " + quote(dir.string()) + ": " + std::strerror(errno));
    const bool ok = write_all(fd, content) && ::fsync(fd) == 0;
    const int saved = errno;
    if (::close(fd) != 0 || !ok) {
        const int e = ok ? errno : saved;
        ::unlink(tmp.c_str());
        throw_output_failed("write: " + quote(path) + ": " + std::strerror(e));
    }
    return {path, tmp};
}

void commit(const Staged& s, const std::string& content) {
    if (s.temporary.empty()) return write_through(s.path, content);
    if (::rename(s.temporary.c_str(), s.path.c_str()) != 0) {
        const int e = errno;
        ::unlink(s.temporary.c_str());
        throw_output_failed("write: " + quote(s.path) + ": " + std::strerror(e));
    }
    const fs::path target(s.path);
    remove_stale_temporaries(target.has_parent_path() ? target.parent_path() : fs::path("."), target.filename().string());
}

}  // namespace

void write_files_atomically(const std::vector<std::pair<std::string, std::string>>& files) {
    std::vector<Staged> staged;
    staged.reserve(files.size());
    try {
        for (const auto& [path, content] : files) staged.push_back(stage(path, content));
    } catch (...) {
        for (const Staged& s : staged) discard(s);
        throw;
    }
    for (std::size_t i = 0; i < staged.size(); ++i) {
        try {
            commit(staged[i], files[i].second);
        } catch (...) {
            for (std::size_t j = i + 1; j < staged.size(); ++j) discard(staged[j]);
            throw;
        }
    }
}

void write_file_atomically(const std::string& path, const std::string& content) { write_files_atomically({{path, content}}); }

}  // namespace shprobe
