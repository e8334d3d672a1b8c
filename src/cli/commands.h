#pragma once
// Subcommands of the `voom` binary. Each Add*Command registers its options on `app`;
// when that subcommand is chosen on the command line, `action` is set to the function
// that runs it and returns the exit code.
#include <functional>

#include <CLI/CLI.hpp>

namespace voom::cli {

using CommandAction = std::function<int()>;

void AddRunCommand(CLI::App& app, CommandAction& action);
void AddExportCommand(CLI::App& app, CommandAction& action);
void AddRenderCommand(CLI::App& app, CommandAction& action);
void AddEvalCommand(CLI::App& app, CommandAction& action);
void AddSynthCommand(CLI::App& app, CommandAction& action);
void AddCompareCommand(CLI::App& app, CommandAction& action);

}  // namespace voom::cli
