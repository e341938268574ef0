#include "daemon/cli/common/help_formatter.h"

#include <memory>

namespace microvol::cli {

std::string HelpFormatter::make_option_name(const CLI::Option* option, bool positional) const {
    std::string name = CLI::Formatter::make_option_name(option, positional);
    // Drop the "{value}" CLI11 appends to a name that sets a value of its own (--no-name).
    for (auto open = name.find('{'); open != std::string::npos; open = name.find('{')) {
        const auto close = name.find('}', open);
        name.erase(open, close == std::string::npos ? std::string::npos : close - open + 1);
    }
    return name;
}

std::string HelpFormatter::make_option_opts(const CLI::Option* option) const {
    std::string opts = CLI::Formatter::make_option_opts(option);
    // A flag with a default (the parameter tables' --name / --no-name): on or off, not the
    // bool's spelling.
    const std::string& value = option->get_default_str();
    if (option->get_expected_min() == 0 && (value == "true" || value == "false")) {
        const std::string shown = "=" + value;
        if (const auto at = opts.find(shown); at != std::string::npos) {
            opts.replace(at, shown.size(), value == "true" ? "=on" : "=off");
        } else {
            opts.insert(0, value == "true" ? "=on" : "=off");
        }
    }
    return opts;
}

void useHelpFormatter(CLI::App& app) {
    app.formatter(std::make_shared<HelpFormatter>());
}

}  // namespace microvol::cli
