#include "terminal.h"

#include <shprobe/error.h>
#include <shprobe/image_source.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <mutex>

#include <sys/ioctl.h>
#include <unistd.h>

namespace shprobe::cli {

namespace {

std::mutex& stderr_mutex = console_mutex();

std::atomic<int> stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs a lock-free atomic");

extern "C" void on_stop_signal(int sig) {
    if (stop_signal.exchange(sig) != 0) {
        std::signal(sig, SIG_DFL);
        std::raise(sig);
    }
}

}  // namespace

void message(const std::string& line) {
    std::lock_guard lock(stderr_mutex);
    std::cerr << "shprobe: " << outside_text(line) << "\n";
}

int help_columns() {
    struct winsize size {};
    if (::isatty(STDOUT_FILENO) && ::ioctl(STDOUT_FILENO, TIOCGWINSZ, &size) == 0 && size.ws_col >= 40) return size.ws_col;
    return 80;
}

Terminal::Terminal(bool progress) : progress_(progress && ::isatty(STDERR_FILENO)) {}

Terminal::~Terminal() { clear_progress(); }

void Terminal::say(const std::string& line) {
    std::lock_guard lock(stderr_mutex);
    clear_locked();
    std::cerr << "shprobe: " << outside_text(line) << "\n";
}

void Terminal::write(const std::string& text) {
    std::lock_guard lock(stderr_mutex);
    clear_locked();
    std::cerr << text;
}

void Terminal::progress(const std::string& text) {
    if (!progress_) return;
    std::lock_guard lock(stderr_mutex);
    if (text == last_) return;
    last_ = text;
    std::fprintf(stderr, "\rshprobe: %s\033[K", text.c_str());
    std::fflush(stderr);
    shown_ = true;
}

void Terminal::clear_progress() {
    if (!progress_) return;
    std::lock_guard lock(stderr_mutex);
    clear_locked();
}

void Terminal::clear_locked() {
    if (shown_) std::fprintf(stderr, "\r\033[K");
    shown_ = false;
    last_.clear();
}

StopSignals::StopSignals() {
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
}

StopSignals::~StopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
}

int StopSignals::received() { return stop_signal.load(); }

std::string signal_name(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "signal " + std::to_string(sig); }

std::string duration_text(double seconds) {
    const long s = std::lround(seconds);
    char buf[32];
    if (s >= 3600)
        std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
    else
        std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
    return buf;
}

}  // namespace shprobe::cli
