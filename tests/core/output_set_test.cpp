// OutputSet: a command's files replace the previous set together; a process ended at
// every step of a commit leaves the old set or (after the next set's recovery) the new
// one; leftovers of dead processes are removed, nothing else is.
#include "voom/core/output_set.h"

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/error.h"

namespace voom {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kNames = {"a.txt", "b.bin", "c.json"};

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void Write(const fs::path& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// Every entry of the folder (recursively), name -> content ("<dir>" for folders).
std::map<std::string, std::string> Contents(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    out[fs::relative(e.path(), dir).string()] = e.is_directory() ? "<dir>" : Read(e.path());
  }
  return out;
}

// The previous set (a, b, c from run "old") and a file of the user's.
void WriteOldSet(const fs::path& dir) {
  fs::create_directories(dir);
  for (const auto& name : kNames) Write(dir / name, "old " + name);
  Write(dir / "notes.txt", "the user's");
}

const std::map<std::string, std::string> kOld = {
    {"a.txt", "old a.txt"}, {"b.bin", "old b.bin"}, {"c.json", "old c.json"}, {"notes.txt", "the user's"}};
// The new set has no c.json (an optional output this run did not make).
const std::map<std::string, std::string> kNew = {
    {"a.txt", "new a.txt"}, {"b.bin", "new b.bin"}, {"notes.txt", "the user's"}};

void WriteNewSet(OutputSet& set) {
  Write(set.Path("a.txt"), "new a.txt");
  Write(set.Path("b.bin"), "new b.bin");
}

// Runs `body` in a child process and waits for it: the child ends without unwinding, as
// a killed process would.
void InChild(const std::function<void()>& body) {
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    body();
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
}

int g_end_at_step = -1;
void EndAtStep(int step) {
  if (step == g_end_at_step) ::_exit(0);
}

TEST(OutputSet, CommitReplacesTheSetAndKeepsTheUsersFiles) {
  const fs::path dir = test::TempDir("out");
  WriteOldSet(dir);
  {
    OutputSet set(dir.string(), kNames);
    WriteNewSet(set);
    EXPECT_EQ(Contents(dir).size(), kOld.size() + 3);  // + the staging folder and its two files
    set.Commit();
  }
  EXPECT_EQ(Contents(dir), kNew);
}

TEST(OutputSet, WithoutCommitThePreviousSetStays) {
  const fs::path dir = test::TempDir("out");
  WriteOldSet(dir);
  {
    OutputSet set(dir.string(), kNames);
    WriteNewSet(set);
  }
  EXPECT_EQ(Contents(dir), kOld);
  // A folder the set created is removed again when nothing was committed.
  { OutputSet set((dir / "new").string(), kNames); }
  EXPECT_FALSE(fs::exists(dir / "new"));
}

TEST(OutputSet, EndedAtEveryStepLeavesTheOldSetOrTheNewOne) {
  // Steps: 0 = record written, 1..3 = the puts and the drop, 4 = staging removed; 5 never comes.
  for (int step = -1; step <= 5; ++step) {
    SCOPED_TRACE("ended at step " + std::to_string(step));
    const fs::path dir = test::TempDir("out_" + std::to_string(step + 1));
    WriteOldSet(dir);
    InChild([&] {
      OutputSet set(dir.string(), kNames);
      WriteNewSet(set);
      if (step < 0) ::_exit(0);  // killed before the commit
      g_end_at_step = step;
      output_set_internal::commit_step_hook = EndAtStep;
      set.Commit();
    });
    const bool committed = step >= 0;
    const auto visible = [&] {
      auto c = Contents(dir);
      for (auto it = c.begin(); it != c.end();) it = it->first[0] == '.' ? c.erase(it) : std::next(it);
      return c;
    }();
    // Before the renames the old set is untouched; only a cut in the renames mixes them,
    // and the record then says the new set won.
    const bool record = step >= 0 && step <= 4;
    EXPECT_EQ(fs::exists(dir / ".voom-commit"), record);
    if (step <= 0) {
      EXPECT_EQ(visible, kOld);
    } else if (step >= 4) {
      EXPECT_EQ(visible, kNew);
    }
    // The next set into the folder finishes or clears what the ended process left.
    { OutputSet next(dir.string(), kNames); }
    EXPECT_EQ(Contents(dir), committed ? kNew : kOld);
  }
}

TEST(OutputSet, InterleavedSetsInOneFolderCommitWholeAndTheLastWins) {
  const fs::path dir = test::TempDir("out");
  WriteOldSet(dir);
  OutputSet first(dir.string(), kNames);
  OutputSet second(dir.string(), kNames);  // a live set's staging folder is left alone
  WriteNewSet(first);
  for (const auto& name : kNames) Write(second.Path(name), "second " + name);
  second.Commit();
  EXPECT_EQ(Read(dir / "c.json"), "second c.json");
  first.Commit();
  EXPECT_EQ(Contents(dir), kNew);
}

TEST(OutputSet, RemovesTemporariesOfDeadProcessesOnly) {
  const fs::path dir = test::TempDir("out");
  WriteOldSet(dir);
  const pid_t dead = ::fork();  // a pid that has just ended
  if (dead == 0) ::_exit(0);
  ::waitpid(dead, nullptr, 0);
  const std::string d = std::to_string(dead), me = std::to_string(::getpid());
  Write(dir / (".a.tmp" + d + "_3.txt"), "killed");         // a dead voom's temporary: removed
  Write(dir / (".c.tmp" + me + "_4.json"), "in progress");  // a live one's: kept
  Write(dir / (".b.tmp" + me + "_5.bin"), "reused pid");     // written before this process started: removed
  fs::last_write_time(dir / (".b.tmp" + me + "_5.bin"), fs::file_time_type::clock::now() - std::chrono::hours(48));
  Write(dir / (".notes.tmp" + d + "_1.txt"), "not voom's name");  // kept
  fs::create_directories(dir / (".voom-staging." + d + ".0"));      // a dead voom's staging folder: removed
  Write(dir / (".voom-staging." + d + ".0") / "a.txt", "half");
  fs::create_directories(dir / (".voom-staging." + me + ".99"));    // a live one's: kept
  { OutputSet set(dir.string(), kNames); }
  auto expected = kOld;
  expected[".c.tmp" + me + "_4.json"] = "in progress";
  expected[".notes.tmp" + d + "_1.txt"] = "not voom's name";
  expected[".voom-staging." + me + ".99"] = "<dir>";
  EXPECT_EQ(Contents(dir), expected);
}

TEST(OutputSet, RefusesFoldersItCannotUse) {
  const fs::path dir = test::TempDir("out");
  Write(dir / "file", "x");
  for (const fs::path& bad : {dir / "file", dir / "file" / "sub"}) {
    try {
      OutputSet set(bad.string(), kNames);
      ADD_FAILURE() << bad << " accepted";
    } catch (const OutputError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
  }
  // A folder where an output file goes.
  fs::create_directories(dir / "b.bin");
  EXPECT_THROW(OutputSet(dir.string(), kNames), OutputError);
  // Far more than any disk holds.
  try {
    CheckOutputFolder(dir.string(), std::uintmax_t(1) << 62);
    ADD_FAILURE() << "no free-space error";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("free"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(dir.string()), std::string::npos) << e.what();
  }
  if (::geteuid() != 0) {  // root writes anywhere
    fs::create_directories(dir / "ro");
    fs::permissions(dir / "ro", fs::perms::owner_read | fs::perms::owner_exec);
    EXPECT_THROW(CheckOutputFolder((dir / "ro").string(), 0), OutputError);
    fs::permissions(dir / "ro", fs::perms::owner_all);
  }
}

}  // namespace
}  // namespace voom
