// README.md's examples, run by the test suite, so a documented command cannot drift from the
// code. Every `voom ...` line of a fenced block in README.md (comments after " #" stripped,
// "\" continuation lines joined) must appear in one of the tables below, and every table
// entry must appear in README.md; any other line of a fenced block must be in
// kNotVoomCommands. Each command runs from a scratch folder (the documented relative paths
// such as out/synth and gt_from_est.txt land there), with /tmp/ moved under it and the
// README's placeholders (DIR, GT, EST, ...) replaced by files of the run; its check then
// asserts the figures it prints or the files it writes against the README's figures.
//
// Some commands get a few arguments appended (`budget`) so the whole test stays short:
// those generate or process a lower-resolution / shorter version of the documented data;
// the documented figures of the full runs are tested where the README says they are.
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "support/test_support.h"
#include "voom/io/trajectory.h"

namespace voom {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------
// Reading README.md

// Every line of a fenced block, comments stripped and continuation lines joined, in order.
// Blocks fenced with a language other than a shell's (```cpp, ```cmake, ```text) are source
// code or drawings, not commands, and are left out (examples/ holds the tested program).
std::vector<std::string> ReadmeBlockLines() {
  std::ifstream in(test::SourceDir() + "/README.md");
  EXPECT_TRUE(in.good()) << "README.md not found in " << test::SourceDir();
  std::vector<std::string> lines;
  std::string line, pending;
  bool in_block = false, commands = true;
  while (std::getline(in, line)) {
    if (line.rfind("```", 0) == 0) {
      in_block = !in_block;
      const std::string language = line.substr(3);
      commands = language.empty() || language == "sh" || language == "bash";
      continue;
    }
    if (!in_block || !commands) continue;
    const auto hash = line.find(" #");
    if (hash != std::string::npos) line = line.substr(0, hash);
    while (!line.empty() && line.back() == ' ') line.pop_back();
    const bool continued = !line.empty() && line.back() == '\\';
    if (continued) line.pop_back();
    // A continuation line's indentation is layout, not part of the command.
    if (!pending.empty()) line.erase(0, line.find_first_not_of(' '));
    pending += line;
    if (!continued) {
      if (!pending.empty()) lines.push_back(pending);
      pending.clear();
    }
  }
  return lines;
}

// The fenced-block lines that are not `voom` commands, and why they are not run here.
const std::set<std::string> kNotVoomCommands = {
    "scripts/demo.sh",  // installs packages and builds: what the whole test suite stands on
    "scripts/test.sh",  // runs this test suite
    // Installing and packaging: tests/install/consumer_test.cmake installs into a temporary prefix
    // and builds examples/run_sequence against it (the cpack and apt lines are not run by tests:
    // they write into the build folder / the system).
    "cmake --install build --prefix /opt/voom",
    "(cd build && cpack -G DEB)",
    "apt install ./build/voom_0.1.0_amd64.deb ./build/voom-dev_0.1.0_amd64.deb",
    "cmake -S examples/run_sequence -B build-example -DCMAKE_PREFIX_PATH=/opt/voom",
    // The Python module imported from the build tree (tests/python/, run by ctest with this
    // PYTHONPATH) and from an installed prefix (tests/install/consumer_test.cmake).
    "PYTHONPATH=build/python /usr/bin/python3 -c \"import voom\"",
    "PYTHONPATH=/opt/voom/lib/python3/dist-packages /usr/bin/python3 -c \"import voom\"",
};

std::vector<std::string> ReadmeVoomCommands() {
  std::vector<std::string> commands;
  for (const std::string& line : ReadmeBlockLines())
    if (line.rfind("voom ", 0) == 0) commands.push_back(line);
  return commands;
}

// ---------------------------------------------------------------------------------------
// Running a documented command

// Replaces whole words only: GT is not part of GT_OBJECTS, DIR not part of DIRS.
std::string ReplaceWord(std::string text, const std::string& word, const std::string& by) {
  auto is_word = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; };
  for (size_t at = text.find(word); at != std::string::npos; at = text.find(word, at)) {
    const bool starts = at == 0 || !is_word(text[at - 1]);
    const bool ends = at + word.size() == text.size() || !is_word(text[at + word.size()]);
    if (starts && ends) {
      text.replace(at, word.size(), by);
      at += by.size();
    } else {
      at += word.size();
    }
  }
  return text;
}

// The scratch folder the commands run in and what the README's placeholders stand for there.
struct Workspace {
  std::string root;
  std::vector<std::pair<std::string, std::string>> placeholders;  // applied in order

  std::string Path(const std::string& relative) const { return root + "/" + relative; }

  // The documented command as it runs here: `cd ROOT && 'build/voom' ...`.
  std::string Expand(const std::string& documented, const std::string& budget) const {
    std::string command = documented.substr(std::string("voom ").size());
    for (size_t at = command.find("/tmp/"); at != std::string::npos; at = command.find("/tmp/", at + 4))
      command.erase(at, 1);  // /tmp/synth -> tmp/synth, under ROOT
    for (const auto& [word, value] : placeholders) command = ReplaceWord(command, word, value);
    if (!budget.empty()) {
      // Appended to the voom command, before any `&& ...` that follows it.
      const auto chained = command.find(" && ");
      command.insert(chained == std::string::npos ? command.size() : chained, " " + budget);
    }
    return "cd '" + root + "' && '" + test::VoomBinary() + "' " + command;
  }
};

