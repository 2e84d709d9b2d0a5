// The libFuzzer entry point of one target; fuzz/CMakeLists.txt compiles it once per target with
// SHPROBE_FUZZ_TARGET naming the function of targets.h.
#include "targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    return shprobe::fuzz::SHPROBE_FUZZ_TARGET(data, size);
}
