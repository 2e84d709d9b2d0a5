// Every fuzz target (fuzz/targets.h) replayed over its seeds and over the inputs that once broke it
// (testdata/fuzz-regressions/<target>/, where scripts/fuzz.sh puts a crasher): each must return
// normally — shprobe::Error caught inside, nothing else thrown — under the plain build and under
// ASan + UBSan (scripts/test-sanitized.sh).
#include "../fuzz/targets.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace shprobe {
namespace {

namespace fs = std::filesystem;

const fs::path source_dir = SHPROBE_SOURCE_DIR;

// Regular files directly in `dir` whose name passes `keep`, sorted (a stable order for messages).
std::vector<fs::path> files_in(const fs::path& dir, bool (*keep)(const std::string&) = nullptr) {
    std::vector<fs::path> out;
    if (!fs::is_directory(dir)) return out;
    for (const auto& e : fs::directory_iterator(dir)) {
        const std::string name = e.path().filename().string();
        if (e.is_regular_file() && name != "README.md" && (!keep || keep(name))) out.push_back(e.path());
    }
    std::sort(out.begin(), out.end());
    return out;
}

bool json_file(const std::string& name) { return name.size() > 5 && name.substr(name.size() - 5) == ".json"; }
bool lights_file(const std::string& name) { return name.rfind("lights_", 0) == 0 && json_file(name); }
bool exr_file(const std::string& name) { return name.size() > 4 && name.substr(name.size() - 4) == ".exr"; }

// The seed corpus of a target, as scripts/fuzz.sh assembles it: fuzz/seeds/<target>/ and the
// matching files of testdata/.
std::vector<fs::path> seeds(const std::string& target) {
    std::vector<fs::path> out = files_in(source_dir / "fuzz" / "seeds" / target);
    std::vector<fs::path> more;
    if (target == "lights") more = files_in(source_dir / "testdata", lights_file);
    if (target == "result") more = files_in(source_dir / "testdata" / "golden", json_file);
    if (target == "image") more = files_in(source_dir / "testdata", exr_file);
    out.insert(out.end(), more.begin(), more.end());
    return out;
}

std::vector<fs::path> regressions(const std::string& target) {
    return files_in(source_dir / "testdata" / "fuzz-regressions" / target);
}

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void replay(const fuzz::Target& target, const std::vector<fs::path>& files) {
    for (const fs::path& f : files) {
        SCOPED_TRACE(f.string());
        const std::vector<std::uint8_t> bytes = read_bytes(f);
        int status = -1;
        EXPECT_NO_THROW(status = target.run(bytes.data(), bytes.size()));
        EXPECT_EQ(status, 0);
    }
}

class FuzzRegressions : public testing::TestWithParam<fuzz::Target> {};

TEST_P(FuzzRegressions, ReplaysEveryRegression) {
    const std::vector<fs::path> files = regressions(GetParam().name);
    // Each target keeps at least one hostile input, so this test always exercises it.
    ASSERT_FALSE(files.empty()) << "no files in testdata/fuzz-regressions/" << GetParam().name;
    replay(GetParam(), files);
}

TEST_P(FuzzRegressions, ReplaysTheSeedCorpus) {
    const std::vector<fs::path> files = seeds(GetParam().name);
    ASSERT_FALSE(files.empty()) << "no seeds for " << GetParam().name;
    replay(GetParam(), files);
}

TEST(FuzzRegressions, EmptyAndOneByteInputs) {
    const std::uint8_t byte = 0;
    for (const fuzz::Target& t : fuzz::targets) {
        SCOPED_TRACE(t.name);
        EXPECT_NO_THROW(t.run(nullptr, 0));
        EXPECT_NO_THROW(t.run(&byte, 1));
    }
}

INSTANTIATE_TEST_SUITE_P(Fuzz, FuzzRegressions, testing::ValuesIn(fuzz::targets),
                         [](const testing::TestParamInfo<fuzz::Target>& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace shprobe
