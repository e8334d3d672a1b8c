// `voom run`: not built yet (see the issue tracker).
#include <cstdio>

#include "cli/commands.h"

namespace voom::cli {

void AddRunCommand(CLI::App& app, CommandAction& action) {
  CLI::App* sub = app.add_subcommand("run", "(not implemented yet)");
  sub->allow_extras();
  sub->callback([&action] {
    action = [] {
      std::fprintf(stderr, "voom run: not implemented yet\n");
      return 2;
    };
  });
}

}  // namespace voom::cli
