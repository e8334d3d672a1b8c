// `voom export` / `voom compare` hand over to voom-export (see commands.h).
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "cli/commands.h"

#ifndef VOOM_LIBEXEC_FROM_BIN
#define VOOM_LIBEXEC_FROM_BIN "../libexec/voom"
#endif

namespace voom::cli {
namespace {

namespace fs = std::filesystem;

constexpr const char* kExportBinary = "voom-export";

bool IsForwarded(const std::string& name) { return name == "export" || name == "compare"; }

// Beside this executable (the build tree), else where the install puts it.
std::string ExportBinaryPath(const char* argv0) {
  std::error_code error;
  fs::path self = fs::read_symlink("/proc/self/exe", error);
  if (error) self = fs::absolute(argv0 ? argv0 : "", error);
  const fs::path dir = self.parent_path();
  for (const fs::path& candidate : {dir / kExportBinary, dir / VOOM_LIBEXEC_FROM_BIN / kExportBinary}) {
    if (access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return {};
}

// argv[0] as given, then `name` and its arguments. Returns only when the exec failed.
int ExecExportBinary(const char* argv0, const std::string& name, const std::vector<std::string>& arguments) {
  const std::string path = ExportBinaryPath(argv0);
  if (path.empty()) {
    std::fprintf(stderr, "voom: error: `voom %s` runs %s, which is not beside %s nor in its %s folder\n",
                 name.c_str(), kExportBinary, argv0 ? argv0 : "voom", VOOM_LIBEXEC_FROM_BIN);
    return 1;
  }
  std::vector<std::string> storage;
  storage.push_back(argv0 ? argv0 : "voom");
  storage.push_back(name);
  storage.insert(storage.end(), arguments.begin(), arguments.end());
  std::vector<char*> exec_argv;
  for (std::string& s : storage) exec_argv.push_back(s.data());
  exec_argv.push_back(nullptr);
  std::fflush(nullptr);
  execv(path.c_str(), exec_argv.data());
  std::fprintf(stderr, "voom: error: cannot run %s: %s\n", path.c_str(), std::strerror(errno));
  return 1;
}

}  // namespace

bool ForwardToExportBinary(int argc, char** argv, int* exit_code) {
  if (argc < 2 || !IsForwarded(argv[1])) return false;
  *exit_code = ExecExportBinary(argv[0], argv[1], std::vector<std::string>(argv + 2, argv + argc));
  return true;
}

void AddForwardedCommand(CLI::App& app, CommandAction& action, const char* name, int argc, char** argv) {
  const char* argv0 = argc > 0 ? argv[0] : nullptr;
  const std::string command = name;
  // Listed in `voom --help`; reached only when the command is not argv[1] (main forwards that
  // before parsing): everything after it goes to voom-export unparsed.
  CLI::App* sub = app.add_subcommand(command, command == "export" ? kExportDescription : kCompareDescription);
  sub->prefix_command();
  sub->set_help_flag();
  sub->callback([sub, &action, argv0, command] {
    const std::vector<std::string> rest = sub->remaining();
    action = [argv0, command, rest] { return ExecExportBinary(argv0, command, rest); };
  });
}

}  // namespace voom::cli
