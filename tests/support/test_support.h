#pragma once
// Shared test helpers: the real-data folder, the voom binary, temporary folders and
// running the CLI.
#include <string>

#include <gtest/gtest.h>

#include "voom/core/camera.h"

namespace voom::test {

// TUM RGB-D freiburg1 (as in the shared camera.yaml and config/tum1.yaml).
PinholeCamera Fr1Camera();
// 640 x 480, f = 525 px, principal point at the image centre (TUM's default intrinsics), no
// distortion.
PinholeCamera Vga525Camera();

// VOOM_DATA_DIR, else ../shared/data beside the repository; empty when absent.
std::string DataDir();
// DataDir()/sub when it exists, else empty.
std::string DataPath(const std::string& sub);
std::string SourceDir();
std::string BinaryDir();
// Path of the built `voom` binary (env VOOM_BINARY, else BinaryDir()/voom).
std::string VoomBinary();
// A fresh empty folder under the build tree, unique per test.
std::string TempDir(const std::string& name);

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};
// Runs a shell command and captures its output.
CommandResult RunCommand(const std::string& command);
// Runs `voom <args>`.
CommandResult RunVoom(const std::string& args);
// The folder of `voom synth --out DIR <args>`, made once for all the test processes that ask
// for the same arguments (ctest runs each test as its own process) and only read by them:
// voom synth's output depends on its arguments alone (SynthCli.SameSeedSameBytesWhateverTheThreads).
// Keyed by the arguments and the voom binary (path, size, modification time), so a rebuilt
// binary makes its own; made by the first process under a lock file, written under a
// temporary name and renamed. A failed synth is a test failure (with its output) and gives "".
std::string SharedSynthSequence(const std::string& args);
// Wall-clock and CPU-time bounds are checked only with VOOM_TIMING_ASSERTS=1 (a benchmark
// run on a quiet machine): on a shared machine they fail for reasons that are not the code's.
// The timing tests always print their figures.
bool TimingAssertsEnabled();

// True in a -DVOOM_SANITIZE=address build (the test and the `voom` it runs are built alike):
// memory bounds on a child process allow for ASan's shadow memory and quarantine there.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif
#else
constexpr bool kAddressSanitizer = false;
#endif

}  // namespace voom::test

// Skips the test with a clear message when the shared real data is not present.
#define VOOM_REQUIRE_DATA(sub)                                                                   \
  std::string voom_data_path_##__LINE__ = ::voom::test::DataPath(sub);                           \
  if (voom_data_path_##__LINE__.empty()) {                                                       \
    GTEST_SKIP() << "real data '" << (sub) << "' not found (set VOOM_DATA_DIR to the shared data " \
                 << "folder); skipping";                                                         \
  }