using Check = std::function<void(const Workspace&, const test::CommandResult&)>;

using Setup = std::function<void(const Workspace&)>;

struct Example {
  Example(std::string command, std::string budget, Check check, Setup setup = {})
      : command(std::move(command)), budget(std::move(budget)), check(std::move(check)), setup(std::move(setup)) {}
  std::string command;  // exactly as in README.md
  std::string budget;   // appended to keep the test short ("" = run as documented)
  Check check;
  Setup setup;  // makes the inputs a user brings (golden files)
};

// Runs the examples in the table's order; a failing command stops the run (the next ones
// need its outputs).
void RunExamples(const Workspace& ws, const std::vector<Example>& examples) {
  for (const Example& e : examples) {
    SCOPED_TRACE("README: " + e.command + (e.budget.empty() ? "" : "   [+ " + e.budget + "]"));
    if (e.setup) e.setup(ws);
    const auto seconds_since = [](auto start) {
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    const auto start = std::chrono::steady_clock::now();
    const test::CommandResult r = test::RunCommand("(" + ws.Expand(e.command, e.budget) + ")");
    const double run_seconds = seconds_since(start);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const auto check_start = std::chrono::steady_clock::now();
    if (e.check) e.check(ws, r);
    std::printf("%6.1f s + check %4.1f s  %s\n", run_seconds, seconds_since(check_start), e.command.c_str());
    if (::testing::Test::HasFatalFailure()) return;
  }
}

// ---------------------------------------------------------------------------------------
// Reading what the commands print and write

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return nlohmann::json::parse(in);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The number captured by the first group of `pattern` in `text`; NaN (and a failure) if absent.
double Figure(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(pattern))) {
    ADD_FAILURE() << "'" << pattern << "' not in:\n" << text;
    return std::nan("");
  }
  return std::stod(m[1].str());
}

size_t CountLines(const std::string& path, const std::string& prefix = "") {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  size_t n = 0;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#' && line.rfind(prefix, 0) == 0) ++n;
  return n;
}

struct PlyHeader {
  std::string format;
  long vertices = -1, faces = 0;
  std::vector<std::string> vertex_properties;
};

PlyHeader ReadPlyHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  PlyHeader h;
  std::string line, element;
  if (!std::getline(in, line) || line != "ply") {
    ADD_FAILURE() << path << ": not a PLY file";
    return h;
  }
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "format") words >> h.format;
    if (keyword == "element") {
      long count = 0;
      words >> element >> count;
      if (element == "vertex") h.vertices = count;
      if (element == "face") h.faces = count;
    }
    if (keyword == "property" && element == "vertex") {
      std::string type, name;
      words >> type >> name;
      h.vertex_properties.push_back(name);
    }
  }
  EXPECT_EQ(line, "end_header") << path;
  return h;
}

long PcdPoints(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("POINTS ", 0) == 0) return std::stol(line.substr(7));
  ADD_FAILURE() << path << ": no POINTS line";
  return -1;
}

// Mean squared Sobel gradient of an image's grey levels.
double GradientEnergy(const std::string& png) {
  cv::Mat grey = cv::imread(png, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(grey.empty()) << png;
  cv::Mat gx, gy;
  cv::Sobel(grey, gx, CV_64F, 1, 0);
  cv::Sobel(grey, gy, CV_64F, 0, 1);
  return cv::mean(gx.mul(gx) + gy.mul(gy))[0];
}

void ExpectPng(const std::string& path, int width, int height) {
  const cv::Mat image = cv::imread(path);
  ASSERT_FALSE(image.empty()) << path;
  EXPECT_EQ(image.cols, width) << path;
  EXPECT_EQ(image.rows, height) << path;
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(grey < 200), 500) << path << " shows almost nothing";
}

// A synthetic sequence of `frames` frames from `preset` and `seed` with the documented files.
void ExpectSequence(const std::string& dir, size_t frames, const std::string& preset, int seed) {
  EXPECT_EQ(CountLines(dir + "/associations.txt"), frames) << dir;
  EXPECT_EQ(CountLines(dir + "/rgb.txt"), frames) << dir;
  EXPECT_EQ(ReadTumTrajectory(dir + "/groundtruth.txt").size(), frames) << dir;
  EXPECT_NE(ReadText(dir + "/rgb.txt").find("preset " + preset + ", seed " + std::to_string(seed)),
            std::string::npos)
      << dir;
  EXPECT_EQ(ReadJson(dir + "/objects_gt.json")["objects"].size(), 12u) << dir;
  EXPECT_GT(ReadPlyHeader(dir + "/scene_gt_seen.ply").faces, 0) << dir;
  EXPECT_TRUE(fs::exists(dir + "/camera.yaml") && fs::exists(dir + "/detections.json")) << dir;
}

