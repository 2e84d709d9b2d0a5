find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(shprobe_tests
  sh_test.cpp
  latlong_test.cpp
  projection_test.cpp
  image_source_test.cpp
  cli_test.cpp
  sha256_test.cpp
  cube_test.cpp
  layout_test.cpp
  lights_test.cpp
  disc_test.cpp
  batch_test.cpp
  exports_test.cpp
  result_reader_test.cpp
  compare_test.cpp
  pipeline_test.cpp
  fuzz_regressions_test.cpp
  ../fuzz/targets.cpp
  ../fuzz/targets.h

  support.cpp
  support.h
)
target_compile_options(shprobe_tests PRIVATE ${SHPROBE_WARNINGS} -Wno-conversion)
target_link_libraries(shprobe_tests PRIVATE shprobe::shprobe GTest::gtest_main
  OpenImageIO::OpenImageIO OpenEXR::OpenEXR Imath::Imath)
target_compile_definitions(shprobe_tests PRIVATE
  SHPROBE_BINARY="$<TARGET_FILE:shprobe>"
  SHPROBE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(shprobe_tests shprobe)
gtest_discover_tests(shprobe_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

add_executable(make_testdata make_testdata.cpp)
target_link_libraries(make_testdata PRIVATE shprobe::shprobe OpenImageIO::OpenImageIO)

# Golden results, end to end through the CLI: `bake ARGS --check testdata/golden/NAME.json` for each
# line of testdata/golden/cases.tsv (regenerated only by scripts/update-goldens.sh).
file(STRINGS ${PROJECT_SOURCE_DIR}/testdata/golden/cases.tsv golden_cases REGEX "^[^#]")
foreach(line IN LISTS golden_cases)
  string(REPLACE "\t" ";" fields "${line}")
  list(GET fields 0 name)
  list(GET fields 1 args)
  separate_arguments(args UNIX_COMMAND "${args}")
  add_test(NAME golden.${name}
    COMMAND shprobe bake ${args} --check testdata/golden/${name}.json
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endforeach()
# The engine exports of the sample sky, byte for byte.
add_test(NAME golden.exports
  COMMAND ${CMAKE_COMMAND} -DSHPROBE=$<TARGET_FILE:shprobe> -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/golden_exports -P ${CMAKE_CURRENT_SOURCE_DIR}/golden_exports.cmake)
