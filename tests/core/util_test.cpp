// Percentile / StageTimer, atomic output files, COCO names.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/atomic_file.h"
#include "voom/core/coco.h"
#include "voom/core/error.h"
#include "voom/core/timing.h"

namespace voom {
namespace {

namespace fs = std::filesystem;

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> ListDir(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// ---- Percentile / StageTimer -------------------------------------------------------

TEST(Percentile, KnownValues) {
  EXPECT_EQ(Percentile({}, 0.5), 0.0);
  EXPECT_EQ(Percentile({7.0}, 0.0), 7.0);
  EXPECT_EQ(Percentile({7.0}, 0.9), 7.0);
  EXPECT_EQ(Percentile({3, 1, 2}, 0.5), 2.0);        // odd count: the middle value
  EXPECT_EQ(Percentile({4, 1, 3, 2}, 0.5), 2.5);     // even count: mean of the middle two
  EXPECT_EQ(Percentile({4, 1, 3, 2}, 0.0), 1.0);
  EXPECT_EQ(Percentile({4, 1, 3, 2}, 1.0), 4.0);
  // numpy.percentile([1..10], 90) = 9.1 (linear interpolation).
  EXPECT_NEAR(Percentile({10, 9, 8, 7, 6, 5, 4, 3, 2, 1}, 0.9), 9.1, 1e-12);
  EXPECT_NEAR(Percentile({0, 10}, 0.25), 2.5, 1e-12);
}

TEST(Percentile, OutOfRangeFractionsClampToTheExtremes) {
  EXPECT_EQ(Percentile({1, 2, 3}, -0.5), 1.0);
  EXPECT_EQ(Percentile({1, 2, 3}, 1.5), 3.0);
}

TEST(Percentile, PropertiesOnRandomSamples) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-100, 100);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<double> v(1 + rng() % 50);
    for (double& x : v) x = u(rng);
    std::vector<double> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(Percentile(v, 0.0), sorted.front());
    EXPECT_EQ(Percentile(v, 1.0), sorted.back());
    double last = -1e300;
    for (double f = 0; f <= 1.0; f += 0.05) {
      const double p = Percentile(v, f);
      EXPECT_GE(p, last);  // monotone in the fraction
      EXPECT_GE(p, sorted.front());
      EXPECT_LE(p, sorted.back());
      last = p;
    }
    // Exact order statistics at k / (n - 1).
    if (v.size() > 1) {
      const size_t k = rng() % v.size();
      EXPECT_NEAR(Percentile(v, double(k) / (v.size() - 1)), sorted[k], 1e-9);
    }
  }
}

TEST(StageTimer, SummariesPerStage) {
  StageTimer timer;
  for (int i = 1; i <= 10; ++i) timer.Add("orb", i);
  timer.Add("ba", 5.0);
  const auto s = timer.Summaries();
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.at("orb").count, 10u);
  EXPECT_DOUBLE_EQ(s.at("orb").median_ms, 5.5);
  EXPECT_NEAR(s.at("orb").p90_ms, 9.1, 1e-12);
  EXPECT_DOUBLE_EQ(s.at("orb").mean_ms, 5.5);
  EXPECT_DOUBLE_EQ(s.at("orb").total_ms, 55.0);
  EXPECT_EQ(s.at("ba").count, 1u);
  EXPECT_EQ(s.at("ba").median_ms, 5.0);
  EXPECT_EQ(s.at("ba").p90_ms, 5.0);
  EXPECT_TRUE(StageTimer().Summaries().empty());
}

TEST(StageTimer, ThreadSafe) {
  StageTimer timer;
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&timer, t] {
      for (int i = 0; i < 1000; ++i) timer.Add(t % 2 ? "a" : "b", 1.0);
    });
  }
  for (auto& th : threads) th.join();
  const auto s = timer.Summaries();
  EXPECT_EQ(s.at("a").count, 2000u);
  EXPECT_EQ(s.at("b").count, 2000u);
  EXPECT_DOUBLE_EQ(s.at("a").total_ms, 2000.0);
}

TEST(StageTimer, MillisecondsSinceIsNonNegativeAndGrows) {
  const auto start = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const double ms = MillisecondsSince(start);
  EXPECT_GE(ms, 5.0);
  EXPECT_LT(ms, 5000.0);
}

// ---- Atomic files ------------------------------------------------------------------

TEST(AtomicFile, WritesTheTargetAndLeavesNoTemporary) {
  const std::string dir = test::TempDir("atomic");
  const std::string path = dir + "/out.txt";
  WriteFileAtomically(path, [](std::ostream& out) { out << "hello\n"; });
  EXPECT_EQ(ReadText(path), "hello\n");
  WriteFileAtomically(path, [](std::ostream& out) { out << "replaced"; });
  EXPECT_EQ(ReadText(path), "replaced");
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"out.txt"});
  // Binary mode keeps bytes exactly.
  const std::string bytes("a\0b\r\n\xff", 6);
  WriteFileAtomically(dir + "/b.bin", [&](std::ostream& out) { out.write(bytes.data(), 6); }, true);
  EXPECT_EQ(ReadText(dir + "/b.bin"), bytes);
}

TEST(AtomicFile, ThrowingWriterLeavesTargetUntouchedAndNoTemporary) {
  const std::string dir = test::TempDir("atomic");
  const std::string path = dir + "/out.txt";
  WriteFileAtomically(path, [](std::ostream& out) { out << "original"; });
  EXPECT_THROW(WriteFileAtomically(path,
                                   [](std::ostream& out) {
                                     out << "half written...";
                                     throw std::runtime_error("writer failed");
                                   }),
               std::runtime_error);
  EXPECT_EQ(ReadText(path), "original");
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"out.txt"});
  // A new target that fails is never created.
  EXPECT_THROW(WriteFileAtomically(dir + "/new.txt", [](std::ostream&) { throw InputError("bad"); }),
               InputError);
  EXPECT_FALSE(fs::exists(dir + "/new.txt"));
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"out.txt"});
}

