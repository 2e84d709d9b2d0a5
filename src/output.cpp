#include <shprobe/output.h>

#include <shprobe/error.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>

#include <fcntl.h>
#include <unistd.h>

namespace shprobe {

namespace {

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

}  // namespace

void write_file_atomically(const std::string& path, const std::string& content) {
    if (path == "-") {
        if (!write_all(STDOUT_FILENO, content)) throw_output_failed("write: standard output: " + std::string(std::strerror(errno)));
        return;
    }
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (fs::is_directory(st)) throw_output_failed("write: " + quote(path) + ": is a directory");
    if (fs::exists(st) && !fs::is_regular_file(st)) {
        // A device or a FIFO (/dev/null, /dev/stdout, a named pipe): write through it. Renaming a
        // file over it would replace the device itself.
        const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
        if (fd < 0) throw_output_failed("write: " + quote(path) + ": " + std::strerror(errno));
        const bool ok = write_all(fd, content);
        const int saved = errno;
        ::close(fd);
        if (!ok) throw_output_failed("write: " + quote(path) + ": " + std::strerror(saved));
        return;
    }
    const fs::path target(path);
    const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    std::random_device rd;
    std::string tmp;
    int fd = -1;
    for (int attempt = 0; attempt < 16 && fd < 0; ++attempt) {
        char suffix[32];
        std::snprintf(suffix, sizeof suffix, ".tmp-%08x", static_cast<unsigned>(rd()));
        tmp = (dir / ("." + target.filename().string() + suffix)).string();
        fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd < 0 && errno != EEXIST) break;
    }
    if (fd < 0) throw_output_failed("write: " + quote(path) + ": cannot create a file in " + quote(dir.string()) + ": " + std::strerror(errno));
    const bool ok = write_all(fd, content) && ::fsync(fd) == 0;
    const int saved = errno;
    if (::close(fd) != 0 || !ok) {
        ::unlink(tmp.c_str());
        throw_output_failed("write: " + quote(path) + ": " + std::strerror(ok ? errno : saved));
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        const int e = errno;
        ::unlink(tmp.c_str());
        throw_output_failed("write: " + quote(path) + ": " + std::strerror(e));
    }
}

}  // namespace shprobe
