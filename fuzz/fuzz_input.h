#pragma once
// Shared by the libFuzzer targets: the input as a file (the readers take paths), and the
// rule every target checks: a bad input may only end in a voom::Error (the CLI's exit 1);
// any other exception escapes and libFuzzer reports it as a crash.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace voom::fuzz {

// A folder of this process's own under the temporary directory, made once.
inline const std::string& WorkDir() {
  static const std::string dir = [] {
    const auto path = std::filesystem::temp_directory_path() / ("voom_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(path);
    return path.string();
  }();
  return dir;
}

// Writes bytes to WorkDir()/name and returns the path.
inline std::string WriteInput(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = WorkDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path;
}

}  // namespace voom::fuzz
