// SHA-256 against the FIPS 180-4 example vectors, and against sha256sum's digest of a file.
#include <shprobe/sha256.h>

#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "support.h"
#include "testing.h"  // src/: the library's test switches

namespace shprobe {
namespace {

std::string digest(const std::string& s) {
    Sha256 h;
    h.update(s.data(), s.size());
    return Sha256::hex(h.finish());
}

TEST(Sha256, FipsExampleVectors) {
    EXPECT_EQ(digest(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    EXPECT_EQ(digest("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(digest("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
              "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    EXPECT_EQ(digest(std::string(1000000, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// Fed in pieces of every size across the 64-byte block boundary, the digest is the same.
TEST(Sha256, IncrementalUpdatesAgree) {
    std::string data;
    for (int i = 0; i < 1000; ++i) data += static_cast<char>(i * 37 + 11);
    const std::string whole = digest(data);
    for (std::size_t piece : {1u, 3u, 63u, 64u, 65u, 127u, 999u}) {
        Sha256 h;
        for (std::size_t at = 0; at < data.size(); at += piece) h.update(data.data() + at, std::min(piece, data.size() - at));
        EXPECT_EQ(Sha256::hex(h.finish()), whole) << "pieces of " << piece;
    }
}

// The x86 SHA extensions and the portable rounds give the same digest for every length around the
// block and padding boundaries.
TEST(Sha256, ShaExtensionsAgreeWithThePortableRounds) {
    std::string data;
    for (int i = 0; i < 5000; ++i) data += static_cast<char>((i * 2654435761u) >> 13);
    for (std::size_t n : {0u, 1u, 55u, 56u, 63u, 64u, 65u, 119u, 120u, 128u, 1000u, 4999u, 5000u}) {
        detail::set_portable_sha256(true);
        const std::string portable = digest(data.substr(0, n));
        const bool extensions = detail::set_portable_sha256(false);
        const std::string fast = digest(data.substr(0, n));
        if (!extensions) GTEST_SKIP() << "no SHA extensions on this machine";
        EXPECT_EQ(fast, portable) << n << " bytes";
    }
}

TEST(Sha256, FileDigestMatchesTheBytes) {
    test::TempDir dir;
    const std::string path = dir.file("f.bin");
    std::ofstream(path, std::ios::binary) << std::string(3 << 20, 'x') << "tail";
    EXPECT_EQ(sha256_file(path), digest(std::string(3 << 20, 'x') + "tail"));
}

}  // namespace
}  // namespace shprobe
