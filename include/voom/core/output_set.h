#pragma once
// A command's output files as one set: they replace the previous set in the output
// folder together or not at all, also when the process is killed (kill -9) at any
// moment. The design is described in src/core/output_set.cpp.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace voom {

// Checks, before any work, that `dir` is a folder voom can write into (created when
// missing) with roughly `needed_bytes` free. Throws OutputError naming the folder.
void CheckOutputFolder(const std::string& dir, std::uintmax_t needed_bytes);

// Removes the hidden temporaries (".<stem>.tmp<pid>_<n><ext>", see AtomicPath) that a
// killed voom process left in `dir`, for targets `is_output(target name)` accepts.
// Temporaries of a live process are kept. Returns how many were removed.
size_t RemoveStrayTemporaries(const std::string& dir, const std::function<bool(const std::string&)>& is_output);

// For commands reading one of voom's outputs (a map, a trajectory): completes a set a
// killed voom had committed into the file's folder (a no-op, one stat(), when there is
// none), so they never read a half-swapped set. Throws OutputError when it cannot.
void FinishPendingOutputs(const std::string& output_file);

class OutputSet {
 public:
  // `names`: the file names of the set (in `dir`, no sub-folders). Checks the folder
  // (CheckOutputFolder), completes a set a killed voom had committed, removes what killed
  // voom processes left there (staging folders; temporaries of `names` and of
  // `other_outputs`, the command's files outside this set), and makes the staging folder.
  OutputSet(std::string dir, std::vector<std::string> names, std::uintmax_t needed_bytes = 0,
            const std::vector<std::string>& other_outputs = {});
  // Without Commit(): removes the staging folder; the previous set stays as it was.
  ~OutputSet();
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;

  // Where to write `name` (one of the set's names) before Commit().
  std::string Path(const std::string& name) const;
  // The staging folder itself, for writers that take a folder.
  const std::string& staging_dir() const { return staging_; }
  const std::string& dir() const { return dir_; }

  // Swaps the set in: afterwards `dir` holds the staged files, and names of the set
  // that were not staged (e.g. an optional snapshot) are gone. Throws OutputError; once
  // the commit record is written, the next set into `dir` completes this one.
  void Commit();

 private:
  std::string dir_;
  std::vector<std::string> names_;
  std::string staging_;
  bool created_dir_ = false;
  bool record_written_ = false;
};

namespace output_set_internal {
// Test seam: called with the step number (0 = commit record written, 1.. = each rename
// or removal after it) while a commit is applied; tests end the process there.
extern void (*commit_step_hook)(int step);
}  // namespace output_set_internal

}  // namespace voom
