// Faults while writing outputs: no permission, a full disk, a directory in the way, a SIGKILL in the
// middle of a bake, two bakes racing for one file. Whatever happens, an output is either its previous
// bytes or a complete new result, and no temporary file is left behind by a process that could remove
// it (man/shprobe.1, EXIT STATUS 4: "The previous output, if any, is intact").
#include <shprobe/error.h>
#include <shprobe/output.h>

#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <utime.h>

#include "support.h"

namespace shprobe {
namespace {

namespace fs = std::filesystem;
using test::run_shprobe;

constexpr int output_failed = static_cast<int>(ExitCode::output_failed);

// As root, permissions do not bind: permission tests run the CLI as nobody instead.
int unprivileged_uid() { return ::geteuid() == 0 ? 65534 : -1; }

std::vector<std::string> temporaries(const fs::path& dir) {
    std::vector<std::string> found;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string().find(".tmp-") != std::string::npos) found.push_back(e.path().filename().string());
    return found;
}

void write_bytes(const std::string& path, const std::string& bytes) {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << bytes;
}

test::Image random_map(int w, int h, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(0, 4);
    test::Image im = test::constant_image(w, h, 0.0f);
    for (float& v : im.texels) v = u(rng);
    return im;
}

// A directory with a map, and a previous result (and glsl export) of it baked with --yaw 90; the
// faulty bakes below are of the same map without the yaw, so "new" and "old" always differ.
struct Scene {
    test::TempDir dir;
    std::string map = dir.file("sky.exr");
    fs::path out_dir = dir.path() / "out";
    std::string out = (out_dir / "sky.json").string();
    std::string glsl = (out_dir / "sky.glsl").string();
    std::string old_result, old_glsl;