double Duration(const std::string& dir) {
  const auto gt = ReadTumTrajectory(dir + "/groundtruth.txt");
  return gt.empty() ? 0 : gt.back().timestamp - gt.front().timestamp;
}

// The "rgb" or "depth" image of frame i (associations.txt order).
std::string FrameFile(const std::string& dir, size_t i, const std::string& kind = "rgb") {
  std::ifstream in(dir + "/associations.txt");
  std::string t1, rgb, t2, depth;
  for (size_t k = 0; k <= i; ++k) in >> t1 >> rgb >> t2 >> depth;
  return dir + "/" + (kind == "rgb" ? rgb : depth);
}

nlohmann::json EvalJson(const Workspace& ws, const std::string& args) {
  const auto r = test::RunCommand("cd '" + ws.root + "' && '" + test::VoomBinary() + "' eval " + args + " --json");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(r.output);
}

// ---------------------------------------------------------------------------------------
// The synthetic examples (README: "Synthetic easy preset" and the voom compare table)

// The figures of the README's "Synthetic easy preset" paragraph, with their tolerance.
constexpr double kEasyAteRmse = 0.0009, kEasyAteTolerance = 0.0003;  // 0.9 mm
constexpr int kEasyKeyframes = 16, kEasyObjects = 11, kEasyGtObjects = 12;
constexpr double kEasyCentreError = 0.005, kEasyCentreTolerance = 0.002;  // 0.5 cm
constexpr double kEasyIou = 0.63, kEasyIouTolerance = 0.03;

// Generating the lower-resolution, lower-rate version of a preset: the same path over the
// preset's duration, 16x fewer pixels.
const std::string kSmallSynth = "--width 160 --height 120";
const std::string kShortSynth = kSmallSynth + " --fps 2";
// The variants of the documented run on the first 60 frames (the full run is the first one).
const std::string kShortRun = "--max-frames 60";

void CheckRunStats(const Workspace& ws, const std::string& out, int frames) {
  const auto stats = ReadJson(ws.Path(out + "/stats.json"));
  EXPECT_EQ(stats["frames"], frames);
  EXPECT_EQ(stats["lost_frames"], 0);
  EXPECT_EQ(ReadTumTrajectory(ws.Path(out + "/trajectory.txt")).size(), size_t(frames));
  const auto eval = EvalJson(ws, "--groundtruth tmp/synth/groundtruth.txt --estimate " + out + "/trajectory.txt --no-rpe");
  EXPECT_LT(eval["ate"]["rmse"].get<double>(), 0.005) << out;
}

