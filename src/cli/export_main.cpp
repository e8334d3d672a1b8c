// voom-export: `voom export` and `voom compare`, the commands that link PCL, Open3D and
// OctoMap; `voom` hands them over to this executable (commands.h).
#include "cli/commands.h"

namespace {

void AddCommands(CLI::App& app, voom::cli::CommandAction& action, int, char**) {
  voom::cli::AddExportCommand(app, action);
  voom::cli::AddCompareCommand(app, action);
}

}  // namespace

int main(int argc, char** argv) { return voom::cli::RunCommandLine(argc, argv, AddCommands); }
