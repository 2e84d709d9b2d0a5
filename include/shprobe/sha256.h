// shprobe — SHA-256 (FIPS 180-4), for the content hash recorded in every result: the same digest
// `sha256sum FILE` prints, so a pipeline can check which bytes a result was baked from.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <stop_token>
#include <string>

namespace shprobe {

class Sha256 {
public:
    Sha256();
    void update(const void* data, std::size_t size);
    std::array<std::uint8_t, 32> finish();
    static std::string hex(const std::array<std::uint8_t, 32>& digest);

private:
    void compress(const std::uint8_t* block);
    void compress_blocks(const std::uint8_t* blocks, std::size_t count);  // the SHA extensions where the CPU has them
    std::array<std::uint32_t, 8> state_;
    std::array<std::uint8_t, 64> buffer_{};
    std::size_t buffered_ = 0;
    std::uint64_t length_ = 0;
};

// The lowercase hex SHA-256 of a file's bytes. Throws Error(bad_input) naming the file on failure.
std::string sha256_file(const std::string& path);
// The same, given up as soon as a stop is requested (between 1 MiB reads): then "". For a hash taken
// beside other work, so that a failure of that work early in a huge file is not kept waiting.
std::string sha256_file(const std::string& path, const std::stop_token& stop);

}  // namespace shprobe
