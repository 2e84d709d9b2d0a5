// `shprobe compare EXPECTED ACTUAL`.
#include "commands.h"

#include <shprobe/compare.h>
#include <shprobe/error.h>
#include <shprobe/result_reader.h>

#include <iostream>
#include <sstream>

namespace shprobe::cli {

void setup_compare(CLI::App& app, CompareCommand& cmd) {
    app.add_option("expected", cmd.expected, "The expected result (a golden shprobe.sh/1 file)")->type_name("EXPECTED")->required();
    app.add_option("actual", cmd.actual, "The result to check against it")->type_name("ACTUAL")->required();
    setup_comparison_flags(app, cmd.flags, false);
    app.add_flag("--json", cmd.json, "Write the comparison as shprobe.compare/1 JSON instead of a table");
    app.add_flag("-q,--quiet", cmd.quiet, "Print nothing; the exit status says it all");
}

int run_compare(CompareCommand& cmd) {
    const CompareOptions options = resolve_comparison_flags(cmd.flags);
    const ResultDocument expected = read_result(cmd.expected);
    const ResultDocument actual = read_result(cmd.actual);
    const Comparison c = compare(expected, actual, options);
    if (!cmd.quiet) {
        if (cmd.json)
            std::cout << to_json(c).dump(2) << "\n";
        else
            std::cout << to_table(c);
        std::cout.flush();
    }
    return static_cast<int>(c.match ? ExitCode::success : ExitCode::comparison_failed);
}

}  // namespace shprobe::cli