std::vector<Example> SyntheticExamples() {
  return {
      // --- voom synth
      {"voom synth --out /tmp/synth --preset easy", "",
       [](const Workspace& ws, const test::CommandResult&) {
         ExpectSequence(ws.Path("tmp/synth"), 300, "easy", 1);
         EXPECT_NEAR(Duration(ws.Path("tmp/synth")), 10.0, 0.05);  // "~10 s"
         const cv::Mat depth = cv::imread(FrameFile(ws.Path("tmp/synth"), 0, "depth"), cv::IMREAD_UNCHANGED);
         EXPECT_EQ(depth.type(), CV_16UC1);  // 16-bit depth
         EXPECT_EQ(depth.cols, 640);
         EXPECT_EQ(depth.rows, 480);
         // Every primitive's surface (flat faces coarse) and the part some frame sees (finely cut).
         EXPECT_GT(ReadPlyHeader(ws.Path("tmp/synth/scene_gt.ply")).faces, 10000);
         EXPECT_GT(ReadPlyHeader(ws.Path("tmp/synth/scene_gt_seen.ply")).faces, 10000);
       }},
      {"voom synth --out /tmp/hard --preset hard --seed 3", kShortSynth,
       [](const Workspace& ws, const test::CommandResult&) {
         ExpectSequence(ws.Path("tmp/hard"), 60, "hard", 3);  // 30 s at 2 frames/s: "longer"
       }},
      {"voom synth --out /tmp/s --frames 60 --class-flip 0.2 --miss-rate 0.1", kSmallSynth,
       [](const Workspace& ws, const test::CommandResult&) {
         ExpectSequence(ws.Path("tmp/s"), 60, "easy", 1);
         EXPECT_EQ(ReadJson(ws.Path("tmp/s/detections.json")).size(), 60u);
       }},
      {"voom synth --out /tmp/c --preset hard --class-flip 0.2 --class-flip-run 30", kShortSynth,
       [](const Workspace& ws, const test::CommandResult&) { ExpectSequence(ws.Path("tmp/c"), 60, "hard", 1); }},
      {"voom synth --out /tmp/r --preset revisit --seed 2", kShortSynth,
       [](const Workspace& ws, const test::CommandResult&) {
         ExpectSequence(ws.Path("tmp/r"), 48, "revisit", 2);  // 24 s
       }},
      {"voom synth --out /tmp/rs --preset revisit --seed 2 --texture-loss", kShortSynth,
       [](const Workspace& ws, const test::CommandResult&) {
         ExpectSequence(ws.Path("tmp/rs"), 48, "revisit", 2);
         // Frame i is at t = i / 2 s. Before the desk is back (18.5 s) the two sequences are
         // the same images; once the texture is gone (from 19.5 s) the room is nearly flat.
         EXPECT_EQ(ReadText(FrameFile(ws.Path("tmp/r"), 30)), ReadText(FrameFile(ws.Path("tmp/rs"), 30)));
         const double plain = GradientEnergy(FrameFile(ws.Path("tmp/r"), 44));
         const double starved = GradientEnergy(FrameFile(ws.Path("tmp/rs"), 44));
         EXPECT_LT(starved, 0.5 * plain) << "t = 22 s: gradient energy " << starved << " against " << plain;
       }},

      {"voom synth --out /tmp/rsh --preset revisit --readout 0.02", kShortSynth,
       [](const Workspace& ws, const test::CommandResult&) {
         ExpectSequence(ws.Path("tmp/rsh"), 48, "revisit", 1);
         // The camera file tells the tracker the readout it was rendered with.
         EXPECT_NE(ReadText(ws.Path("tmp/rsh/camera.yaml")).find("Tracking.rollingShutterReadout: 0.02\n"),
                   std::string::npos);
       }},

      // --- voom run (the full easy run: the README's figures)
      {"voom run --sequence /tmp/synth --out out/synth --sequential", "",
       [](const Workspace& ws, const test::CommandResult&) {
         CheckRunStats(ws, "out/synth", 300);
         const auto stats = ReadJson(ws.Path("out/synth/stats.json"));
         EXPECT_NEAR(stats["keyframes"].get<int>(), kEasyKeyframes, 2);
         EXPECT_EQ(stats["objects"].get<int>(), kEasyObjects);
         for (const std::string file : {"trajectory.txt", "keyframes.txt", "map.voom", "objects.json", "stats.json"})
           EXPECT_TRUE(fs::exists(ws.Path("out/synth/" + file))) << file;
         EXPECT_EQ(ReadTumTrajectory(ws.Path("out/synth/keyframes.txt")).size(), stats["keyframes"].get<size_t>());
         EXPECT_EQ(ReadJson(ws.Path("out/synth/objects.json"))["objects"].size(), size_t(kEasyObjects));
       }},
      {"voom run --sequence /tmp/synth --out out/live --free-mapping", kShortRun,
       [](const Workspace& ws, const test::CommandResult&) { CheckRunStats(ws, "out/live", 60); }},

      // --- voom eval
      {"voom eval --groundtruth GT --estimate EST --align sim3 --rpe-delta 10f --json", "",
       [](const Workspace&, const test::CommandResult& r) {
         const auto j = nlohmann::json::parse(r.output);
         EXPECT_EQ(j["align"], "sim3");
         EXPECT_NEAR(j["ate"]["rmse"].get<double>(), kEasyAteRmse, kEasyAteTolerance);
         EXPECT_EQ(j["ate"]["pairs"].get<int>(), 300);
         EXPECT_EQ(j["rpe"]["delta"].get<double>(), 10);
         EXPECT_EQ(j["rpe"]["unit"], "f");
         EXPECT_GT(j["rpe"]["pairs"].get<int>(), 280);
         EXPECT_LT(j["rpe"]["trans_rmse"].get<double>(), 0.005);
       }},
      {"voom eval --groundtruth /tmp/synth/groundtruth.txt --estimate out/synth/trajectory.txt --objects-gt "
       "/tmp/synth/objects_gt.json --objects out/synth/objects.json",
       "",
       [](const Workspace&, const test::CommandResult& r) {
         // The figures as printed.
         EXPECT_NEAR(Figure(r.output, R"(absolute_translational_error.rmse\s+([0-9.]+) m)"), kEasyAteRmse,
                     kEasyAteTolerance);
         EXPECT_NE(r.output.find("objects aligned to the ground truth by the trajectory alignment"),
                   std::string::npos);
         EXPECT_EQ(Figure(r.output, R"(ground-truth objects\s+(\d+))"), kEasyGtObjects);
         EXPECT_EQ(Figure(r.output, R"(matched\s+(\d+))"), kEasyObjects);
         EXPECT_EQ(Figure(r.output, R"(matched\s+\d+ \(same category (\d+)\))"), kEasyObjects);
         EXPECT_NEAR(Figure(r.output, R"(mean centre error\s+([0-9.]+) m)"), kEasyCentreError, kEasyCentreTolerance);
         EXPECT_NEAR(Figure(r.output, R"(mean 3D IoU\s+([0-9.]+))"), kEasyIou, kEasyIouTolerance);
       }},
      {"voom eval --groundtruth GT --estimate EST --write-alignment gt_from_est.txt", "",
       [](const Workspace& ws, const test::CommandResult& r) {
         EXPECT_NE(r.output.find("alignment gt_from_est written to gt_from_est.txt"), std::string::npos) << r.output;
         std::istringstream numbers(ReadText(ws.Path("gt_from_est.txt")));
         std::vector<double> m;
         std::string word;
         while (numbers >> word)
           if (word[0] != '#') m.push_back(std::stod(word));
           else std::getline(numbers, word);
         ASSERT_EQ(m.size(), 16u);
         EXPECT_EQ(std::vector<double>(m.begin() + 12, m.end()), (std::vector<double>{0, 0, 0, 1}));
       }},
      {"voom eval --groundtruth GT --estimate out/synth/trajectory.txt out/live/trajectory.txt --no-rpe", "",
       [](const Workspace& ws, const test::CommandResult& r) {
         // Each run's ATE, then the error the two share over the stamps both have (out/live
         // holds the first frames only).
         EXPECT_NE(r.output.find("run 1: out/synth/trajectory.txt"), std::string::npos) << r.output;
         EXPECT_NE(r.output.find("run 2: out/live/trajectory.txt"), std::string::npos) << r.output;
         const auto j = EvalJson(ws, "--groundtruth tmp/synth/groundtruth.txt --estimate out/synth/trajectory.txt "
                                     "out/live/trajectory.txt --no-rpe");
         const auto live = ReadTumTrajectory(ws.Path("out/live/trajectory.txt"));
         EXPECT_EQ(j["shared"]["stamps"].get<size_t>(), live.size());
         EXPECT_EQ(j["runs"].size(), 2u);
         EXPECT_NEAR(Figure(r.output, R"(shared_rmse\s+([0-9.]+) m)"), j["shared"]["shared_rmse"].get<double>(), 1e-6);
         EXPECT_LE(j["shared"]["shared_rmse"].get<double>(),
                   std::max(j["shared"]["run_rmse"][0].get<double>(), j["shared"]["run_rmse"][1].get<double>()));
       }},
      {"voom eval --objects-gt GT_OBJECTS --objects OBJECTS --transform gt_from_est.txt", "",
       [](const Workspace& ws, const test::CommandResult& r) {
         // The trajectory's alignment given as a file: the trajectory-aligned figures again.
         EXPECT_NE(r.output.find("objects aligned to the ground truth by gt_from_est.txt"), std::string::npos);
         EXPECT_EQ(Figure(r.output, R"(matched\s+(\d+))"), kEasyObjects);
         const std::string objects = "--objects-gt tmp/synth/objects_gt.json --objects out/synth/objects.json";
         const auto by_file = EvalJson(ws, objects + " --transform gt_from_est.txt")["objects"];
         const auto by_trajectory = EvalJson(ws, "--groundtruth tmp/synth/groundtruth.txt --estimate "
                                                 "out/synth/trajectory.txt --no-rpe " + objects)["objects"];
         EXPECT_EQ(by_file["matched"], by_trajectory["matched"]);
         EXPECT_NEAR(by_file["mean_center_error"].get<double>(), by_trajectory["mean_center_error"].get<double>(),
                     1e-6);
         EXPECT_NEAR(by_file["mean_iou"].get<double>(), by_trajectory["mean_iou"].get<double>(), 1e-6);
       }},
      {"voom eval --objects-gt GT_OBJECTS --objects OBJECTS --no-align", "",
       [](const Workspace& ws, const test::CommandResult& r) {
         EXPECT_NE(r.output.find("objects compared without alignment (--no-align)"), std::string::npos);
         EXPECT_EQ(EvalJson(ws, "--objects-gt tmp/synth/objects_gt.json --objects out/synth/objects.json --no-align")
                       ["objects_alignment"]["source"],
                   "none");
       }},

      // --- voom export
      {"voom export --map out/synth/map.voom --out out/synth/export --what sparse,dense,ellipsoids,tsdf", "",
       [](const Workspace& ws, const test::CommandResult&) {
         const auto stats = ReadJson(ws.Path("out/synth/stats.json"));
         const PlyHeader sparse = ReadPlyHeader(ws.Path("out/synth/export/sparse.ply"));
         EXPECT_EQ(sparse.vertices, stats["map_points"].get<long>());
         EXPECT_EQ(PcdPoints(ws.Path("out/synth/export/sparse.pcd")), sparse.vertices);
         const PlyHeader dense = ReadPlyHeader(ws.Path("out/synth/export/dense.ply"));
         EXPECT_GT(dense.vertices, 10 * sparse.vertices);
         EXPECT_EQ(PcdPoints(ws.Path("out/synth/export/dense.pcd")), dense.vertices);
         EXPECT_EQ(CountLines(ws.Path("out/synth/export/ellipsoids.obj"), "g object_"), size_t(kEasyObjects));
         EXPECT_GT(ReadPlyHeader(ws.Path("out/synth/export/ellipsoids.ply")).faces, 0);
         EXPECT_GT(ReadPlyHeader(ws.Path("out/synth/export/tsdf_mesh.ply")).faces, 10000);
         EXPECT_FALSE(fs::exists(ws.Path("out/synth/export/octomap.bt")));  // not asked for
       }},
      // Every third frame: a third of the time (the check below needs the coverage, not every frame).
      {"voom export --map out/synth/map.voom --frames all --out out/synth/export_all --what dense,tsdf", "--frame-step 3",
       [](const Workspace& ws, const test::CommandResult& r) {
         EXPECT_NE(r.output.find("(every 3rd tracked frame): 100 frames"), std::string::npos) << r.output;
         EXPECT_GT(ReadPlyHeader(ws.Path("out/synth/export_all/tsdf_mesh.ply")).faces,
                   ReadPlyHeader(ws.Path("out/synth/export/tsdf_mesh.ply")).faces);
       }},
      {"voom export --sequence /tmp/synth --poses /tmp/synth/groundtruth.txt --out out/reference --what dense,tsdf",
       "--frame-step 30",
       [](const Workspace& ws, const test::CommandResult&) {
         EXPECT_GT(ReadPlyHeader(ws.Path("out/reference/dense.ply")).vertices, 10000);
         EXPECT_GT(ReadPlyHeader(ws.Path("out/reference/tsdf_mesh.ply")).faces, 10000);
         EXPECT_FALSE(fs::exists(ws.Path("out/reference/sparse.ply")));
       }},
      {"voom export --sequence DIR --poses other_system.txt --frame-step 3 --out out/other --what dense,octomap",
       "--stride 8 --octomap-resolution 0.2",
       [](const Workspace& ws, const test::CommandResult&) {
         EXPECT_GT(ReadPlyHeader(ws.Path("out/other/dense.ply")).vertices, 10000);
         EXPECT_EQ(ReadText(ws.Path("out/other/octomap.bt")).rfind("# Octomap OcTree binary file", 0), 0u);
         EXPECT_GT(fs::file_size(ws.Path("out/other/octomap_color.ot")), 1000u);
       }},

      // --- voom render
      {"voom render --map out/synth/map.voom --out snapshot.png --view top --width 1280 --height 960", "",
       [](const Workspace& ws, const test::CommandResult&) { ExpectPng(ws.Path("snapshot.png"), 1280, 960); }},

      // --- voom compare
      {"voom compare /tmp/synth/scene_gt_seen.ply out/synth/export/tsdf_mesh.ply --transform gt_from_est.txt", "",
       [](const Workspace&, const test::CommandResult& r) {
         // README's dense-map table, "easy, TSDF: voom's keyframes at voom's poses":
         // accuracy median 0.78 mm, completeness median 1.1 mm, F 0.876 / 0.896 / 0.929.
         EXPECT_NEAR(Figure(r.output, R"(accuracy \(TEST -> REF\)\s+mean [0-9.]+\s+median ([0-9.]+))"), 0.00078,
                     0.0003);
         EXPECT_NEAR(Figure(r.output, R"(completeness \(REF -> TEST\)\s+mean [0-9.]+\s+median ([0-9.]+))"), 0.0011,
                     0.0004);
         EXPECT_NEAR(Figure(r.output, R"(tau 0.0100 m:.*F-score ([0-9.]+))"), 0.876, 0.02);
         EXPECT_NEAR(Figure(r.output, R"(tau 0.0200 m:.*F-score ([0-9.]+))"), 0.896, 0.02);
         EXPECT_NEAR(Figure(r.output, R"(tau 0.0500 m:.*F-score ([0-9.]+))"), 0.930, 0.02);
       }},
      {"voom compare /tmp/synth/scene_gt_seen.ply out/synth/export_all/tsdf_mesh.ply --transform gt_from_est.txt "
       "--min-fscore 0.9",
       "",
       [](const Workspace&, const test::CommandResult& r) {
         // README: every frame 0.989 / 0.997 / 1.000 (every third frame here, as above).
         EXPECT_GT(Figure(r.output, R"(tau 0.0100 m:.*F-score ([0-9.]+))"), 0.95);
         EXPECT_GT(Figure(r.output, R"(tau 0.0200 m:.*F-score ([0-9.]+))"), 0.98);
       }},
      {"voom compare REF.ply TEST.pcd --tau 0.01,0.02,0.05 --json", "",
       [](const Workspace&, const test::CommandResult& r) {
         // One cloud as PLY and as PCD: the same points, nothing apart.
         const auto j = nlohmann::json::parse(r.output);
         EXPECT_EQ(j["ref"]["points"], j["test"]["points"]);
         EXPECT_GT(j["ref"]["points"].get<long>(), 10000);
         EXPECT_LT(j["hausdorff"].get<double>(), 1e-6);
         ASSERT_EQ(j["fscores"].size(), 3u);
         for (const auto& f : j["fscores"]) EXPECT_EQ(f["fscore"].get<double>(), 1.0) << f["tau"];
       }},
      {"voom compare out/reference/dense.ply out/synth/export/dense.ply --transform gt_from_est.txt --align "
       "--colored where_wrong.ply --color-max 0.02",
       "",
       [](const Workspace& ws, const test::CommandResult& r) {
         // voom's keyframes against the true poses' cloud of every 30th frame, ATE alignment then ICP.
         // The reference's 10 frames do not cover all that voom's 16 keyframes see, so the accuracy
         // median (3.9 mm) holds some coverage gap; the bound is the dense-map target (5 mm).
         EXPECT_NE(r.output.find("ICP (point-to-plane"), std::string::npos);
         EXPECT_NE(r.output.find("converged"), std::string::npos);
         EXPECT_EQ(r.output.find("NOT converged"), std::string::npos);
         EXPECT_LT(Figure(r.output, R"(accuracy \(TEST -> REF\)\s+mean [0-9.]+\s+median ([0-9.]+))"), 0.005);
         const PlyHeader colored = ReadPlyHeader(ws.Path("where_wrong.ply"));
         EXPECT_EQ(colored.vertices, ReadPlyHeader(ws.Path("out/synth/export/dense.ply")).vertices);
         EXPECT_EQ(colored.format, "binary_little_endian");
         EXPECT_EQ(colored.vertex_properties.back(), "distance");
       }},
      {"voom compare golden.ply new.ply --max-accuracy 0.002 --min-fscore 0.95 && echo \"map still good\"", "",
       [](const Workspace& ws, const test::CommandResult& r) {
         EXPECT_NE(r.output.find("all thresholds met"), std::string::npos);
         EXPECT_NE(r.output.find("map still good"), std::string::npos);
         // Against a different map (every third frame fused instead of the keyframes: more of the
         // room, so a lower precision) the same command misses them: exit code 2, no echo.
         Workspace moved = ws;
         moved.placeholders = {{"golden.ply", "out/synth/export/dense.ply"}, {"new.ply", "out/other/dense.ply"}};
         const auto missed = test::RunCommand(
             "(" + moved.Expand("voom compare golden.ply new.ply --max-accuracy 0.002 --min-fscore 0.95", "") + ")");
         EXPECT_EQ(missed.exit_code, 2) << missed.output;
         EXPECT_NE(missed.output.find("MISSED"), std::string::npos) << missed.output;
       }},
      {"voom compare golden.png snapshot.png --diff diff.png", "",
       [](const Workspace& ws, const test::CommandResult& r) {
         // The renderer is deterministic: the same map renders to the same image.
         EXPECT_NE(r.output.find("images 1280x960"), std::string::npos) << r.output;
         EXPECT_NE(r.output.find("(0 differ)"), std::string::npos) << r.output;
         EXPECT_NE(r.output.find("all thresholds met"), std::string::npos) << r.output;
         const cv::Mat diff = cv::imread(ws.Path("diff.png"), cv::IMREAD_GRAYSCALE);
         ASSERT_FALSE(diff.empty());
         EXPECT_EQ(diff.cols, 1280);
         EXPECT_EQ(cv::countNonZero(diff), 0);
       },
       [](const Workspace& ws) {
         // The golden image a user keeps: the README's render command, run earlier.
         const auto r = test::RunCommand("(" + ws.Expand("voom render --map out/synth/map.voom --out golden.png "
                                                         "--view top --width 1280 --height 960",
                                                         "") +
                                         ")");
         ASSERT_EQ(r.exit_code, 0) << r.output;
       }},

      // --- voom run without --out: it writes ./out (last, as it shares the folder holding out/synth)
      {"voom run --sequence /tmp/synth --objects off --association da1 --observation m1", kShortRun,
       [](const Workspace& ws, const test::CommandResult&) {
         CheckRunStats(ws, "out", 60);  // --out's default
         const auto stats = ReadJson(ws.Path("out/stats.json"));
         EXPECT_EQ(stats["objects_mode"], "off");
         EXPECT_EQ(stats["association"], "da1");
         EXPECT_EQ(stats["observation"], "m1");
         EXPECT_GT(stats["objects"].get<int>(), 0);  // off: still mapped, not used
       }},
      {"voom run --sequence DIR --detections none --set Tracking.minTracked=20", kShortRun,
       [](const Workspace& ws, const test::CommandResult&) {
         CheckRunStats(ws, "out", 60);
         const auto stats = ReadJson(ws.Path("out/stats.json"));
         EXPECT_EQ(stats["objects_mode"], "none");
         EXPECT_EQ(stats["objects"].get<int>(), 0);
       }},
  };
}

