// Outputs as a set, through the binary: `voom run` and `voom export` killed with SIGKILL
// at many points leave the previous run's complete set or the new one, never a mix; the
// next run removes what the killed one left, and nothing of the user's; an unusable
// output folder is refused before any work.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/test_support.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using test::RunVoom;
using test::TempDir;

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Starts `voom <args>` as a child process (the shell execs it, so the pid is voom's).
pid_t SpawnVoom(const std::string& args) {
  const std::string command = "exec '" + test::VoomBinary() + "' " + args + " >/dev/null 2>&1";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

// Polls until `ready()` or the child's end; then kills it (if still running) and reaps it.
// Returns whether it was killed.
bool KillWhen(pid_t pid, const std::function<bool()>& ready) {
  int status = 0;
  while (!ready()) {
    if (::waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return WIFSIGNALED(status);
}

// The staging folder of a running set, or "" before it exists.
fs::path Staging(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.path().filename().string().rfind(".voom-staging.", 0) == 0) return e.path();
  }
  return {};
}

bool StagedFile(const fs::path& dir, const std::string& name) {
  const fs::path staging = Staging(dir);
  return !staging.empty() && fs::exists(staging / name);
}

std::vector<std::string> HiddenEntries(const fs::path& dir) {
  std::vector<std::string> hidden;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.path().filename().string()[0] == '.') hidden.push_back(e.path().string());
  }
  return hidden;
}

// A complete set of files in a reference folder, compared byte for byte.
struct FileSet {
  fs::path dir;
  std::vector<std::string> names;
  bool Matches(const fs::path& other) const {
    for (const auto& name : names) {
      if (!fs::exists(other / name) || Read(other / name) != Read(dir / name)) return false;
    }
    return true;
  }
};

// Which set `dir` holds: "old", "new" or a description of the mix.
std::string WhichSet(const fs::path& dir, const FileSet& old_set, const FileSet& new_set) {
  if (old_set.Matches(dir)) return "old";
  if (new_set.Matches(dir)) return "new";
  std::string mix = "mixed:";
  for (const auto& name : old_set.names) {
    const std::string content = Read(dir / name);
    mix += " " + name + (content == Read(old_set.dir / name)   ? "=old"
                         : content == Read(new_set.dir / name) ? "=new"
                                                               : "=?");
  }
  return mix;
}

void CopyInto(const fs::path& from, const fs::path& to) {
  fs::remove_all(to);
  fs::create_directories(to);
  fs::copy(from, to, fs::copy_options::recursive);
  std::ofstream(to / "notes.txt") << "the user's notes\n";
}

// The kill points: fixed delays, and the moments the set's files appear in its staging
// folder and its commit record appears.
std::vector<std::pair<std::string, std::function<bool()>>> KillPoints(const fs::path& dir,
                                                                       const std::vector<std::string>& staged) {
  std::vector<std::pair<std::string, std::function<bool()>>> points;
  for (int ms : {0, 30, 150}) {
    auto until = std::make_shared<std::chrono::steady_clock::time_point>();
    points.push_back({"after " + std::to_string(ms) + " ms", [until, ms] {
                        if (*until == std::chrono::steady_clock::time_point{})
                          *until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
                        return std::chrono::steady_clock::now() >= *until;
                      }});
  }
  points.push_back({"staging folder made", [dir] { return !Staging(dir).empty(); }});
  for (const auto& name : staged) {
    points.push_back({name + " staged", [dir, name] { return StagedFile(dir, name); }});
  }
  points.push_back({"commit record written", [dir] { return fs::exists(dir / ".voom-commit"); }});
  return points;
}

