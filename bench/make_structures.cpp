// Writes the files of bench/structures.sh: many OpenEXR parts or many TIFF directories, each a 2x1
// float image (tests/structure_files.h).
//   make_structures exr-parts OUT.exr N
//   make_structures tiff-subimages OUT.tif N
#include "../tests/structure_files.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>

int main(int argc, char** argv) {
    const int n = argc == 4 ? std::atoi(argv[3]) : 0;
    if (n <= 0 || (std::strcmp(argv[1], "exr-parts") != 0 && std::strcmp(argv[1], "tiff-subimages") != 0)) {
        std::fprintf(stderr, "usage: make_structures {exr-parts|tiff-subimages} OUT N\n");
        return 2;
    }
    try {
        if (std::strcmp(argv[1], "exr-parts") == 0)
            shprobe::test::write_exr_parts(argv[2], n);
        else
            shprobe::test::write_tiff_subimages(argv[2], n);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_structures: %s\n", e.what());
        return 1;
    }
    return 0;
}
