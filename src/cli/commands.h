// shprobe's command line: one options struct plus a setup/run pair per subcommand.
#pragma once

#include <shprobe/bake.h>

#include <CLI/CLI.hpp>

#include <string>

namespace shprobe::cli {

struct Verbosity {
    bool quiet = false;
    int verbose = 0;
};

struct BakeCommand {
    BakeOptions bake;
    std::string output = "-";
    std::string nonfinite = "error";
    std::string up = "y";
    std::string layout = "auto";
    std::vector<std::string> face_rotate, face_flip;
    std::string face_names;
    std::string lights;
    std::string importance_weights;
    bool no_truncation_estimate = false;
    Verbosity verbosity;
};

void setup_bake(CLI::App& app, BakeCommand& cmd);
int run_bake(BakeCommand& cmd);

// Runs the whole program: parses argv, dispatches, maps every error onto the exit-code contract and
// prints it as one line on stderr. Returns the exit status.
int run(int argc, char** argv);

}  // namespace shprobe::cli