// Kills `voom <args>` at every point; the folder (a copy of old_set plus a file of the user's)
// holds the old or the new set each time, and after a complete run into it, only the new
// set and the user's file.
void KillAtEveryPoint(const std::string& args, const std::string& reader, const fs::path& victim,
                      const FileSet& old_set, const FileSet& new_set, const std::vector<std::string>& staged) {
  int killed = 0;
  for (const auto& [label, ready] : KillPoints(victim, staged)) {
    SCOPED_TRACE("killed at: " + label);
    CopyInto(old_set.dir, victim);
    const bool was_killed = KillWhen(SpawnVoom(args), ready);
    killed += was_killed;
    const std::string which = WhichSet(victim, old_set, new_set);
    std::printf("  %-28s %-14s -> %s%s\n", label.c_str(), was_killed ? "killed" : "(had finished)", which.c_str(),
                fs::exists(victim / ".voom-commit") ? " + commit record" : "");
    // A kill inside the few renames of a commit leaves the commit record, and any voom
    // command reading from the folder (here: `reader`) finishes the swap first; anything
    // else must be a whole set.
    if (fs::exists(victim / ".voom-commit")) {
      RunVoom(reader);
      EXPECT_FALSE(fs::exists(victim / ".voom-commit"));
      EXPECT_EQ(WhichSet(victim, old_set, new_set), "new");
    } else {
      EXPECT_TRUE(which == "old" || which == "new") << which;
    }
    EXPECT_EQ(Read(victim / "notes.txt"), "the user's notes\n");

    const auto r = RunVoom(args);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_EQ(WhichSet(victim, old_set, new_set), "new");
    EXPECT_EQ(HiddenEntries(victim), std::vector<std::string>{}) << "leftovers of the killed run";
    EXPECT_EQ(Read(victim / "notes.txt"), "the user's notes\n");
  }
  EXPECT_GT(killed, 0) << "no kill landed while voom was running";
}

// A short synthetic sequence and two runs of it (12 and 40 frames) as the old and new sets.
struct Fixture {
  std::string sequence;
  FileSet run_old, run_new;
};

const Fixture& Runs() {
  static const Fixture fixture = [] {
    Fixture f;
    const fs::path root = fs::path(test::BinaryDir()) / "test_tmp" / ("output_sets_" + std::to_string(::getpid()));
    fs::remove_all(root);
    f.sequence = (root / "seq").string();
    auto r = RunVoom("synth --out " + f.sequence + " --preset easy --frames 40 --width 320 --height 240 --seed 5");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    const std::vector<std::string> names = {"trajectory.txt", "keyframes.txt", "map.voom", "objects.json",
                                            "stats.json"};
    f.run_old = {root / "old", names};
    f.run_new = {root / "new", names};
    r = RunVoom("run --sequence " + f.sequence + " --sequential --max-frames 12 --out " + f.run_old.dir.string());
    EXPECT_EQ(r.exit_code, 0) << r.output;
    r = RunVoom("run --sequence " + f.sequence + " --sequential --out " + f.run_new.dir.string());
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return f;
  }();
  return fixture;
}

TEST(OutputSets, KilledRunLeavesTheOldSetOrTheNewOne) {
  const Fixture& f = Runs();
  // stats.json differs run to run (timing, run id): the new set is told by the other files,
  // the old one by all of them.
  const FileSet new_set{f.run_new.dir, {"trajectory.txt", "keyframes.txt", "map.voom", "objects.json"}};
  const fs::path victim = TempDir("victim");
  const std::string trajectory = (victim / "trajectory.txt").string();
  KillAtEveryPoint("run --sequence " + f.sequence + " --sequential --out " + victim.string(),
                   "eval --groundtruth " + trajectory + " --estimate " + trajectory + " --no-rpe", victim, f.run_old,
                   new_set, {"trajectory.txt", "map.voom", "stats.json"});
  EXPECT_EQ(nlohmann::json::parse(Read(victim / "stats.json"))["frames"], 40);
}