Workspace SyntheticWorkspace() {
  Workspace ws;
  ws.root = test::TempDir("readme");
  ws.placeholders = {
      {"DIR", "tmp/synth"},
      {"GT_OBJECTS", "tmp/synth/objects_gt.json"},
      {"OBJECTS", "out/synth/objects.json"},
      {"GT", "tmp/synth/groundtruth.txt"},
      {"EST", "out/synth/trajectory.txt"},
      {"other_system.txt", "out/synth/trajectory.txt"},
      {"REF.ply", "out/synth/export/dense.ply"},
      {"TEST.pcd", "out/synth/export/dense.pcd"},
      {"golden.ply", "out/reference/dense.ply"},
      {"new.ply", "out/reference/dense.ply"},
  };
  return ws;
}

// ---------------------------------------------------------------------------------------
// The examples on the real TUM chunk (README: "Point core on real data")

std::vector<Example> RealExamples() {
  return {
      {"voom run --sequence ../shared/data/tum_fr1_rpy_0_150 --out out/rpy", "",
       [](const Workspace& ws, const test::CommandResult&) {
         const auto stats = ReadJson(ws.Path("out/rpy/stats.json"));
         EXPECT_EQ(stats["frames"], 150);
         EXPECT_EQ(stats["lost_frames"], 0);  // "No frame is lost in any run"
         EXPECT_GT(stats["objects"].get<int>(), 0);
       }},
      {"voom eval --groundtruth DIR/groundtruth.txt --estimate out/rpy/trajectory.txt", "",
       [](const Workspace&, const test::CommandResult& r) {
         // README: default mode 0.0101 m median, 0.0091-0.0118 over the 10-run perturbation set
         // (this run 0.0101); the same margin for another CPU as the end-to-end tests. Far below
         // that, the evaluation would not be of this run.
         const double rmse = Figure(r.output, R"(absolute_translational_error.rmse\s+([0-9.]+) m)");
         EXPECT_GT(rmse, 0.005);
         EXPECT_LT(rmse, 0.025);
         EXPECT_EQ(Figure(r.output, R"(compared_pose_pairs (\d+) pairs)"), 150);
       }},
      {"voom export --map out/rpy/map.voom --out out/rpy/export", "",
       [](const Workspace& ws, const test::CommandResult&) {
         const auto stats = ReadJson(ws.Path("out/rpy/stats.json"));
         const std::string dir = ws.Path("out/rpy/export/");
         EXPECT_EQ(ReadPlyHeader(dir + "sparse.ply").vertices, stats["map_points"].get<long>());
         EXPECT_EQ(PcdPoints(dir + "sparse.pcd"), stats["map_points"].get<long>());
         EXPECT_EQ(PcdPoints(dir + "dense.pcd"), ReadPlyHeader(dir + "dense.ply").vertices);
         EXPECT_GT(ReadPlyHeader(dir + "dense.ply").vertices, 50000);
         EXPECT_EQ(ReadText(dir + "octomap.bt").rfind("# Octomap OcTree binary file", 0), 0u);
         EXPECT_TRUE(fs::exists(dir + "octomap_color.ot"));
         EXPECT_EQ(CountLines(dir + "ellipsoids.obj", "g object_"), stats["objects"].get<size_t>());
         EXPECT_TRUE(fs::exists(dir + "ellipsoids.mtl"));
         EXPECT_GT(ReadPlyHeader(dir + "tsdf_mesh.ply").faces, 10000);
       }},
      {"voom export --map out/rpy/map.voom --poses DIR/groundtruth.txt --out out/rpy/export_gt --what dense,tsdf", "",
       [](const Workspace& ws, const test::CommandResult&) {
         EXPECT_GT(ReadPlyHeader(ws.Path("out/rpy/export_gt/dense.ply")).vertices, 50000);
         EXPECT_GT(ReadPlyHeader(ws.Path("out/rpy/export_gt/tsdf_mesh.ply")).faces, 10000);
         EXPECT_FALSE(fs::exists(ws.Path("out/rpy/export_gt/sparse.ply")));
       }},
      {"voom render --map out/rpy/map.voom --out orbit.png --view orbit --groundtruth DIR/groundtruth.txt",
       "--orbit-frames 3 --width 320 --height 240",
       [](const Workspace& ws, const test::CommandResult&) {
         // The orbit view writes <stem>_000.png ...
         for (const std::string name : {"orbit_000.png", "orbit_001.png", "orbit_002.png"})
           ExpectPng(ws.Path(name), 320, 240);
         EXPECT_FALSE(fs::exists(ws.Path("orbit_003.png")));
       }},
  };
}

