// The hostile-input corpus: every case of testdata/hostile/cases.json replayed through the real binary.
//
// Each case names the command's arguments (with placeholders the test fills in), the exit code and a
// fragment of the message it must give, and optionally a setup made at run time (a directory, a FIFO,
// an unreadable copy, a sparse file of many GiB, a plain copy, a file of many OpenEXR parts or TIFF
// directories). Every case must fail cleanly: the
// expected code, one clean line on stderr (fuzz::is_clean_line: UTF-8 without control characters)
// starting "shprobe: " with the fragment in it, nothing on stdout, no timeout, a bounded peak memory,
// and the temporary directory exactly as it was (no output created or changed, no temporary file
// left). Half the cases start with an old output in place, which must survive byte for byte. The
// files are made by tests/make_hostile.cpp (scripts/update-testdata.sh).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <pthread.h>
#include <sys/stat.h>
#include <unistd.h>

#include "../fuzz/targets.h"
#include "structure_files.h"
#include "support.h"

namespace shprobe {
namespace {

namespace fs = std::filesystem;
using test::run_shprobe;

const fs::path hostile_dir = fs::path(SHPROBE_SOURCE_DIR) / "testdata" / "hostile";
const fs::path data_dir = fs::path(SHPROBE_SOURCE_DIR) / "testdata";

// A failed command is given this long; every case here fails within a few seconds.
constexpr double timeout_seconds = 20;
// Peak resident memory of any case: with OpenImageIO's module loaded shprobe takes about 130 MiB (10
// without, for OpenEXR), and a child's peak includes this test process's own at fork; a bomb refused
// before it is decoded costs little more. 512 MiB leaves room for a busy machine, none for a real allocation.
constexpr long max_rss_kib = 512 * 1024;
// A FIFO fed without end must be cut off at the JSON readers' 64 MiB bound.
constexpr std::size_t fifo_chunk = 1 << 16;

struct Case {
    std::string name, kind, input, setup, path;
    std::vector<std::string> args;
    int exit_code = 0;
    std::string message;
    long long sparse_bytes = 0;
    int count = 0;  // the parts or directories of an exr-parts or tiff-subimages setup
};

std::vector<Case> load_cases(std::string& error) {
    std::vector<Case> cases;
    try {
        const nlohmann::json doc = test::read_json_file((hostile_dir / "cases.json").string());
        for (const nlohmann::json& j : doc.at("cases")) {
            Case c;
            c.name = j.at("name").get<std::string>();
            c.kind = j.at("kind").get<std::string>();
            c.input = j.value("input", "");
            c.setup = j.value("setup", "");
            c.path = j.value("path", "");
            c.args = j.at("args").get<std::vector<std::string>>();
            c.exit_code = j.at("exit").get<int>();
            c.message = j.at("message").get<std::string>();
            c.sparse_bytes = j.value("sparse_bytes", 0LL);
            c.count = j.value("count", 0);
            cases.push_back(std::move(c));
        }
    } catch (const std::exception& e) {
        error = e.what();
    }
    return cases;
}

std::string load_error;
const std::vector<Case> all_cases = load_cases(load_error);

// What is in a directory tree: every path with its kind and, for regular files below 1 MiB, its
// bytes (sparse files are compared by size).
std::map<std::string, std::string> snapshot(const fs::path& root) {
    std::map<std::string, std::string> out;
    for (const auto& e : fs::recursive_directory_iterator(root)) {
        const std::string rel = fs::relative(e.path(), root).string();
        const fs::file_status st = fs::symlink_status(e.path());
        if (fs::is_directory(st))
            out[rel] = "directory";
        else if (fs::is_fifo(st))
            out[rel] = "fifo";
        else if (fs::is_regular_file(st))
            out[rel] = fs::file_size(e.path()) < (1 << 20) ? test::read_text_file(e.path().string()) : "size " + std::to_string(fs::file_size(e.path()));
        else
            out[rel] = "other";
    }
    return out;
}

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
    for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) s.replace(at, from.size(), to);
    return s;
}