    Scene() {
        test::write_image(map, test::sky(64, 32));
        fs::create_directory(out_dir);
        const test::ProcessResult r = run_shprobe({"bake", map, "-o", out, "--yaw", "90", "--export", "glsl"});
        EXPECT_EQ(r.exit_code, 0) << r.err;
        old_result = test::read_text_file(out);
        old_glsl = test::read_text_file(glsl);
    }
    void expect_intact() const {
        EXPECT_EQ(test::read_text_file(out), old_result);
        EXPECT_EQ(test::read_text_file(glsl), old_glsl);
        EXPECT_EQ(temporaries(out_dir), std::vector<std::string>{});
        EXPECT_EQ(std::distance(fs::directory_iterator(out_dir), fs::directory_iterator()), 2) << "only the two old files";
    }
};

void expect_one_line(const test::ProcessResult& r, const std::string& message) {
    EXPECT_EQ(r.exit_code, output_failed) << r.err;
    EXPECT_EQ(r.err, "shprobe: " + message + "\n");
    EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(FaultOutput, UnwritableDirectoryLeavesThePreviousOutputs) {
    Scene s;
    ASSERT_EQ(chmod(s.out_dir.c_str(), 0555), 0);
    const int uid = unprivileged_uid();
    const std::string refused = "cannot create a file in " + quote(s.out_dir.string()) + ": Permission denied";
    expect_one_line(run_shprobe({"bake", s.map, "-o", s.out}, uid), "write: " + quote(s.out) + ": " + refused);
    s.expect_intact();
    // With an export: neither is replaced.
    expect_one_line(run_shprobe({"bake", s.map, "-o", s.out, "--export", "glsl"}, uid), "write: " + quote(s.out) + ": " + refused);
    s.expect_intact();
    // A batch into it: the map fails with exit 4, naming the path; the summary follows.
    const test::ProcessResult b = run_shprobe({"bake", s.map, "--output-dir", s.out_dir.string(), "--export", "glsl"}, uid);
    EXPECT_EQ(b.exit_code, output_failed) << b.err;
    EXPECT_EQ(b.err.rfind("shprobe: write: " + quote(s.out) + ": " + refused + "\n", 0), 0u) << b.err;
    s.expect_intact();
    ASSERT_EQ(chmod(s.out_dir.c_str(), 0755), 0);
}

// RLIMIT_FSIZE below the result's size: write() fails with EFBIG part way through the temporary.
TEST(FaultOutput, FullDiskLeavesThePreviousOutputs) {
    Scene s;
    ASSERT_GT(s.old_result.size(), 2000u);
    test::RunOptions full;
    full.file_size_limit = 1000;
    expect_one_line(run_shprobe({"bake", s.map, "-o", s.out}, full), "write: " + quote(s.out) + ": File too large");
    s.expect_intact();
    expect_one_line(run_shprobe({"bake", s.map, "-o", s.out, "--export", "glsl"}, full), "write: " + quote(s.out) + ": File too large");
    s.expect_intact();
    const test::ProcessResult b = run_shprobe({"bake", s.map, "--output-dir", s.out_dir.string()}, full);
    EXPECT_EQ(b.exit_code, output_failed) << b.err;
    EXPECT_EQ(b.err.rfind("shprobe: write: " + quote(s.out) + ": File too large\n", 0), 0u) << b.err;
    s.expect_intact();
    // The limit is per file and the result is larger than its exports: with room for the result,
    // everything is written.
    full.file_size_limit = static_cast<long long>(s.old_result.size()) + 1000;
    EXPECT_EQ(run_shprobe({"bake", s.map, "-o", s.out, "--export", "glsl"}, full).exit_code, 0);
    EXPECT_NE(test::read_text_file(s.out), s.old_result);
}

// The output, or one of its exports, is a directory: exit 4 before anything is replaced — the result
// is not written when its export cannot be.
TEST(FaultOutput, OutputPathIsADirectory) {
    Scene s;
    const fs::path in_the_way = s.out_dir / "taken";
    fs::create_directory(in_the_way);
    expect_one_line(run_shprobe({"bake", s.map, "-o", in_the_way.string()}), "write: " + quote(in_the_way.string()) + ": is a directory");
    EXPECT_TRUE(fs::is_empty(in_the_way));
    fs::remove(in_the_way);
    s.expect_intact();

    const std::string export_dir = (s.out_dir / "sky.gltf.json").string();
    fs::create_directory(export_dir);
    expect_one_line(run_shprobe({"bake", s.map, "-o", s.out, "--export", "glsl", "--export", "gltf=" + export_dir}),
                    "write: " + quote(export_dir) + ": is a directory");
    EXPECT_TRUE(fs::is_empty(export_dir));
    fs::remove(export_dir);
    s.expect_intact();

    // A batch whose result name is taken by a directory.
    fs::remove(s.out);
    fs::create_directory(s.out);
    const test::ProcessResult b = run_shprobe({"bake", s.map, "--output-dir", s.out_dir.string(), "--export", "glsl"});
    EXPECT_EQ(b.exit_code, output_failed) << b.err;
    EXPECT_EQ(b.err.rfind("shprobe: write: " + quote(s.out) + ": is a directory\n", 0), 0u) << b.err;
    EXPECT_EQ(test::read_text_file(s.glsl), s.old_glsl);
    EXPECT_EQ(temporaries(s.out_dir), std::vector<std::string>{});
}

// SIGKILL at many moments of a bake that takes one to two seconds (1536×768 at order 30, a 127 KB
// result): afterwards the output is the old bytes or exactly the new result. A killed process cannot
// remove its temporary; any it leaves is named ".sky.json.tmp-PID-XXXXXXXX" and is removed by the next
// successful write once it is stale. (The write itself lasts about a millisecond, so few kills, if
// any, land inside it; StaleTemporaries… below proves the clean-up on temporaries made by hand.)
TEST(FaultKill, SigkillDuringABakeLeavesTheOldOrTheNewResult) {
    test::TempDir dir;
    const std::string map = dir.file("big.exr"), out = dir.file("sky.json");
    test::write_image(map, random_map(1536, 768, 1), {"float", "zip", 0, {}});
    const std::vector<std::string> args = {"bake", map, "-o", out, "--order", "30", "--threads", "2"};
    const test::ProcessResult full = run_shprobe(args);
    ASSERT_EQ(full.exit_code, 0) << full.err;
    const std::string new_result = test::read_text_file(out);
    std::vector<std::string> old_args = args;
    old_args.insert(old_args.end(), {"--yaw", "90"});
    ASSERT_EQ(run_shprobe(old_args).exit_code, 0);
    const std::string old_result = test::read_text_file(out);
    ASSERT_NE(old_result, new_result);

    const int rounds = 14;
    int old_seen = 0, new_seen = 0;
    std::vector<std::string> left;
    for (int i = 0; i < rounds; ++i) {
        write_bytes(out, old_result);
        test::RunOptions kill;
        kill.signal = SIGKILL;
        kill.signal_after_seconds = full.seconds * (0.05 + 1.25 * i / (rounds - 1));
        const test::ProcessResult r = run_shprobe(args, kill);
        const std::string now = test::read_text_file(out);
        EXPECT_TRUE(now == old_result || now == new_result) << "after SIGKILL at " << kill.signal_after_seconds << " s: " << now.size() << " bytes";
        if (r.exit_code == 0) {
            EXPECT_EQ(now, new_result);
        } else {
            EXPECT_EQ(r.exit_code, 128 + SIGKILL) << r.err;
        }
        (now == new_result ? new_seen : old_seen)++;
        for (const std::string& t : temporaries(dir.path())) {
            EXPECT_EQ(t.rfind(".sky.json.tmp-", 0), 0u) << t;
            left.push_back(t);
        }
    }
    RecordProperty("old_results", old_seen);
    RecordProperty("new_results", new_seen);
    RecordProperty("temporaries_left", static_cast<int>(left.size()));
    std::cout << "[ faults   ] " << rounds << " SIGKILLs over a " << full.seconds << " s bake: " << old_seen << " old, " << new_seen
              << " new, " << left.size() << " temporaries left\n";
    EXPECT_GT(old_seen, 0);
    // Whatever was left goes with the next successful write once stale (backdated here).
    for (const std::string& t : temporaries(dir.path())) {
        const utimbuf hour_ago{::time(nullptr) - 3600, ::time(nullptr) - 3600};
        ASSERT_EQ(::utime(dir.file(t).c_str(), &hour_ago), 0);
    }
    ASSERT_EQ(run_shprobe(args).exit_code, 0);
    EXPECT_EQ(temporaries(dir.path()), std::vector<std::string>{});
}

// A pid that no process has: a child that has exited and been reaped.
pid_t dead_pid() {
    const pid_t pid = ::fork();
    if (pid == 0) ::_exit(0);
    ::waitpid(pid, nullptr, 0);
    return pid;
}

// Only temporaries of the same target, named by this writer's pattern, of a process that no longer
// exists and older than stale_temporary_seconds go; anything else stays.
TEST(FaultKill, StaleTemporariesOfDeadProcessesAreRemovedByTheNextWrite) {
    test::TempDir dir;
    const std::string target = dir.file("r.json");
    const pid_t dead = dead_pid();
    ASSERT_EQ(::kill(dead, 0), -1);
    ASSERT_EQ(errno, ESRCH);
    const std::string d = std::to_string(dead), alive = std::to_string(::getpid());
    const std::vector<std::string> stale = {".r.json.tmp-" + d + "-0123abcd"};
    const std::vector<std::string> kept = {".r.json.tmp-" + alive + "-0123abcd",  // a live process's
                                           ".q.json.tmp-" + d + "-0123abcd",      // another target's
                                           ".r.json.tmp-" + d + "-0123abcz",      // not the pattern
                                           ".r.json.tmp-" + d + "-0123abc",       // not the pattern
                                           "r.json.tmp-" + d + "-0123abcd",       // not hidden
                                           ".r.json.tmp--0123abcd"};              // no pid
    const std::string fresh = ".r.json.tmp-" + d + "-4567cdef";                   // dead, but written just now
    const std::string directory = ".r.json.tmp-" + d + "-89abcdef";               // not a file
    const utimbuf hour_ago{::time(nullptr) - 3600, ::time(nullptr) - 3600};
    for (const std::vector<std::string>* names : {&stale, &kept})
        for (const std::string& n : *names) {
            write_bytes(dir.file(n), "partial");
            ASSERT_EQ(::utime(dir.file(n).c_str(), &hour_ago), 0);
        }
    write_bytes(dir.file(fresh), "partial");
    fs::create_directory(dir.file(directory));
    ASSERT_EQ(::utime(dir.file(directory).c_str(), &hour_ago), 0);

    // A failed write removes nothing.
    fs::create_directory(target);
    EXPECT_THROW(write_file_atomically(target, "{}"), Error);
    for (const std::string& n : stale) EXPECT_TRUE(fs::exists(dir.file(n))) << n;
    fs::remove(target);

    write_file_atomically(target, "{}\n");
    EXPECT_EQ(test::read_text_file(target), "{}\n");
    for (const std::string& n : stale) EXPECT_FALSE(fs::exists(dir.file(n))) << n;
    for (const std::string& n : kept) EXPECT_TRUE(fs::exists(dir.file(n))) << n;
    EXPECT_TRUE(fs::exists(dir.file(fresh)));
    EXPECT_TRUE(fs::is_directory(dir.file(directory)));
}

// The library's several-file write: a file that cannot be staged leaves every target as it was.
TEST(FaultOutput, SeveralFilesAreWrittenOnlyWhenAllCanBe) {
    test::TempDir dir;
    const std::string a = dir.file("a.json"), b = dir.file("b.txt"), c = dir.file("c");
    write_bytes(a, "old a");
    write_bytes(b, "old b");
    fs::create_directory(c);
    try {
        write_files_atomically({{a, "new a"}, {b, "new b"}, {c, "new c"}});
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::output_failed);
        EXPECT_EQ(std::string(e.what()), "write: " + quote(c) + ": is a directory");
    }
    EXPECT_EQ(test::read_text_file(a), "old a");
    EXPECT_EQ(test::read_text_file(b), "old b");
    EXPECT_EQ(temporaries(dir.path()), std::vector<std::string>{});
    write_files_atomically({{a, "new a"}, {b, "new b"}});
    EXPECT_EQ(test::read_text_file(a), "new a");
    EXPECT_EQ(test::read_text_file(b), "new b");
}

// Two bakes of one map with different options write one output at the same time, several rounds:
// both succeed, the output is always one of the two complete results (the last rename wins), and
// no temporary is left.
TEST(FaultRace, TwoBakesForOneOutput) {
    test::TempDir dir;
    const std::string map = dir.file("sky.exr"), out = dir.file("sky.json");
    test::write_image(map, random_map(512, 256, 2));
    const std::vector<std::string> a = {"bake", map, "-o", out, "--export", "glsl", "--threads", "1"};
    std::vector<std::string> b = a;
    b.insert(b.end(), {"--yaw", "90"});
    ASSERT_EQ(run_shprobe(a).exit_code, 0);
    const std::string result_a = test::read_text_file(out), glsl_a = test::read_text_file(dir.file("sky.glsl"));
    ASSERT_EQ(run_shprobe(b).exit_code, 0);
    const std::string result_b = test::read_text_file(out), glsl_b = test::read_text_file(dir.file("sky.glsl"));
    ASSERT_NE(result_a, result_b);
    ASSERT_NE(glsl_a, glsl_b);
    int a_won = 0;
    const int rounds = 8;
    for (int round = 0; round < rounds; ++round) {
        test::ProcessResult ra, rb;
        std::thread ta([&] { ra = run_shprobe(a); });
        std::thread tb([&] { rb = run_shprobe(b); });
        ta.join();
        tb.join();
        EXPECT_EQ(ra.exit_code, 0) << ra.err;
        EXPECT_EQ(rb.exit_code, 0) << rb.err;
        const std::string result = test::read_text_file(out), glsl = test::read_text_file(dir.file("sky.glsl"));
        EXPECT_TRUE(result == result_a || result == result_b) << "round " << round;
        EXPECT_TRUE(glsl == glsl_a || glsl == glsl_b) << "round " << round;
        EXPECT_TRUE(nlohmann::json::accept(result));
        EXPECT_EQ(temporaries(dir.path()), std::vector<std::string>{}) << "round " << round;
        a_won += result == result_a;
    }
    RecordProperty("a_won", a_won);
    std::cout << "[ faults   ] " << rounds << " races: the first command's result survived " << a_won << " times\n";
}

}  // namespace
}  // namespace shprobe
