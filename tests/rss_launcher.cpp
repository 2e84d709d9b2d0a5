// rss_launcher PROGRAM ARGS…: runs PROGRAM and reports its own peak resident set.
//
// A child's ru_maxrss counts the address space it was forked with, so a program started straight from
// the test process (tens of MiB, with OpenImageIO loaded) reports at least that much, whatever it does
// itself. Started from this small process instead, the figure is PROGRAM's. The last line on stderr is
// "rss_launcher: peak_rss_kib=N"; the exit status is PROGRAM's (128 + signal when it was killed).
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: rss_launcher PROGRAM [ARGS...]\n");
        return 2;
    }
    const pid_t pid = fork();
    if (pid < 0) {
        std::perror("rss_launcher: fork");
        return 126;
    }
    if (pid == 0) {
        execv(argv[1], argv + 1);
        _exit(127);
    }
    int status = 0;
    rusage usage{};
    if (wait4(pid, &status, 0, &usage) != pid) {
        std::perror("rss_launcher: wait4");
        return 126;
    }
    std::fprintf(stderr, "rss_launcher: peak_rss_kib=%ld\n", usage.ru_maxrss);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}