// Writes to a FIFO until the reader goes away (EPIPE).
class FifoFeeder {
public:
    explicit FifoFeeder(const std::string& path) : path_(path) {
        thread_ = std::thread([this] {
            // EPIPE instead of SIGPIPE when the reader gives up: blocked in this thread only (a process-wide
            // SIG_IGN would be inherited by every shprobe the tests start).
            sigset_t pipe;
            sigemptyset(&pipe);
            sigaddset(&pipe, SIGPIPE);
            pthread_sigmask(SIG_BLOCK, &pipe, nullptr);
            const int fd = ::open(path_.c_str(), O_WRONLY);  // blocks until the reader opens it
            if (fd < 0) return done_.store(true);
            const std::string chunk(fifo_chunk, ' ');
            while (!stop_.load() && ::write(fd, chunk.data(), chunk.size()) > 0) {
            }
            ::close(fd);
            done_.store(true);
        });
    }
    ~FifoFeeder() {
        stop_.store(true);
        // Unblock an open() still waiting for a reader that never came, and a write() blocked on a full
        // pipe (the reader that opens it here must read, or the writer waits for ever).
        const int fd = ::open(path_.c_str(), O_RDONLY | O_NONBLOCK);
        std::vector<char> sink(1 << 16);
        while (fd >= 0 && !done_.load())
            if (::read(fd, sink.data(), sink.size()) <= 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        thread_.join();
        if (fd >= 0) ::close(fd);
    }

private:
    std::string path_;
    std::atomic<bool> stop_{false}, done_{false};
    std::thread thread_;
};

class HostileCorpus : public ::testing::TestWithParam<std::size_t> {};

TEST_P(HostileCorpus, FailsCleanly) {
    const Case& c = all_cases.at(GetParam());
    test::TempDir tmp;
    const fs::path out_dir = tmp.path() / "out";
    fs::create_directories(out_dir);
    const std::string out = (out_dir / "result.json").string();
    // Every other case starts with old outputs in place: the result's and a batch's default name.
    if (GetParam() % 2 == 0) {
        std::ofstream(out) << "old result\n";
        std::ofstream(out_dir / "sky.json") << "old batch result\n";
    }

    std::string in = c.input.empty() ? "" : (hostile_dir / c.input).string();
    test::RunOptions run;
    run.timeout_seconds = timeout_seconds;
    std::unique_ptr<FifoFeeder> feeder;
    if (!c.setup.empty()) {
        ASSERT_FALSE(c.path.empty()) << "a setup needs a path";
        const fs::path made = tmp.path() / "in" / c.path;
        fs::create_directories(made.parent_path());
        in = made.string();
        if (c.setup == "directory") {
            fs::create_directories(made);
        } else if (c.setup == "fifo" || c.setup == "endless-fifo") {
            ASSERT_EQ(mkfifo(in.c_str(), 0644), 0);
            if (c.setup == "endless-fifo") feeder = std::make_unique<FifoFeeder>(in);
        } else if (c.setup == "unreadable") {
            fs::copy_file(hostile_dir / c.input, made);
            ASSERT_EQ(chmod(in.c_str(), 0), 0);
            // As root, permissions do not bind: run as an unprivileged user, who may write the output.
            if (geteuid() == 0) {
                run.as_uid = 65534;
                for (const fs::path& d : {tmp.path(), tmp.path() / "in", out_dir}) ASSERT_EQ(chmod(d.c_str(), 0777), 0);
                for (const auto& e : fs::directory_iterator(out_dir)) ASSERT_EQ(chmod(e.path().c_str(), 0666), 0);
            }
        } else if (c.setup == "copy") {
            fs::copy_file(hostile_dir / c.input, made);
        } else if (c.setup == "sparse") {
            fs::copy_file(hostile_dir / c.input, made);
            ASSERT_GT(c.sparse_bytes, 0);
            ASSERT_EQ(truncate(in.c_str(), static_cast<off_t>(c.sparse_bytes)), 0);
        } else if (c.setup == "exr-parts") {
            test::write_exr_parts(in, c.count);
        } else if (c.setup == "tiff-subimages") {
            test::write_tiff_subimages(in, c.count);
        } else if (c.setup != "missing") {
            FAIL() << "unknown setup " << c.setup;
        }
    }

    std::vector<std::string> args;
    for (const std::string& a : c.args) {
        std::string s = replace_all(a, "{in}", in);
        s = replace_all(s, "{out}", out);
        s = replace_all(s, "{dir}", out_dir.string());
        s = replace_all(s, "{tmp}", tmp.path().string());
        s = replace_all(s, "{data}", data_dir.string());
        args.push_back(s);
    }
    const auto before = snapshot(tmp.path());
    const test::ProcessResult r = run_shprobe(args, run);
    feeder.reset();

    EXPECT_FALSE(r.timed_out) << "after " << r.seconds << " s";
    EXPECT_EQ(r.exit_code, c.exit_code) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << "expected \"" << c.message << "\" in stderr: " << r.err;
    ASSERT_FALSE(r.err.empty());
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
    EXPECT_EQ(r.err.rfind("shprobe: ", 0), 0u) << r.err;
    EXPECT_TRUE(fuzz::is_clean_line(r.err.substr(0, r.err.size() - 1))) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_LT(r.max_rss_kib, max_rss_kib) << "peak memory";
    // No output created or changed, no temporary file left beside one, nothing outside the output dir.
    const auto after = snapshot(tmp.path());
    EXPECT_EQ(after, before);
    for (const auto& [path, content] : after) EXPECT_EQ(path.find(".tmp-"), std::string::npos) << path;
    EXPECT_FALSE(fs::exists("/tmp/shprobe-hostile-escaped.json"));
}

std::string case_name(const ::testing::TestParamInfo<std::size_t>& info) { return all_cases.at(info.param).name; }

std::vector<std::size_t> case_indices() {
    std::vector<std::size_t> v;
    for (std::size_t i = 0; i < all_cases.size(); ++i) v.push_back(i);
    return v;
}

INSTANTIATE_TEST_SUITE_P(Hostile, HostileCorpus, ::testing::ValuesIn(case_indices()), case_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(HostileCorpus);  // the table failed to load: HostileTable says why

TEST(HostileTable, LoadsWithAtLeastFortyUniquelyNamedCases) {
    ASSERT_TRUE(load_error.empty()) << load_error;
    EXPECT_GE(all_cases.size(), 40u);
    std::set<std::string> names;
    for (const Case& c : all_cases) {
        EXPECT_TRUE(names.insert(c.name).second) << "duplicate case " << c.name;
        EXPECT_NE(c.exit_code, 0) << c.name;
        EXPECT_FALSE(c.message.empty()) << c.name;
        for (char ch : c.name) EXPECT_TRUE(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_') << c.name;
        if (!c.input.empty()) {
            EXPECT_TRUE(fs::exists(hostile_dir / c.input)) << c.name << ": " << c.input;
        }
    }
}

TEST(HostileTable, CoversEveryKind) {
    std::map<std::string, int> kinds;
    for (const Case& c : all_cases) ++kinds[c.kind];
    for (const char* k : {"image", "lights", "result", "manifest", "flags"}) EXPECT_GE(kinds[k], 5) << k;
    EXPECT_EQ(kinds.size(), 5u) << "kinds: image, lights, result, manifest, flags";
}

TEST(HostileTable, EveryFileInTheCorpusIsUsed) {
    std::set<std::string> used;
    for (const Case& c : all_cases)
        if (!c.input.empty()) used.insert(c.input);
    for (const auto& e : fs::directory_iterator(hostile_dir)) {
        const std::string name = e.path().filename().string();
        if (name == "cases.json") continue;
        EXPECT_TRUE(used.count(name)) << name << " is in testdata/hostile/ but no case uses it";
    }
}

TEST(HostileTable, TheCorpusStaysSmall) {
    std::uintmax_t bytes = 0;
    for (const auto& e : fs::directory_iterator(hostile_dir)) bytes += fs::file_size(e.path());
    EXPECT_LT(bytes, std::uintmax_t{512} << 10);
}

// Cases the table cannot express: a failure must be as good as a refusal.

// A direction whose squared length overflows or underflows a double is a direction, not [0, 0, 0].
TEST(HostileLights, ExtremeButValidDirectionsAreNotMistakenForZero) {
    test::TempDir dir;
    const std::string lights = dir.file("lights.json");
    std::ofstream(lights) << R"({ "format": "shprobe.lights/1", "lights": [)"
                          << R"({ "type": "directional", "direction": [0, -1e200, 0] },)"
                          << R"({ "type": "directional", "direction": [0, -1e-200, 0] } ] })";
    const test::ProcessResult r = run_shprobe({"bake", "--lights", lights, "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    // Two unit lights straight down: L1-1 (the y coefficient) = 2 · Y1-1(+y) = 2 · 0.488603.
    EXPECT_NEAR(j.at("radiance").at(1).at(0).get<double>(), 2 * 0.4886025119029199, 1e-12);
}

}  // namespace
}  // namespace shprobe
