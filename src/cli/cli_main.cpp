// The main of `voom` and of voom-export (see commands.h): library errors arrive as voom::Error
// and leave as one message on stderr and a non-zero exit code.
#include <cstdio>
#include <exception>
#include <new>

#include <spdlog/cfg/env.h>
#include <spdlog/spdlog.h>

#include "cli/commands.h"
#include "voom/core/error.h"

namespace voom::cli {

int RunCommandLine(int argc, char** argv, void (*add_commands)(CLI::App&, CommandAction&, int, char**)) {
  CLI::App app{"voom: RGB-D visual object odometry and mapping (VOOM) with map export", "voom"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "voom 0.1.0");
  CommandAction action;
  add_commands(app, action, argc, argv);
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  spdlog::cfg::load_env_levels();  // SPDLOG_LEVEL=debug shows per-frame tracking details
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    // A usage error (CLI11's message names the option) exits 1 like every other input error.
    std::fprintf(stderr, "voom: error: %s\nRun with --help for more information.\n", e.what());
    return 1;
  }
  if (!action) return 0;
  try {
    return action();
  } catch (const voom::InternalError& e) {
    std::fprintf(stderr, "voom: internal error: %s\n", e.what());
    return 3;
  } catch (const voom::Error& e) {
    std::fprintf(stderr, "voom: error: %s\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "voom: error: out of memory\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "voom: internal error: %s\n", e.what());
    return 3;
  }
}

}  // namespace voom::cli
