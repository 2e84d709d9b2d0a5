#include "commands.h"

int main(int argc, char** argv) { return shprobe::cli::run(argc, argv); }
