// The output plan and the one transaction of a run's outputs (output.h, batch.h): no output is an
// input or another output however the paths are spelled, outputs stay inside --output-dir, a golden
// is written only by --update-golden, every output of a map is replaced or none is, a crash between
// renames is finished by the next write, signals stop a run wherever it is within a second, and a map
// rewritten during its bake fails the bake.
#include <shprobe/error.h>
#include <shprobe/output.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <utime.h>

#include "support.h"

namespace shprobe {
namespace {

namespace fs = std::filesystem;
using test::run_shprobe;

constexpr int usage = static_cast<int>(ExitCode::usage);
constexpr int bad_input = static_cast<int>(ExitCode::bad_input);
constexpr int output_failed = static_cast<int>(ExitCode::output_failed);

using test::write_text_file;

// Every file below `dir` (relative path → content), for "nothing changed" checks.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
    std::map<std::string, std::string> files;
    for (const auto& e : fs::recursive_directory_iterator(dir))
        if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = test::read_text_file(e.path().string());
    return files;
}

bool is_temporary(const std::string& name) { return name.find(".tmp-") != std::string::npos || name.find(".shprobe-commit-") != std::string::npos; }

std::vector<std::string> leftovers(const fs::path& dir) {
    std::vector<std::string> found;
    for (const auto& e : fs::recursive_directory_iterator(dir))
        if (is_temporary(e.path().filename().string())) found.push_back(e.path().string());
    return found;
}

// A run that must be refused before anything is read: exit 2, one line holding `fragment`, and not
// one file of `dir` created, changed or removed.
void expect_refused(const std::vector<std::string>& args, const fs::path& dir, const std::string& fragment) {
    const auto before = snapshot(dir);
    const test::ProcessResult r = run_shprobe(args);
    EXPECT_EQ(r.exit_code, usage) << r.err;
    EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(snapshot(dir), before);
}

struct Maps {
    test::TempDir dir;
    std::string sky = dir.file("sky.exr"), other = dir.file("other.exr");
    Maps() {
        test::write_image(sky, test::sky(32, 16));
        test::write_image(other, test::constant_image(32, 16, 0.5f));
    }
};

TEST(FaultPlan, IdentitiesFollowTheFileNotItsSpelling) {
    test::TempDir dir;
    write_text_file(dir.file("x.json"), "x");
    fs::create_directories(dir.path() / "sub");
    fs::create_directory_symlink(dir.path() / "sub", dir.path() / "link");
    EXPECT_EQ(file_identity(dir.file("x.json")), file_identity(dir.file("./x.json")));
    EXPECT_EQ(file_identity(dir.file("x.json")), file_identity((dir.path() / "sub" / ".." / "x.json").string()));
    EXPECT_EQ(file_identity(dir.file("sub/y.json")), file_identity(dir.file("sub//y.json")));   // neither exists
    EXPECT_EQ(file_identity(dir.file("sub/y.json")), file_identity(dir.file("link/y.json")));  // a symbolic link
    EXPECT_EQ(file_identity(dir.file("new/a/b.json")), file_identity(dir.file("new/./a//b.json")));
    EXPECT_FALSE(file_identity(dir.file("x.json")) == file_identity(dir.file("sub/x.json")));
    EXPECT_TRUE(file_identity("/dev/null").character_device);
}

TEST(FaultPlan, RefusesOutputsThatAreInputsOrEachOther) {
    Maps m;
    const fs::path d = m.dir.path();
    // A depfile over the map, or over the result.
    expect_refused({"bake", m.sky, "-o", m.dir.file("sky.json"), "--depfile", m.sky}, d, "--depfile: " + quote(m.sky) + " is the input map");
    expect_refused({"bake", m.sky, "-o", m.dir.file("sky.json"), "--depfile", m.dir.file("./sky.json")}, d, "is also written by -o");
    // An export spelled another way, relative or absolute.
    expect_refused({"bake", m.sky, "-o", m.dir.file("x.json"), "--export", "glsl=" + m.dir.file("./x.json")}, d, "is also written by -o");
    expect_refused({"bake", m.sky, "-o", m.dir.file("x.json"), "--export", "glsl=" + (d / "sub" / ".." / "x.json").string()}, d, "");
    // A {face} set and one of its faces.
    fs::create_directories(d / "cube");
    for (const char* f : {"px", "nx", "py", "ny", "pz", "nz"}) test::write_image(m.dir.file(std::string("cube/") + f + ".exr"), test::constant_image(4, 4, 1));
    expect_refused({"bake", m.dir.file("cube/{face}.exr"), "-o", m.dir.file("cube/nz.exr")}, d, "is a face file");
    // The lights file.
    write_text_file(m.dir.file("l.json"), R"({"format": "shprobe.lights/1", "lights": []})");
    expect_refused({"bake", "--lights", m.dir.file("l.json"), "-o", m.dir.file("./l.json")}, d, "is the lights file");
}

TEST(FaultPlan, ABatchKeepsEveryOutputApartAndInside) {
    Maps m;
    const fs::path d = m.dir.path();
    fs::create_directories(d / "out");
    auto manifest = [&](const std::string& name, const std::string& body) {
        write_text_file(m.dir.file(name), R"({"format": "shprobe.batch/1", "maps": [)" + body + "]}");
        return m.dir.file(name);
    };
    // Two outputs that are one file: sub/x.json and sub//x.json.
    const std::string two = manifest("two.json", R"({"input": "sky.exr", "output": "sub/x.json"}, {"input": "other.exr", "output": "sub//x.json"})");
    expect_refused({"bake", "--manifest", two, "--output-dir", m.dir.file("out")}, d, "is also written by -o");
    // One map's output is another map's input.
    const std::string over = manifest("over.json", R"({"input": "sky.exr", "output": "a.json"}, {"input": "out/a.json", "output": "b.json"})");
    expect_refused({"bake", "--manifest", over, "--output-dir", m.dir.file("out")}, d, "is the input map");
    // The batch's output over its own manifest.
    const std::string self = manifest("self.json", R"({"input": "sky.exr", "output": "self.json"})");
    expect_refused({"bake", "--manifest", self, "--output-dir", m.dir.path().string()}, d, "is the manifest");
    // A symbolic link inside --output-dir that leads out of it.
    fs::create_directories(d / "elsewhere");
    fs::create_directory_symlink(d / "elsewhere", d / "out" / "escape");
    const std::string link = manifest("link.json", R"({"input": "sky.exr", "output": "escape/x.json"})");
    expect_refused({"bake", "--manifest", link, "--output-dir", m.dir.file("out")}, d, "lies outside --output-dir");
}

TEST(FaultPlan, CheckNeverWritesTheGolden) {
    Maps m;
    const std::string golden = m.dir.file("golden.json");
    ASSERT_EQ(run_shprobe({"bake", m.sky, "--update-golden", golden}).exit_code, 0);
    const std::string before = test::read_text_file(golden);
    // A different bake checked against the golden with -o naming the golden: refused, untouched.
    expect_refused({"bake", m.sky, "--yaw", "90", "--check", golden, "-o", golden}, m.dir.path(), "is the golden of --check");
    expect_refused({"bake", m.sky, "--check", golden, "--update-golden", golden}, m.dir.path(), "choose one");
    const test::ProcessResult r = run_shprobe({"bake", m.sky, "--yaw", "90", "--check", golden});
    EXPECT_EQ(r.exit_code, static_cast<int>(ExitCode::comparison_failed)) << r.err;
    EXPECT_EQ(test::read_text_file(golden), before);
}

TEST(FaultTransaction, EveryOutputOfAMapIsReplacedOrNone) {
    Maps m;
    const std::string out = m.dir.file("sky.json"), glsl = m.dir.file("sky.glsl"), png = m.dir.file("sky.png"), irr = m.dir.file("irr.exr"),
                      dep = m.dir.file("sky.d");
    const std::vector<std::string> all = {out, glsl, png, irr, dep};
    const std::vector<std::string> args = {"bake", m.sky, "-o", out, "--export", "glsl", "--preview", png, "--irradiance-map", irr, "--depfile", dep};
    ASSERT_EQ(run_shprobe(args).exit_code, 0);
    // A different bake in which one output cannot be written (a directory in its way), each in turn:
    // nothing of the map is replaced, and no temporary is left.
    for (const std::string& blocked : all) {
        SCOPED_TRACE(blocked);
        const std::string saved = test::read_text_file(blocked);
        fs::remove(blocked);
        fs::create_directory(blocked);
        const auto before = snapshot(m.dir.path());
        std::vector<std::string> changed = args;
        changed.insert(changed.end(), {"--yaw", "90"});
        const test::ProcessResult r = run_shprobe(changed);
        EXPECT_EQ(r.exit_code, output_failed) << r.err;
        EXPECT_EQ(snapshot(m.dir.path()), before);
        EXPECT_EQ(leftovers(m.dir.path()), std::vector<std::string>{});
        fs::remove(blocked);
        write_text_file(blocked, saved);
    }
}

TEST(FaultTransaction, ADepfileLineThatCannotBeWrittenIsRefusedBeforeTheBake) {
    Maps m;
    const std::string odd = m.dir.file("line\nbreak.exr");
    fs::copy_file(m.sky, odd);
    expect_refused({"bake", odd, "-o", m.dir.file("odd.json"), "--depfile", m.dir.file("odd.d")}, m.dir.path(), "holds a line break");
}

TEST(FaultTransaction, ACrashBetweenRenamesIsFinishedByTheNextWrite) {
    test::TempDir dir;
    // What a writer killed between its renames leaves: a complete journal, one target renamed already
    // (a.json new), one temporary still waiting (b.json old), written a minute and more ago by a
    // process that no longer exists.
    const pid_t dead = 999999999;  // above any pid_max: never a live process
    const std::string pid = std::to_string(dead);
    write_text_file(dir.file("a.json"), "new a");
    write_text_file(dir.file("b.json"), "old b");
    const std::string tmp_b = dir.file(".b.json.tmp-" + pid + "-0000beef");
    write_text_file(tmp_b, "new b");
    const std::string journal = dir.file(".shprobe-commit-" + pid + "-0000cafe");
    write_text_file(journal, "shprobe commit 1\n" + dir.file(".a.json.tmp-" + pid + "-0000dead") + "\t" + dir.file("a.json") + "\n" + tmp_b + "\t" +
                            dir.file("b.json") + "\nend\n");
    // Backdated: the temporaries before the journal, the targets older still.
    const auto backdate = [](const std::string& p, int seconds) {
        const time_t t = ::time(nullptr) - seconds;
        utimbuf times{t, t};
        ASSERT_EQ(::utime(p.c_str(), &times), 0);
    };
    backdate(dir.file("b.json"), 400);
    backdate(dir.file("a.json"), 300);
    backdate(tmp_b, 300);
    backdate(journal, 200);
    // Another target's write in the same directory finishes the journal: b.json is new, the journal and
    // the temporary are gone.
    write_file_atomically(dir.file("c.json"), "c");
    EXPECT_EQ(test::read_text_file(dir.file("b.json")), "new b");
    EXPECT_EQ(test::read_text_file(dir.file("a.json")), "new a");
    EXPECT_FALSE(fs::exists(journal));
    EXPECT_FALSE(fs::exists(tmp_b));

    // A journal whose target was written after it: the newer target stays. (Another directory: a
    // directory is read for journals at most once a second.)
    test::TempDir dir2;
    const auto file2 = [&](const std::string& name) { return (dir2.path() / name).string(); };
    write_text_file(file2("d.json"), "newest d");
    const std::string tmp_d = file2(".d.json.tmp-" + pid + "-0000beef");
    write_text_file(tmp_d, "stale d");
    const std::string journal2 = file2(".shprobe-commit-" + pid + "-0000f00d");
    write_text_file(journal2, "shprobe commit 1\n" + tmp_d + "\t" + file2("d.json") + "\nend\n");
    backdate(tmp_d, 300);
    backdate(journal2, 200);
    write_file_atomically(file2("c.json"), "c again");
    EXPECT_EQ(test::read_text_file(file2("d.json")), "newest d");
    EXPECT_FALSE(fs::exists(journal2));
    EXPECT_FALSE(fs::exists(tmp_d));
}

TEST(FaultTransaction, AnyLegalNameIsWritten) {
    Maps m;
    const std::string name = std::string(245, 'n') + ".json";  // 250 bytes: NAME_MAX is 255
    const test::ProcessResult r = run_shprobe({"bake", m.sky, "-o", m.dir.file(name)});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(test::read_json_file(m.dir.file(name)).at("format"), "shprobe.sh/1");
    EXPECT_EQ(leftovers(m.dir.path()), std::vector<std::string>{});
}

// The time from a signal to the exit, wherever the run was: a second at most (the bound of the
// issue), with a margin for a loaded machine.
constexpr double signal_bound_seconds = 1.0, signal_margin_seconds = 1.0;

void expect_stopped(const test::ProcessResult& r, int sig) {
    EXPECT_FALSE(r.timed_out);
    EXPECT_EQ(r.exit_code, 128 + sig) << r.err;
    EXPECT_GE(r.seconds_after_signal, 0);
    EXPECT_LT(r.seconds_after_signal, signal_bound_seconds + signal_margin_seconds) << r.err;
}

TEST(FaultSignals, AFifoOutputWithNoReaderWaitsUntilASignal) {
    Maps m;
    const std::string fifo = m.dir.file("out.fifo"), glsl = m.dir.file("out.glsl");
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
    write_text_file(glsl, "previous");
    test::RunOptions o;
    o.signal = SIGTERM;
    o.signal_after_seconds = 1.0;
    o.timeout_seconds = 30;
    const test::ProcessResult r = run_shprobe({"bake", m.sky, "-o", fifo, "--export", "glsl=" + glsl}, o);
    expect_stopped(r, SIGTERM);
    EXPECT_EQ(test::read_text_file(glsl), "previous");
    EXPECT_EQ(leftovers(m.dir.path()), std::vector<std::string>{});
}

TEST(FaultSignals, ASignalWhileTheMapsAreMadeWritesNothing) {
    Maps m;
    const std::string out = m.dir.file("sky.json"), irr = m.dir.file("irr.exr");
    write_text_file(out, "previous");
    // The bake of a 32x16 map is quick; an order-28 irradiance map of 4096x2048 takes seconds.
    test::RunOptions o;
    o.signal = SIGTERM;
    o.signal_after_stderr = "layout:";
    o.signal_after_seconds = 0.5;
    o.timeout_seconds = 60;
    const test::ProcessResult r =
        run_shprobe({"bake", m.sky, "-o", out, "--order", "28", "--irradiance-map", irr, "--irradiance-size", "4096", "-v"}, o);
    expect_stopped(r, SIGTERM);
    EXPECT_EQ(test::read_text_file(out), "previous");
    EXPECT_FALSE(fs::exists(irr));
    EXPECT_EQ(leftovers(m.dir.path()), std::vector<std::string>{});
}

TEST(FaultSignals, ASignalWhileThePreviewIsDrawnWritesNothing) {
    test::TempDir dir;
    const std::string map = dir.file("big.exr"), out = dir.file("big.json"), png = dir.file("big.png");
    test::write_image(map, test::sky(256, 128));
    write_text_file(out, "previous");
    // A preview's reference spheres integrate the grid for every pixel: more than a second on one
    // thread, so the signal comes while it is drawn.
    test::RunOptions o;
    o.signal = SIGINT;
    o.signal_after_stderr = "layout:";
    o.signal_after_seconds = 0.3;
    o.timeout_seconds = 60;
    const test::ProcessResult r = run_shprobe({"bake", map, "-o", out, "--preview", png, "--threads", "1", "-v"}, o);
    expect_stopped(r, SIGINT);
    EXPECT_EQ(test::read_text_file(out), "previous");
    EXPECT_FALSE(fs::exists(png));
}

TEST(FaultSignals, ALightsFifoWithNoWriterWaitsUntilASignal) {
    test::TempDir dir;
    const std::string fifo = dir.file("lights.json");
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
    test::RunOptions o;
    o.signal = SIGTERM;
    o.signal_after_seconds = 0.5;
    o.timeout_seconds = 60;
    const test::ProcessResult r = run_shprobe({"bake", "--lights", fifo, "-o", dir.file("l.json")}, o);
    expect_stopped(r, SIGTERM);
    EXPECT_FALSE(fs::exists(dir.file("l.json")));
}

TEST(FaultInput, AMapRewrittenDuringItsBakeFailsTheBake) {
    test::TempDir dir;
    const std::string map = dir.file("m.exr"), out = dir.file("m.json");
    test::write_image(map, test::sky(2048, 1024));
    write_text_file(out, "previous");
    const std::string bytes = test::read_text_file(map);
    // The same bytes written over the map again and again, in place (never truncated, so that every
    // read sees a whole file), while the bake reads it (an order-28 bake of it on one thread takes
    // a large part of a second): the content hashed may not be the content baked, so the bake fails
    // and writes nothing.
    std::atomic<bool> baking{true};
    std::thread rewriter([&] {
        while (baking) {
            const int fd = ::open(map.c_str(), O_WRONLY);
            if (fd < 0) break;
            const bool whole = ::pwrite(fd, bytes.data(), bytes.size(), 0) == static_cast<ssize_t>(bytes.size());
            ::close(fd);
            if (!whole) break;
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
    });
    const test::ProcessResult r = run_shprobe({"bake", map, "-o", out, "--order", "28", "--threads", "1"});
    baking = false;
    rewriter.join();
    EXPECT_EQ(r.exit_code, bad_input) << r.err;
    EXPECT_NE(r.err.find("changed while it was baked"), std::string::npos) << r.err;
    EXPECT_TRUE(test::read_text_file(out) == "previous") << "the result was written";
}

// A whole batch under faults: a write that fails at each output in turn, and a signal at each stage
// of the run. After each: every output of a map that did not finish is its previous bytes, every other
// is complete, and no temporary or journal is left.
TEST(FaultInjection, ABatchUnderFaultsKeepsEveryPreviousOutput) {
    test::TempDir dir;
    const fs::path out = dir.path() / "out";
    std::vector<std::string> maps;
    for (int i = 0; i < 3; ++i) {
        maps.push_back(dir.file("m" + std::to_string(i) + ".exr"));
        test::Image sky = test::sky(256, 128);
        for (float& v : sky.texels) v *= 1.0f + static_cast<float>(i);
        test::write_image(maps.back(), sky);
    }
    const std::string dep = dir.file("maps.d");
    std::vector<std::string> args = {"bake"};
    args.insert(args.end(), maps.begin(), maps.end());
    args.insert(args.end(), {"--output-dir", out.string(), "--export", "glsl", "--export", "three", "--keep-going", "--jobs", "1"});
    std::vector<std::string> first = args;
    first.insert(first.end(), {"--depfile", dep});
    ASSERT_EQ(run_shprobe(first).exit_code, 0);
    const auto previous = snapshot(out);
    ASSERT_EQ(previous.size(), 9u);
    std::vector<std::string> changed = args;
    changed.insert(changed.end(), {"--yaw", "90"});

    // Writes failing at each output in turn (a directory in its way).
    for (const auto& [name, content] : previous) {
        SCOPED_TRACE(name);
        fs::remove(out / name);
        fs::create_directory(out / name);
        const test::ProcessResult r = run_shprobe(changed);
        EXPECT_EQ(r.exit_code, output_failed) << r.err;
        const std::string map = name.substr(0, name.find('.'));  // m0, m1, m2
        for (const auto& [other, bytes] : previous) {
            if (other == name) continue;
            const bool same_map = other.rfind(map + ".", 0) == 0;
            if (same_map) EXPECT_EQ(test::read_text_file((out / other).string()), bytes) << other;  // none of the map replaced
            else EXPECT_NE(test::read_text_file((out / other).string()), bytes) << other;           // the others baked
        }
        EXPECT_EQ(leftovers(dir.path()), std::vector<std::string>{});
        fs::remove(out / name);
        write_text_file((out / name).string(), content);
        // Back to the previous state for the next round.
        for (const auto& [f, bytes] : previous) write_text_file((out / f).string(), bytes);
    }

    // A signal at each stage: while the second map is baked (once the first one's outputs are written:
    // an order-28 bake on one thread of each map takes a tenth of a second or more, where the signal
    // follows the line at once), and while its outputs are written (a FIFO with no reader blocks them).
    struct Stage {
        std::string name;
        std::vector<std::string> extra;
        std::string after_stderr;
        double after;
    };
    const std::string fifo = (out / "m1.glsl").string();
    const std::vector<Stage> stages = {{"baking", {"--order", "28", "--threads", "1"}, "m0.json\"", 0.0},
                                       {"writing (a FIFO with no reader)", {}, "layout:", 0.8}};
    for (const Stage& s : stages) {
        SCOPED_TRACE(s.name);
        const bool blocked_write = s.extra.empty();
        if (blocked_write) {
            fs::remove(fifo);
            ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
        }
        std::vector<std::string> a = changed;
        a.insert(a.end(), s.extra.begin(), s.extra.end());
        a.push_back("-v");
        test::RunOptions o;
        o.signal = SIGTERM;
        o.signal_after_stderr = s.after_stderr;
        o.signal_after_seconds = s.after;
        o.timeout_seconds = 60;
        const test::ProcessResult r = run_shprobe(a, o);
        expect_stopped(r, SIGTERM);
        for (const auto& [name, bytes] : previous) {
            if (!fs::is_regular_file(out / name)) continue;
            const std::string now = test::read_text_file((out / name).string());
            // Each map's outputs are all previous or all new.
            const std::string map = name.substr(0, name.find('.'));
            const bool map_new = test::read_text_file((out / (map + ".json")).string()) != previous.at(map + ".json");
            EXPECT_EQ(now != bytes, map_new) << name;
        }
        EXPECT_EQ(leftovers(dir.path()), std::vector<std::string>{});
        if (blocked_write) fs::remove(fifo);
        for (const auto& [f, bytes] : previous) write_text_file((out / f).string(), bytes);
    }
}

}  // namespace
}  // namespace shprobe