TEST(AtomicFile, StreamFailureIsAnOutputError) {
  const std::string dir = test::TempDir("atomic");
  const std::string path = dir + "/out.txt";
  WriteFileAtomically(path, [](std::ostream& out) { out << "original"; });
  EXPECT_THROW(WriteFileAtomically(path, [](std::ostream& out) { out.setstate(std::ios::badbit); }), OutputError);
  EXPECT_EQ(ReadText(path), "original");
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"out.txt"});
  // Unwritable location: OutputError naming the target.
  const std::string bad = dir + "/missing_dir/out.txt";
  try {
    WriteFileAtomically(bad, [](std::ostream& out) { out << "x"; });
    ADD_FAILURE() << "expected OutputError";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
}

TEST(AtomicPath, CommitRenamesOntoTheTarget) {
  const std::string dir = test::TempDir("atomic");
  const std::string target = dir + "/cloud.pcd";
  AtomicPath atomic(target);
  EXPECT_EQ(atomic.target(), target);
  EXPECT_NE(atomic.temp(), target);
  EXPECT_EQ(fs::path(atomic.temp()).extension(), ".pcd");  // writers that look at the extension
  EXPECT_EQ(fs::path(atomic.temp()).parent_path(), fs::path(dir));  // same file system: rename is atomic
  { std::ofstream(atomic.temp()) << "data"; }
  EXPECT_FALSE(fs::exists(target));
  atomic.Commit();
  EXPECT_EQ(ReadText(target), "data");
  EXPECT_FALSE(fs::exists(atomic.temp()));
}

TEST(AtomicPath, WithoutCommitTheTemporaryIsRemovedAndTargetUntouched) {
  const std::string dir = test::TempDir("atomic");
  const std::string target = dir + "/mesh.ply";
  { std::ofstream(target) << "old"; }
  std::string temp;
  {
    AtomicPath atomic(target);
    temp = atomic.temp();
    std::ofstream(atomic.temp()) << "partial";
    EXPECT_TRUE(fs::exists(temp));
  }
  EXPECT_FALSE(fs::exists(temp));
  EXPECT_EQ(ReadText(target), "old");
  // Also when leaving through an exception.
  try {
    AtomicPath atomic(target);
    temp = atomic.temp();
    std::ofstream(atomic.temp()) << "partial";
    throw std::runtime_error("exporter crashed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(fs::exists(temp));
  EXPECT_EQ(ReadText(target), "old");
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"mesh.ply"});
}

TEST(AtomicPath, CommitWithNothingWrittenFails) {
  const std::string dir = test::TempDir("atomic");
  AtomicPath atomic(dir + "/x.bt");
  EXPECT_THROW(atomic.Commit(), OutputError);
  EXPECT_FALSE(fs::exists(dir + "/x.bt"));
}

TEST(AtomicPath, TemporaryNamesAreUnique) {
  const std::string dir = test::TempDir("atomic");
  std::set<std::string> names;
  for (int i = 0; i < 100; ++i) names.insert(AtomicPath(dir + "/same.txt").temp());
  EXPECT_EQ(names.size(), 100u);
}

TEST(EnsureDirectory, CreatesParentsAndFailsClearly) {
  const std::string dir = test::TempDir("ensure");
  EnsureDirectory(dir + "/a/b/c");
  EXPECT_TRUE(fs::is_directory(dir + "/a/b/c"));
  EnsureDirectory(dir + "/a/b/c");  // idempotent
  { std::ofstream(dir + "/file") << "x"; }
  try {
    EnsureDirectory(dir + "/file/sub");
    ADD_FAILURE() << "expected OutputError";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/file/sub"), std::string::npos) << e.what();
  }
}

// ---- COCO ------------------------------------------------------------------------------

TEST(Coco, KnownIndices) {
  EXPECT_EQ(CocoName(0), "person");
  EXPECT_EQ(CocoName(39), "bottle");
  EXPECT_EQ(CocoName(41), "cup");
  EXPECT_EQ(CocoName(56), "chair");
  EXPECT_EQ(CocoName(62), "tv");
  EXPECT_EQ(CocoName(63), "laptop");
  EXPECT_EQ(CocoName(64), "mouse");
  EXPECT_EQ(CocoName(66), "keyboard");
  EXPECT_EQ(CocoName(67), "cell phone");
  EXPECT_EQ(CocoName(73), "book");
  EXPECT_EQ(CocoName(79), "toothbrush");
  EXPECT_EQ(CocoName(-1), "unknown");
  EXPECT_EQ(CocoName(80), "unknown");
  EXPECT_EQ(CocoIndex("tv"), 62);
  EXPECT_EQ(CocoIndex("dining table"), 60);
  EXPECT_EQ(CocoIndex("teddy bear"), 77);
  EXPECT_EQ(CocoIndex("unknown"), -1);
  EXPECT_EQ(CocoIndex("TV"), -1);
  EXPECT_EQ(CocoIndex(""), -1);
  EXPECT_EQ(kNumCocoCategories, 80);
}

TEST(Coco, AllEightyNamesAreDistinctAndRoundTrip) {
  std::set<std::string> names;
  for (int i = 0; i < kNumCocoCategories; ++i) {
    const std::string& name = CocoName(i);
    EXPECT_FALSE(name.empty()) << i;
    EXPECT_NE(name, "unknown") << i;
    EXPECT_EQ(CocoIndex(name), i) << name;
    names.insert(name);
  }
  EXPECT_EQ(names.size(), 80u);
}

}  // namespace
}  // namespace voom
