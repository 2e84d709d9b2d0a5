// The program: builds the command line, dispatches to a command, and maps every error onto the
// exit-code contract (error.h), printed as one line on stderr.
#include "commands.h"
#include "terminal.h"

#include <shprobe/error.h>
#include <shprobe/output.h>
#include <shprobe/result.h>
#include <shprobe/version.h>

#include <algorithm>
#include <iostream>
#include <new>
#include <regex>
#include <sstream>

namespace shprobe::cli {

namespace {

// `text`'s words after `out` (whose last line is `used` columns wide), lines broken before `columns`
// and continued `indent` columns in.
std::string wrap_words(std::string out, const std::string& text, std::size_t used, std::size_t indent, std::size_t columns) {
    std::istringstream words(text);
    bool first = true;
    for (std::string word; words >> word; first = false) {
        if (!first && used + 1 + word.size() > columns) {
            out += "\n" + std::string(indent, ' ');
            used = indent;
        } else if (!first) {
            out += ' ';
            ++used;
        }
        out += word;
        used += word.size();
    }
    return out;
}

// Help with every description wrapped to `columns`, under the options' column.
class WrappingFormatter : public CLI::Formatter {
public:
    explicit WrappingFormatter(std::size_t columns) : columns_(columns) {}
    std::string make_option(const CLI::Option* opt, bool is_positional) const override {
        return row(make_option_name(opt, is_positional) + make_option_opts(opt), make_option_desc(opt));
    }
    std::string make_subcommand(const CLI::App* sub) const override { return row(sub->get_display_name(true), sub->get_description()); }
    std::string make_description(const CLI::App* app) const override {
        std::istringstream lines(CLI::Formatter::make_description(app));
        std::string out;
        for (std::string line; std::getline(lines, line);) out += wrap_words("", line, 0, 0, columns_) + "\n";
        return out;
    }

private:
    std::string row(const std::string& name, const std::string& description) const {
        const std::size_t indent = get_column_width();
        std::string out = "  " + name;
        if (description.empty()) return out + "\n";
        if (out.size() >= indent) out += "\n" + std::string(indent, ' ');
        else out += std::string(indent - out.size(), ' ');
        return wrap_words(out, description, indent, indent, columns_) + "\n";
    }
    std::size_t columns_;
};

std::size_t edit_distance(const std::string& a, const std::string& b) {
    std::vector<std::size_t> row(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t diagonal = row[0];
        row[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diagonal = up;
        }
    }
    return row[b.size()];
}

// "; did you mean X?" for the candidate nearest `given` within a few edits, else "".
std::string did_you_mean(const std::string& given, const std::vector<std::string>& candidates) {
    std::string best;
    std::size_t best_distance = std::max<std::size_t>(2, given.size() / 4) + 1;
    for (const std::string& c : candidates) {
        const std::size_t d = edit_distance(given, c);
        if (d < best_distance) {
            best = c;
            best_distance = d;
        }
    }
    return best.empty() ? "" : "; did you mean " + best + "?";
}

std::vector<std::string> long_flags(const CLI::App& app) {
    std::vector<std::string> flags;
    for (const CLI::Option* o : app.get_options())
        for (const std::string& name : o->get_lnames()) flags.push_back("--" + name);
    return flags;
}

// Numbers as the option table names them: an empty value is refused, not read as 0.
bool takes_a_number(const CLI::Option& o) {
    static const std::vector<std::string> numeric = {"N", "DEGREES", "EV", "K", "E", "A", "R"};
    return std::find(numeric.begin(), numeric.end(), o.get_type_name()) != numeric.end();
}

std::string number_kind(const std::string& type_name) { return type_name == "N" ? "a whole number" : "a number"; }

// CLI11's "Could not convert: --order = abc" as shprobe says it: "--order: expected a whole number
// (N), got "abc"". Other parse errors as CLI11 says them.
std::string parse_error_text(const CLI::App* command, const std::string& what) {
    std::smatch m;
    if (command && std::regex_match(what, m, std::regex(R"(Could not convert: (\S+) = ([\s\S]*))"))) {
        const CLI::Option* o = command->get_option_no_throw(m[1]);
        const std::string type = o ? o->get_type_name() : std::string();
        if (!type.empty())
            return m[1].str() + ": expected " + number_kind(type) + " (" + type + "), got " + quote(m[2].str()) + " (see shprobe " + command->get_name() +
                   " --help)";
    }
    return what + " (see shprobe --help)";
}

}  // namespace

int run(int argc, char** argv) {
    CLI::App app{"shprobe: prefilter HDR environment maps into spherical-harmonics irradiance.\n"
                 "Conventions, the result format and the exit codes are in shprobe(1).",
                 "shprobe"};
    app.formatter(std::make_shared<WrappingFormatter>(static_cast<std::size_t>(help_columns())));  // before the subcommands copy it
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
    for (CLI::App* sub : {bake_app, compare_app, render_app})
        for (CLI::Option* o : sub->get_options())
            if (takes_a_number(*o))
                o->check(CLI::Validator(
                    [type = o->get_type_name()](std::string& v) { return v.empty() ? "expected " + number_kind(type) + " (" + type + "), got an empty value" : std::string(); },
                    ""));
    if (argc <= 1) {
        std::cerr << "usage: shprobe bake MAP [-o OUT.json] [options]\n"
                     "       shprobe compare EXPECTED ACTUAL [options]\n"
                     "       shprobe render RESULT [-o OUT.exr] [--preview OUT.png] [options]\n"
                     "shprobe --help, shprobe COMMAND --help and shprobe(1) say more.\n";
        return static_cast<int>(ExitCode::usage);
    }

    auto is_command = [&](const std::string& name) {
        for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
            if (sub->check_name(name)) return true;
        return false;
    };
    if (argc > 1 && argv[1][0] != '-' && !is_command(argv[1])) {
        message("usage: unknown command " + quote(argv[1]) + did_you_mean(argv[1], {"bake", "compare", "render"}) +
                " (commands: bake, compare, render; see shprobe --help)");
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
    } catch (const CLI::ExtrasError& e) {
        // An unknown flag: named, with the nearest one the command has.
        const CLI::App* command = argc > 1 && is_command(argv[1]) ? app.get_subcommand(argv[1]) : &app;
        std::smatch m;
        const std::string what = e.what();
        if (std::regex_match(what, m, std::regex(R"(The following argument was not expected: (-\S*))"))) {
            const std::string given = m[1].str().substr(0, m[1].str().find('='));
            message("usage: " + (command == &app ? std::string() : command->get_name() + ": ") + "unknown option " + given +
                    did_you_mean(given, long_flags(*command)) + " (see shprobe " + (command == &app ? "" : command->get_name() + " ") + "--help)");
        } else {
            message("usage: " + what + " (see shprobe --help)");
        }
        return static_cast<int>(ExitCode::usage);
    } catch (const CLI::ParseError& e) {
        const CLI::App* command = argc > 1 && is_command(argv[1]) ? app.get_subcommand(argv[1]) : nullptr;
        message("usage: " + parse_error_text(command, e.what()));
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
