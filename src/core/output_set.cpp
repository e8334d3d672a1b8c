// Output sets. Design (a write-ahead commit record, as databases and git's lock files do):
//   1. Every file of the set is written into a hidden staging folder inside the output
//      folder, DIR/.voom-staging.<pid>.<n>/ (same file system, so renames are atomic).
//   2. Commit, under an flock() of DIR (concurrent voom processes commit one at a time):
//      the commit record DIR/.voom-commit is written atomically (temporary + rename); it
//      names the staging folder, the files to move in and the old members to remove.
//      Writing it is the moment the new set replaces the old one.
//   3. The record is applied: one rename per file (each replaces its old file atomically),
//      removal of the members not staged, removal of the staging folder, then the record.
// A kill before step 2 leaves the previous set untouched (plus a staging folder); a kill
// after it leaves the record, and the next voom command writing a set into DIR, or
// reading an output from it (FinishPendingOutputs), applies it again before anything else
// (every step can be repeated), so the folder holds the new set. No single rename can
// swap several files in a folder that also holds the user's files, so the few renames
// of step 3 are the one window a kill can cut, and the record covers it. Staging folders and temporaries of dead processes are removed by the
// next set; a process counts as dead when its pid is gone or was reused by a process
// started after the file was last written. Only voom's own names are ever removed.
#include "voom/core/output_set.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"

namespace voom {

namespace fs = std::filesystem;

namespace output_set_internal {
void (*commit_step_hook)(int step) = nullptr;
}  // namespace output_set_internal

namespace {

constexpr const char* kRecordName = ".voom-commit";
constexpr const char* kRecordHeader = "voom output set 1";
constexpr const char* kStagingPrefix = ".voom-staging.";
constexpr const char* kProbeName = ".voom-probe";

std::atomic<int> g_counter{0};

void Step(int step) {
  if (output_set_internal::commit_step_hook != nullptr) output_set_internal::commit_step_hook(step);
}

// Seconds since the epoch at which `pid` started; -1 when unknown, -2 for a zombie (dead,
// not yet reaped by its parent).
double ProcessStartTime(long pid) {
  std::ifstream stat_file("/proc/" + std::to_string(pid) + "/stat");
  const std::string content((std::istreambuf_iterator<char>(stat_file)), std::istreambuf_iterator<char>());
  const size_t paren = content.rfind(')');  // the command name may hold spaces
  if (paren == std::string::npos) return -1;
  std::istringstream fields(content.substr(paren + 1));
  std::string field;
  for (int i = 3; i <= 22; ++i) {  // field 3: state; field 22: start time in clock ticks after boot
    if (!(fields >> field)) return -1;
    if (i == 3 && field == "Z") return -2;
  }
  std::ifstream proc_stat("/proc/stat");
  std::string key;
  long long boot = -1;
  while (proc_stat >> key && key != "btime") {
  }
  if (!(proc_stat >> boot)) return -1;
  return double(boot) + std::stod(field) / double(::sysconf(_SC_CLK_TCK));
}

// Whether the process `pid` that last wrote `path` may still be writing it.
bool OwnerAlive(long pid, const fs::path& path) {
  if (pid <= 0) return false;
  if (::kill(pid_t(pid), 0) != 0 && errno == ESRCH) return false;
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) return false;
  const double started = ProcessStartTime(pid);
  if (started == -2) return false;
  // A process started after the file was written is a reused pid (2 s for clock granularity).
  return started < 0 || started <= double(st.st_mtime) + 2.0;
}

// flock() on the folder: serialises the commits and clean-ups of concurrent voom processes;
// the kernel drops it when a process dies.
class FolderLock {
 public:
  explicit FolderLock(const std::string& dir) : fd_(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)) {
    if (fd_ < 0 || ::flock(fd_, LOCK_EX) != 0)
      throw OutputError(dir + ": cannot lock the output folder (" + std::strerror(errno) + ")");
  }
  ~FolderLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

