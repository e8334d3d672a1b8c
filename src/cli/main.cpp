// voom: RGB-D object SLAM and map export. One command, subcommands run / export / render /
// eval / synth / compare; export and compare run in voom-export (commands.h says why).
#include "cli/commands.h"

namespace {

void AddCommands(CLI::App& app, voom::cli::CommandAction& action, int argc, char** argv) {
  voom::cli::AddRunCommand(app, action);
  voom::cli::AddForwardedCommand(app, action, "export", argc, argv);
  voom::cli::AddRenderCommand(app, action);
  voom::cli::AddEvalCommand(app, action);
  voom::cli::AddSynthCommand(app, action);
  voom::cli::AddForwardedCommand(app, action, "compare", argc, argv);
}

}  // namespace

int main(int argc, char** argv) {
  int exit_code = 0;
  if (voom::cli::ForwardToExportBinary(argc, argv, &exit_code)) return exit_code;
  return voom::cli::RunCommandLine(argc, argv, AddCommands);
}
