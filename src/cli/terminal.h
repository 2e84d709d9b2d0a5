// shprobe's terminal: one-line messages on stderr from any thread, the progress line, and the
// signals that stop a run. Nothing here decides anything about a bake.
#pragma once

#include <string>

#include <csignal>

namespace shprobe::cli {

// "shprobe: <line>" on stderr, serialised across threads; the line passes through outside_text
// (error.h), so that whatever a message carries it stays one line a terminal prints as it is.
void message(const std::string& line);

// The width help is wrapped to: standard output's terminal's columns, 80 when it is not a terminal
// (or says less than 40).
int help_columns();

// stderr as a run uses it: messages, and one line of progress that is redrawn in place — only when
// stderr is a terminal and progress is wanted. A message clears the progress line first.
class Terminal {
public:
    explicit Terminal(bool progress);
    ~Terminal();
    Terminal(const Terminal&) = delete;
    Terminal& operator=(const Terminal&) = delete;

    void say(const std::string& line);
    void write(const std::string& text);  // text as it is (a comparison's table)
    void progress(const std::string& text);
    void clear_progress();
    bool shows_progress() const { return progress_; }

private:
    void clear_locked();
    bool progress_;
    bool shown_ = false;
    std::string last_;
};

// SIGINT and SIGTERM stop a run cleanly while an instance lives: the first one is noted (received()),
// every bake in progress stops before its next band and writes nothing, no new map starts; the run
// then exits 128 + the signal's number. A second signal stops at once.
class StopSignals {
public:
    StopSignals();
    ~StopSignals();
    StopSignals(const StopSignals&) = delete;
    StopSignals& operator=(const StopSignals&) = delete;
    static int received();  // 0, or the first signal's number

private:
    struct sigaction old_int_ {}, old_term_ {};
};

std::string signal_name(int sig);  // "SIGINT", "SIGTERM"
// h:mm:ss, or m:ss under an hour.
std::string duration_text(double seconds);

}  // namespace shprobe::cli