TEST(OutputSets, KilledExportLeavesTheOldSetOrTheNewOne) {
  const Fixture& f = Runs();
  const std::string what = " --what sparse,dense,ellipsoids --quiet";
  const fs::path root = TempDir("exports");
  const FileSet old_set{root / "old", {"sparse.pcd", "sparse.ply", "dense.pcd", "dense.ply", "ellipsoids.ply",
                                       "ellipsoids.obj", "ellipsoids.mtl"}};
  FileSet new_set = old_set;
  new_set.dir = root / "new";
  const std::string new_map = (f.run_new.dir / "map.voom").string();
  auto r = RunVoom("export --map " + (f.run_old.dir / "map.voom").string() + " --out " + old_set.dir.string() + what);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunVoom("export --map " + new_map + " --out " + new_set.dir.string() + what);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ASSERT_NE(Read(old_set.dir / "dense.ply"), Read(new_set.dir / "dense.ply"));
  const fs::path victim = root / "victim";
  const std::string sparse = (victim / "sparse.ply").string();
  KillAtEveryPoint("export --map " + new_map + " --out " + victim.string() + what,
                   "compare " + sparse + " " + sparse, victim, old_set, new_set,
                   {"sparse.pcd", "dense.ply", "ellipsoids.mtl"});
}

TEST(OutputSets, TemporariesOfKilledProcessesAreRemovedAndOthersKept) {
  const Fixture& f = Runs();
  const pid_t dead = ::fork();
  if (dead == 0) ::_exit(0);
  ::waitpid(dead, nullptr, 0);
  const std::string d = std::to_string(dead);

  // Export: a dead process's temporary and staging folder go; a file that only looks like
  // a temporary of a name voom does not write stays.
  const fs::path out = TempDir("export");
  std::ofstream(out / (".dense.tmp" + d + "_3.ply")) << "half a cloud";
  std::ofstream(out / (".mine.tmp" + d + "_3.ply")) << "the user's";
  fs::create_directories(out / (".voom-staging." + d + ".0"));
  std::ofstream(out / (".voom-staging." + d + ".0") / "sparse.ply") << "half";
  auto r = RunVoom("export --map " + (f.run_old.dir / "map.voom").string() + " --out " + out.string() +
                   " --what sparse --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(HiddenEntries(out), std::vector<std::string>{(out / (".mine.tmp" + d + "_3.ply")).string()});

  // Synth: image temporaries in rgb/ and depth/ (written one by one, not as a set).
  const fs::path seq = TempDir("synth");
  r = RunVoom("synth --out " + seq.string() + " --frames 2 --width 64 --height 48");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ofstream(seq / "rgb" / (".0.033333.tmp" + d + "_22.png")) << "half an image";
  std::ofstream(seq / (".rgb.tmp" + d + "_7.txt")) << "half a list";
  r = RunVoom("synth --out " + seq.string() + " --frames 2 --width 64 --height 48");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(HiddenEntries(seq), std::vector<std::string>{});
}

TEST(OutputSets, UnusableOutputFolderIsRefusedBeforeAnyWork) {
  const Fixture& f = Runs();
  const fs::path dir = TempDir("bad");
  std::ofstream(dir / "file") << "x";
  for (const fs::path& bad : {dir / "file", dir / "file" / "sub"}) {
    auto r = RunVoom("run --sequence " + f.sequence + " --out " + bad.string());
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find(bad.string()), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("voom run:"), std::string::npos) << "frames were processed first:\n" << r.output;
    r = RunVoom("export --map " + (f.run_old.dir / "map.voom").string() + " --out " + bad.string() + " --quiet");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find(bad.string()), std::string::npos) << r.output;
    r = RunVoom("synth --out " + bad.string() + " --frames 2 --width 64 --height 48");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find(bad.string()), std::string::npos) << r.output;
  }
  // A folder where an output file goes: named, and nothing else in the folder changes.
  const fs::path out = TempDir("out");
  fs::create_directories(out / "map.voom");
  auto r = RunVoom("run --sequence " + f.sequence + " --out " + out.string());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find((out / "map.voom").string()), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out / "trajectory.txt"));
  EXPECT_EQ(HiddenEntries(out), std::vector<std::string>{});
  if (::geteuid() != 0) {  // root writes anywhere
    const fs::path ro = TempDir("read_only");
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    r = RunVoom("run --sequence " + f.sequence + " --out " + ro.string());
    fs::permissions(ro, fs::perms::owner_all);
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("cannot write"), std::string::npos) << r.output;
  }
}

}  // namespace
}  // namespace voom