// ---------------------------------------------------------------------------------------
// The tests

TEST(ReadmeExamples, EveryDocumentedCommandIsTested) {
  std::set<std::string> tested;
  for (const auto& list : {SyntheticExamples(), RealExamples()})
    for (const Example& e : list) EXPECT_TRUE(tested.insert(e.command).second) << "listed twice: " << e.command;
  const std::vector<std::string> documented = ReadmeVoomCommands();
  EXPECT_GE(documented.size(), 20u) << "README.md's examples not found";
  for (const std::string& c : documented)
    EXPECT_TRUE(tested.count(c)) << "README.md documents a command no test runs (add it to "
                                    "tests/cli/test_readme_examples.cpp):\n  "
                                 << c;
  const std::set<std::string> in_readme(documented.begin(), documented.end());
  for (const std::string& c : tested)
    EXPECT_TRUE(in_readme.count(c)) << "tested but no longer in README.md (update the table):\n  " << c;
  for (const std::string& line : ReadmeBlockLines()) {
    if (line.rfind("voom ", 0) == 0) continue;
    EXPECT_TRUE(kNotVoomCommands.count(line)) << "README.md block line that is neither a voom command nor listed in "
                                                 "kNotVoomCommands:\n  "
                                              << line;
  }
}

TEST(ReadmeExamples, SyntheticExamplesRunAsDocumented) {
  RunExamples(SyntheticWorkspace(), SyntheticExamples());
}

TEST(ReadmeExamples, RealDataExamplesRunAsDocumented) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  Workspace ws;
  ws.root = test::TempDir("readme_real");
  ws.placeholders = {{"../shared/data", test::DataDir()}, {"DIR", test::DataPath("tum_fr1_rpy_0_150")}};
  RunExamples(ws, RealExamples());
}

}  // namespace
}  // namespace voom
