find_package(benchmark REQUIRED)

add_executable(bench_projection bench_projection.cpp)
target_link_libraries(bench_projection PRIVATE shprobe::shprobe benchmark::benchmark)

add_executable(bench_bake bench_bake.cpp)
target_link_libraries(bench_bake PRIVATE shprobe::shprobe OpenImageIO::OpenImageIO)

# The maps of bench/memory.sh, written a band at a time with OpenEXR (any size, little memory).
add_executable(make_sky_exr make_sky_exr.cpp)
target_link_libraries(make_sky_exr PRIVATE shprobe::shprobe OpenEXR::OpenEXR Imath::Imath)
