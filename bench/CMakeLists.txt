find_package(benchmark REQUIRED)

add_executable(bench_projection bench_projection.cpp)
target_link_libraries(bench_projection PRIVATE shprobe::shprobe benchmark::benchmark)

add_executable(bench_bake bench_bake.cpp)
target_link_libraries(bench_bake PRIVATE shprobe::shprobe OpenImageIO::OpenImageIO)

add_executable(bench_lights bench_lights.cpp)
target_link_libraries(bench_lights PRIVATE shprobe::shprobe benchmark::benchmark)
