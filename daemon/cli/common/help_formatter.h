#pragma once

// How `microvol --help` lists options: CLI11's layout, with each --name / --no-name flag shown
// with its default ("--mirror,--no-mirror=on") rather than CLI11's "--mirror,--no-mirror{false}",
// which names the value the negated form sets and reads as though it were the default (and
// shows none).

#include <string>

#include <CLI/CLI.hpp>

namespace microvol::cli {

class HelpFormatter : public CLI::Formatter {
  public:
    std::string make_option_name(const CLI::Option* option, bool positional) const override;
    std::string make_option_opts(const CLI::Option* option) const override;
};

// The formatter on `app`; subcommands added afterwards take it over.
void useHelpFormatter(CLI::App& app);

}  // namespace microvol::cli
