// `voom export`: not built yet (see the issue tracker).
#include <cstdio>

#include "cli/commands.h"

namespace voom::cli {

void AddExportCommand(CLI::App& app, CommandAction& action) {
  CLI::App* sub = app.add_subcommand("export", "(not implemented yet)");
  sub->allow_extras();
  sub->callback([&action] {
    action = [] {
      std::fprintf(stderr, "voom export: not implemented yet\n");
      return 2;
    };
  });
}

}  // namespace voom::cli