 private:
  int fd_;
};

struct CommitRecord {
  std::string staging;             // folder name inside DIR
  std::vector<std::string> put;    // staging/name -> DIR/name
  std::vector<std::string> drop;   // DIR/name removed
};

void WriteRecord(const fs::path& dir, const CommitRecord& record) {
  WriteFileAtomically((dir / kRecordName).string(), [&](std::ostream& out) {
    out << kRecordHeader << "\nstaging " << record.staging << "\n";
    for (const auto& name : record.put) out << "put " << name << "\n";
    for (const auto& name : record.drop) out << "drop " << name << "\n";
  });
}

// Names must stay inside DIR: a crafted record must not move files elsewhere.
bool PlainName(const std::string& name) {
  return !name.empty() && name != "." && name != ".." && name.find('/') == std::string::npos;
}

CommitRecord ReadRecord(const fs::path& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line) || line != kRecordHeader)
    throw OutputError(path.string() + ": not a voom commit record; remove it if it is not voom's");
  CommitRecord record;
  while (std::getline(in, line)) {
    const size_t space = line.find(' ');
    const std::string key = line.substr(0, space);
    const std::string name = space == std::string::npos ? "" : line.substr(space + 1);
    if (!PlainName(name)) throw OutputError(path.string() + ": bad line '" + line + "'");
    if (key == "staging") record.staging = name;
    else if (key == "put") record.put.push_back(name);
    else if (key == "drop") record.drop.push_back(name);
    else throw OutputError(path.string() + ": bad line '" + line + "'");
  }
  if (record.staging.rfind(kStagingPrefix, 0) != 0)
    throw OutputError(path.string() + ": the record names no staging folder");
  return record;
}

// Step 3 of the design; every part may run again after a kill.
void ApplyRecord(const fs::path& dir, const CommitRecord& record) {
  const fs::path staging = dir / record.staging;
  int step = 1;
  std::error_code ec;
  for (const auto& name : record.put) {
    const fs::path from = staging / name;
    if (fs::exists(fs::symlink_status(from))) {
      fs::rename(from, dir / name, ec);
      if (ec) throw OutputError((dir / name).string() + ": cannot move the new output in (" + ec.message() + ")");
    }
    Step(step++);
  }
  for (const auto& name : record.drop) {
    if (fs::is_regular_file(fs::symlink_status(dir / name))) fs::remove(dir / name, ec);
    Step(step++);
  }
  fs::remove_all(staging, ec);
  Step(step++);
  fs::remove(dir / kRecordName, ec);
  if (ec) throw OutputError((dir / kRecordName).string() + ": cannot remove the commit record (" + ec.message() + ")");
}

// Finishes a commit a killed process left; removes staging folders of dead processes.
void Recover(const fs::path& dir) {
  const fs::path record = dir / kRecordName;
  if (fs::exists(fs::symlink_status(record))) ApplyRecord(dir, ReadRecord(record));
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(kStagingPrefix, 0) != 0 || !entry.is_directory(ec)) continue;
    const long pid = std::atol(name.c_str() + std::strlen(kStagingPrefix));
    if (!OwnerAlive(pid, entry.path())) fs::remove_all(entry.path(), ec);
  }
}

std::string Megabytes(std::uintmax_t bytes) { return std::to_string((bytes + 999999) / 1000000) + " MB"; }

}  // namespace

void CheckOutputFolder(const std::string& dir, std::uintmax_t needed_bytes) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw OutputError(dir + ": is not a folder (the outputs go into a folder)");
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw OutputError(dir + ": cannot create the output folder" + (ec ? " (" + ec.message() + ")" : ""));
  // A real write: permission bits say nothing for root or a read-only mount.
  const fs::path probe = fs::path(dir) / (std::string(kProbeName) + ".tmp" + std::to_string(::getpid()) + "_" +
                                          std::to_string(g_counter++));
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) throw OutputError(dir + ": cannot write into the output folder (" + std::strerror(errno) + ")");
  ::close(fd);
  ::unlink(probe.c_str());
  const fs::space_info space = fs::space(dir, ec);
  if (!ec && needed_bytes > 0 && space.available < needed_bytes)
    throw OutputError(dir + ": " + Megabytes(space.available) + " free, the outputs need about " +
                      Megabytes(needed_bytes));
}

