#include "support/test_support.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>

namespace voom::test {

namespace fs = std::filesystem;

std::string DataDir() {
  const char* env = std::getenv("VOOM_DATA_DIR");
  std::string dir = (env && *env) ? env : VOOM_DEFAULT_DATA_DIR;
  return fs::is_directory(dir) ? dir : std::string();
}

std::string DataPath(const std::string& sub) {
  const std::string dir = DataDir();
  if (dir.empty()) return {};
  const fs::path p = fs::path(dir) / sub;
  return fs::exists(p) ? p.string() : std::string();
}

std::string SourceDir() { return VOOM_SOURCE_DIR; }
std::string BinaryDir() { return VOOM_BINARY_DIR; }

std::string VoomBinary() {
  const char* env = std::getenv("VOOM_BINARY");
  if (env && *env) return env;
  return (fs::path(BinaryDir()) / "voom").string();
}

std::string TempDir(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  // ctest runs tests as parallel processes: outside a test (suite set-up) the folder is
  // made unique per process.
  std::string tag = name + "_" + std::to_string(::getpid());
  if (info) tag = std::string(info->test_suite_name()) + "_" + info->name() + "_" + name;
  const fs::path dir = fs::path(BinaryDir()) / "test_tmp" / tag;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

CommandResult RunCommand(const std::string& command) {
  CommandResult result;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return result;
  std::array<char, 4096> buffer;
  size_t n;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) result.output.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

CommandResult RunVoom(const std::string& args) { return RunCommand("'" + VoomBinary() + "' " + args); }

std::string SharedSynthSequence(const std::string& args) {
  const std::string binary = VoomBinary();
  std::error_code ec;
  const auto size = fs::file_size(binary, ec);
  const auto mtime = fs::last_write_time(binary, ec).time_since_epoch().count();
  const std::string identity =
      binary + "\n" + std::to_string(size) + "\n" + std::to_string(mtime) + "\n" + args;
  char key[17];
  std::snprintf(key, sizeof key, "%016zx", std::hash<std::string>{}(identity));
  const fs::path root = fs::path(BinaryDir()) / "test_tmp" / "shared_synth";
  fs::create_directories(root);
  const fs::path dir = root / key;
  const int lock = ::open((dir.string() + ".lock").c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
  EXPECT_GE(lock, 0) << dir << ".lock";
  if (lock < 0) return {};
  while (::flock(lock, LOCK_EX) != 0 && errno == EINTR) {
  }
  bool ok = fs::is_directory(dir);  // only ever a complete sequence: renamed into place
  if (!ok) {
    const fs::path staging = root / (std::string(key) + ".staging." + std::to_string(::getpid()));
    fs::remove_all(staging);
    const auto r = RunVoom("synth --out '" + staging.string() + "' " + args);
    EXPECT_EQ(r.exit_code, 0) << "voom synth " << args << ":\n" << r.output;
    ok = r.exit_code == 0;
    if (ok) fs::rename(staging, dir);
    else fs::remove_all(staging);
  }
  ::flock(lock, LOCK_UN);
  ::close(lock);
  return ok ? dir.string() : std::string();
}

bool TimingAssertsEnabled() {
  const char* v = std::getenv("VOOM_TIMING_ASSERTS");
  return v != nullptr && std::string(v) == "1";
}

PinholeCamera Vga525Camera() {
  PinholeCamera c;
  c.fx = c.fy = 525;
  c.cx = 319.5;
  c.cy = 239.5;
  c.width = 640;
  c.height = 480;
  return c;
}

PinholeCamera Fr1Camera() {
  PinholeCamera c;
  c.fx = 517.306408;
  c.fy = 516.469215;
  c.cx = 318.643040;
  c.cy = 255.313989;
  c.k1 = 0.262383;
  c.k2 = -0.953104;
  c.p1 = -0.005358;
  c.p2 = 0.002628;
  c.k3 = 1.163314;
  c.width = 640;
  c.height = 480;
  return c;
}

}  // namespace voom::test
