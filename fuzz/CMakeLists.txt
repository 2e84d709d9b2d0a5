# libFuzzer targets (SHPROBE_FUZZ=ON, clang only): one executable per function of targets.h, linked
# with -fsanitize=fuzzer,address,undefined. scripts/fuzz.sh builds and runs them.
set(SHPROBE_FUZZ_TARGETS lights result manifest image)

add_library(shprobe_fuzz_targets STATIC targets.cpp targets.h)
target_compile_options(shprobe_fuzz_targets PRIVATE ${SHPROBE_WARNINGS})
target_link_libraries(shprobe_fuzz_targets PUBLIC shprobe::shprobe)

add_custom_target(shprobe_fuzzers)
foreach(name IN LISTS SHPROBE_FUZZ_TARGETS)
  add_executable(fuzz_${name} main.cpp)
  target_compile_definitions(fuzz_${name} PRIVATE SHPROBE_FUZZ_TARGET=fuzz_${name})
  target_compile_options(fuzz_${name} PRIVATE ${SHPROBE_WARNINGS})
  target_link_libraries(fuzz_${name} PRIVATE shprobe_fuzz_targets)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(shprobe_fuzzers fuzz_${name})
endforeach()
