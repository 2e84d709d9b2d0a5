find_package(benchmark REQUIRED)

add_executable(bench_projection bench_projection.cpp)
target_link_libraries(bench_projection PRIVATE shprobe::shprobe benchmark::benchmark)
# src/testing.h: the switch that turns the cube geometry table off.
target_include_directories(bench_projection PRIVATE ${PROJECT_SOURCE_DIR}/src)

add_executable(bench_bake bench_bake.cpp)
target_link_libraries(bench_bake PRIVATE shprobe::shprobe OpenImageIO::OpenImageIO)

add_executable(bench_strategies bench_strategies.cpp)
target_link_libraries(bench_strategies PRIVATE shprobe::shprobe OpenImageIO::OpenImageIO)
target_compile_options(bench_strategies PRIVATE ${SHPROBE_WARNINGS} -Wno-conversion)
# The benchmark's own long-double reference against closed forms (a few seconds; no timing).
if(SHPROBE_BUILD_TESTS)
  add_test(NAME BenchStrategies.ReferenceSelfCheck COMMAND bench_strategies --self-check)
endif()
add_executable(bench_lights bench_lights.cpp)
target_link_libraries(bench_lights PRIVATE shprobe::shprobe benchmark::benchmark)
# The maps of bench/memory.sh, written a band at a time with OpenEXR (any size, little memory).
add_executable(make_sky_exr make_sky_exr.cpp)
target_link_libraries(make_sky_exr PRIVATE shprobe::shprobe OpenEXR::OpenEXR Imath::Imath)
# One environment in every layout (bench/layouts.sh, scripts/compare-builds.sh).
add_executable(make_layouts make_layouts.cpp)
target_link_libraries(make_layouts PRIVATE shprobe::shprobe OpenEXR::OpenEXR Imath::Imath OpenImageIO::OpenImageIO)
# The many-part OpenEXR and many-directory TIFF files of bench/structures.sh.
add_executable(make_structures make_structures.cpp ${PROJECT_SOURCE_DIR}/tests/structure_files.cpp)
target_link_libraries(make_structures PRIVATE OpenEXR::OpenEXR Imath::Imath OpenImageIO::OpenImageIO)
