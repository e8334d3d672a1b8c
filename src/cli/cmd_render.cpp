// `voom render`: not built yet (see the issue tracker).
#include <cstdio>

#include "cli/commands.h"

namespace voom::cli {

void AddRenderCommand(CLI::App& app, CommandAction& action) {
  CLI::App* sub = app.add_subcommand("render", "(not implemented yet)");
  sub->allow_extras();
  sub->callback([&action] {
    action = [] {
      std::fprintf(stderr, "voom render: not implemented yet\n");
      return 2;
    };
  });
}

}  // namespace voom::cli
