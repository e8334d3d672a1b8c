// voom: RGB-D object SLAM and map export. One binary, subcommands run / export /
// render / eval / synth / compare. Library errors arrive as voom::Error and leave as one message
// on stderr and a non-zero exit code.
#include <cstdio>
#include <exception>
#include <new>

#include <spdlog/cfg/env.h>
#include <spdlog/spdlog.h>

#include "cli/commands.h"
#include "voom/core/error.h"

int main(int argc, char** argv) {
  CLI::App app{"voom: RGB-D visual object odometry and mapping (VOOM) with map export", "voom"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "voom 0.1.0");
  voom::cli::CommandAction action;
  voom::cli::AddRunCommand(app, action);
  voom::cli::AddExportCommand(app, action);
  voom::cli::AddRenderCommand(app, action);
  voom::cli::AddEvalCommand(app, action);
  voom::cli::AddSynthCommand(app, action);
  voom::cli::AddCompareCommand(app, action);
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
