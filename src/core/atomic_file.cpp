#include "voom/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>

#include "voom/core/error.h"

namespace voom {

namespace fs = std::filesystem;

namespace {
std::string TempName(const std::string& target) {
  static std::atomic<int> counter{0};
  const fs::path p(target);
  const std::string stem = p.stem().string();
  const std::string tag = ".tmp" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
  return (p.parent_path() / ("." + stem + tag + p.extension().string())).string();
}
}  // namespace

void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write,
                         bool binary) {
  AtomicPath atomic(path);
  {
    std::ofstream out(atomic.temp(), binary ? std::ios::binary : std::ios::out);
    if (!out) throw OutputError(path + ": cannot open for writing");
    write(out);
    out.flush();
    if (!out) throw OutputError(path + ": write failed");
  }
  atomic.Commit();
}

AtomicPath::AtomicPath(std::string target) : target_(std::move(target)), temp_(TempName(target_)) {}

AtomicPath::~AtomicPath() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

void AtomicPath::Commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) throw OutputError(target_ + ": nothing was written");
  fs::rename(temp_, target_, ec);
  if (ec) throw OutputError(target_ + ": cannot rename the temporary file (" + ec.message() + ")");
  committed_ = true;
}

void EnsureDirectory(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw OutputError(dir + ": cannot create the directory");
}

}  // namespace voom