size_t RemoveStrayTemporaries(const std::string& dir, const std::function<bool(const std::string&)>& is_output) {
  // AtomicPath's names: "." + stem + ".tmp" + pid + "_" + counter + extension.
  static const std::regex pattern(R"(\.(.+)\.tmp([0-9]+)_[0-9]+(\.[A-Za-z0-9]+)?)");
  size_t removed = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    std::smatch m;
    if (!std::regex_match(name, m, pattern) || !entry.is_regular_file(ec)) continue;
    const std::string target = m[1].str() + m[3].str();
    if (!is_output(target) || OwnerAlive(std::atol(m[2].str().c_str()), entry.path())) continue;
    if (fs::remove(entry.path(), ec)) ++removed;
  }
  return removed;
}

void FinishPendingOutputs(const std::string& output_file) {
  const fs::path dir = fs::path(output_file).parent_path();
  const fs::path record = (dir.empty() ? fs::path(".") : dir) / kRecordName;
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(record, ec))) return;
  FolderLock lock(record.parent_path().string());
  if (fs::exists(fs::symlink_status(record, ec))) ApplyRecord(record.parent_path(), ReadRecord(record));
}

OutputSet::OutputSet(std::string dir, std::vector<std::string> names, std::uintmax_t needed_bytes,
                     const std::vector<std::string>& other_outputs)
    : dir_(std::move(dir)), names_(std::move(names)) {
  std::error_code ec;
  created_dir_ = !fs::exists(dir_, ec);
  CheckOutputFolder(dir_, needed_bytes);
  for (const auto& name : names_) {
    const fs::path target = fs::path(dir_) / name;
    if (fs::is_directory(target, ec))
      throw OutputError(target.string() + ": is a folder where voom writes its output file " + name);
  }
  FolderLock lock(dir_);
  Recover(dir_);
  const auto listed = [](const std::vector<std::string>& list, const std::string& name) {
    return std::find(list.begin(), list.end(), name) != list.end();
  };
  RemoveStrayTemporaries(dir_, [&](const std::string& target) {
    return target == kRecordName || target == kProbeName || listed(names_, target) || listed(other_outputs, target);
  });
  staging_ = (fs::path(dir_) / (kStagingPrefix + std::to_string(::getpid()) + "." + std::to_string(g_counter++)))
                 .string();
  fs::create_directory(staging_, ec);
  if (ec) throw OutputError(staging_ + ": cannot create the staging folder (" + ec.message() + ")");
}

OutputSet::~OutputSet() {
  if (record_written_) return;  // the set is committed; the record finishes what an error cut short
  std::error_code ec;
  fs::remove_all(staging_, ec);
  if (created_dir_) fs::remove(dir_, ec);  // only when empty: a folder this run made and left unused
}

std::string OutputSet::Path(const std::string& name) const {
  if (std::find(names_.begin(), names_.end(), name) == names_.end())
    throw std::logic_error("OutputSet: " + name + " is not one of the set's names");
  return (fs::path(staging_) / name).string();
}

void OutputSet::Commit() {
  CommitRecord record;
  record.staging = fs::path(staging_).filename().string();
  for (const auto& name : names_) {
    (fs::exists(fs::path(staging_) / name) ? record.put : record.drop).push_back(name);
  }
  FolderLock lock(dir_);
  Recover(dir_);  // a set committed by a process killed since this one started
  WriteRecord(dir_, record);
  record_written_ = true;
  Step(0);
  ApplyRecord(dir_, record);
}

}  // namespace voom
