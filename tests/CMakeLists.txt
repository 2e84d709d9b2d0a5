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
