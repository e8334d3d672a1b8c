#pragma once
// Outputs are never left half-written: write to a temporary name beside the target,
// then rename over it (atomic on POSIX file systems).
#include <functional>
#include <ostream>
#include <string>

namespace voom {

// Streams into `path` through `write`; on any exception the temporary is removed and
// the target is untouched. Throws OutputError when the file cannot be written.
void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write,
                         bool binary = false);

// For writers that need a file name (PCL, OctoMap, OpenCV): hands out a temporary
// path; Commit() renames it onto the target; the destructor removes it otherwise.
class AtomicPath {
 public:
  explicit AtomicPath(std::string target);
  ~AtomicPath();
  AtomicPath(const AtomicPath&) = delete;
  AtomicPath& operator=(const AtomicPath&) = delete;

  // The temporary file name; keeps the target's extension (some writers look at it).
  const std::string& temp() const { return temp_; }
  const std::string& target() const { return target_; }
  void Commit();

 private:
  std::string target_;
  std::string temp_;
  bool committed_ = false;
};

// Creates a directory (and parents); throws OutputError naming it on failure.
void EnsureDirectory(const std::string& dir);

}  // namespace voom
