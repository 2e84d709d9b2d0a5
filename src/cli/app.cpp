// The program: builds the command line, dispatches to a command, and maps every error onto the
// exit-code contract (error.h), printed as one line on stderr.
#include "commands.h"
#include "terminal.h"

#include <shprobe/error.h>
#include <shprobe/output.h>
#include <shprobe/result.h>
#include <shprobe/version.h>

#include <iostream>
#include <new>

namespace shprobe::cli {

int run(int argc, char** argv) {
    CLI::App app{"shprobe: prefilter HDR environment maps into spherical-harmonics irradiance.\n"
                 "Conventions, the result format and the exit codes are in shprobe(1).",
                 "shprobe"};
    app.set_version_flag("--version", std::string("shprobe ") + version);
    app.require_subcommand(1);
    BakeCommand bake_cmd;
    CLI::App* bake_app = app.add_subcommand("bake", "Project an environment map onto SH and write the coefficients as JSON");
    setup_bake(*bake_app, bake_cmd);
    CompareCommand compare_cmd;
    CLI::App* compare_app = app.add_subcommand(
        "compare", "Compare two results within a tolerance: exit 0 when they match, 5 when they differ (for CI against golden results)");
    setup_compare(*compare_app, compare_cmd);
    RenderCommand render_cmd;
    CLI::App* render_app = app.add_subcommand("render", "Write the irradiance map a saved result reconstructs, as OpenEXR");
    setup_render(*render_app, render_cmd);

    auto is_command = [&](const std::string& name) {
        for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
            if (sub->check_name(name)) return true;
        return false;
    };
    if (argc > 1 && argv[1][0] != '-' && !is_command(argv[1])) {
        message("usage: unknown command " + quote(argv[1]) + " (commands: bake, compare, render; see shprobe --help)");
        return static_cast<int>(ExitCode::usage);
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ValidationError& e) {
        // A value against its option's rule: the library's message (options.h), naming the option.
        message("usage: " + std::string(e.what()));
        return static_cast<int>(ExitCode::usage);
    } catch (const CLI::ParseError& e) {
        std::string what = e.what();
        message("usage: " + what + " (see shprobe --help)");
        return static_cast<int>(ExitCode::usage);
    }

    try {
        if (bake_app->parsed()) return run_bake(bake_cmd);
        if (compare_app->parsed()) return run_compare(compare_cmd);
        if (render_app->parsed()) return run_render(render_cmd);
        return static_cast<int>(ExitCode::usage);
    } catch (const Error& e) {
        message((e.code() == ExitCode::usage ? "usage: " : "") + std::string(e.what()));
        return static_cast<int>(e.code());
    } catch (const std::bad_alloc&) {
        message("internal: out of memory");
        return static_cast<int>(ExitCode::internal);
    } catch (const std::exception& e) {
        message(std::string("internal: ") + e.what());
        return static_cast<int>(ExitCode::internal);
    }
}

}  // namespace shprobe::cli
