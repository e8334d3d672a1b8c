// A corpus of bad inputs to every subcommand, by class (issue 12): image headers, camera
// size and intrinsics, pyramid and feature settings, voxel sizes and resolutions against the
// cell budget, paths of the wrong kind, crafted map files, malformed camera files and detection
// files. Each must be answered with exit code 1, one message naming the file or the option,
// no "internal error", and nothing written. (Hangs are caught by ctest's timeout; the
// default run asserts no wall-clock time.)
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "support/test_support.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using test::RunVoom;
using test::TempDir;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

uint32_t Crc32(const std::string& bytes) {
  uint32_t crc = 0xffffffffu;
  for (const char c : bytes) {
    crc ^= uint8_t(c);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

// A well-formed PNG stream whose header claims `width` x `height` pixels; its image data is one
// stored (uncompressed) zlib block of 64 zero bytes.
std::string PngClaiming(uint32_t width, uint32_t height, uint8_t bit_depth, uint8_t colour_type) {
  auto be32 = [](uint32_t v) {
    return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
  };
  auto chunk = [&](const std::string& type, const std::string& data) {
    return be32(uint32_t(data.size())) + type + data + be32(Crc32(type + data));
  };
  std::string header = be32(width) + be32(height);
  header += char(bit_depth);
  header += char(colour_type);
  header += std::string(3, '\0');
  // zlib: header 78 01, final stored block of 64 bytes (LEN, ~LEN), the bytes, Adler-32 of 64 zeros.
  std::string data("\x78\x01\x01\x40\x00\xbf\xff", 7);
  data += std::string(64, '\0');
  data += be32((64u << 16) | 1u);
  return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", header) + chunk("IDAT", data) + chunk("IEND", "");
}

// One short synthetic sequence and a map of it, shared by the cases of this file.
struct Fixture {
  std::string seq, map;
};
const Fixture& Shared() {
  static const Fixture fixture = [] {
    Fixture f;
    const std::string root = (fs::path(test::BinaryDir()) / "test_tmp" / ("bad_corpus_" + std::to_string(::getpid()))).string();
    fs::remove_all(root);
    f.seq = root + "/seq";
    EXPECT_EQ(RunVoom("synth --out " + f.seq + " --preset easy --frames 12 --width 320 --height 240").exit_code, 0);
    EXPECT_EQ(RunVoom("run --sequence " + f.seq + " --out " + root + "/run --sequential").exit_code, 0);
    f.map = root + "/run/map.voom";
    return f;
  }();
  return fixture;
}

// The first association line's colour and depth file names.
std::pair<std::string, std::string> FirstFrameFiles(const std::string& seq) {
  std::ifstream in(seq + "/associations.txt");
  std::string t1, rgb, t2, depth;
  while (in >> t1) {
    if (t1[0] == '#') {
      std::getline(in, t1);
      continue;
    }
    in >> rgb >> t2 >> depth;
    break;
  }
  return {rgb, depth};
}

struct BadInput {
  std::string name;
  // Makes the input (in `dir`, a fresh folder) and returns the voom arguments; `out` is an output
  // folder that must stay without products.
  std::function<std::string(const std::string& dir, const std::string& out)> make;
  std::string expected;  // part of the message: the file or the option
};

// A copy of the shared sequence with the first frame's colour or depth file replaced.
std::string SequenceWithFirstFile(const std::string& dir, bool colour, const std::string& bytes) {
  const std::string seq = dir + "/seq";
  fs::copy(Shared().seq, seq, fs::copy_options::recursive);
  const auto [rgb, depth] = FirstFrameFiles(seq);
  WriteFile(seq + "/" + (colour ? rgb : depth), bytes);
  return seq;
}

std::string SequenceWithCamera(const std::string& dir, const std::function<std::string(std::string)>& edit) {
  const std::string seq = dir + "/seq";
  fs::copy(Shared().seq, seq, fs::copy_options::recursive);
  WriteFile(seq + "/camera.yaml", edit(ReadFile(seq + "/camera.yaml")));
  return seq;
}

std::string RunWith(const std::string& out, const std::string& extra) {
  return "run --sequence " + Shared().seq + " --out " + out + " --max-frames 4 " + extra;
}

std::string ExportWith(const std::string& out, const std::string& extra) {
  return "export --map " + Shared().map + " --out " + out + " " + extra;
}

std::vector<BadInput> Corpus() {
  std::vector<BadInput> cases;
  // --- image headers, checked before decoding
  cases.push_back({"colour PNG claiming 100000 x 100000",
                   [](const std::string& d, const std::string& o) {
                     return "run --detections none --out " + o + " --sequence " +
                            SequenceWithFirstFile(d, true, PngClaiming(100000, 100000, 8, 2));
                   },
                   "/rgb/"});
  cases.push_back({"depth PNG claiming 100000 x 100000",
                   [](const std::string& d, const std::string& o) {
                     return "run --detections none --out " + o + " --sequence " +
                            SequenceWithFirstFile(d, false, PngClaiming(100000, 100000, 16, 0));
                   },
                   "/depth/"});
  cases.push_back({"colour file of text",
                   [](const std::string& d, const std::string& o) {
                     return "run --detections none --out " + o + " --sequence " +
                            SequenceWithFirstFile(d, true, "not an image");
                   },
                   "/rgb/"});
  cases.push_back({"depth image of 8-bit colour",
                   [](const std::string& d, const std::string& o) {
                     std::vector<uchar> png;
                     cv::imencode(".png", cv::Mat(240, 320, CV_8UC3, cv::Scalar(1, 2, 3)), png);
                     return "run --detections none --out " + o + " --sequence " +
                            SequenceWithFirstFile(d, false, std::string(png.begin(), png.end()));
                   },
                   "/depth/"});
  // --- camera size and intrinsics
  for (const std::string key : {"Camera.width=2000000000", "Camera.height=0", "Camera.fx=-1", "Camera.fy=nan",
                                "Camera.width=1e300"}) {
    cases.push_back({key, [key](const std::string&, const std::string& o) { return RunWith(o, "--set " + key); },
                     key.substr(0, key.find('='))});
  }
  // --- pyramid and feature settings
  cases.push_back({"16 levels at scale 2",
                   [](const std::string&, const std::string& o) {
                     return RunWith(o, "--set ORBextractor.nLevels=16 --set ORBextractor.scaleFactor=2.0");
                   },
                   "ORBextractor.nLevels"});
  cases.push_back({"8 levels at scale 3",
                   [](const std::string&, const std::string& o) {
                     return RunWith(o, "--set ORBextractor.nLevels=8 --set ORBextractor.scaleFactor=3.0");
                   },
                   "ORBextractor.nLevels"});
  for (const std::string key : {"ORBextractor.nLevels=0", "ORBextractor.scaleFactor=1.0",
                                "ORBextractor.nFeatures=2000000000", "ORBextractor.nFeatures=0",
                                "ORBextractor.nFeatures=-5", "ORBextractor.iniThFAST=-3"}) {
    cases.push_back({key, [key](const std::string&, const std::string& o) { return RunWith(o, "--set " + key); },
                     key.substr(0, key.find('='))});
  }
  // --- voxel sizes and resolutions against the cell budget
  for (const std::string option : {"--what octomap --octomap-resolution 1e-3", "--what octomap --octomap-resolution 0",
                                   "--what tsdf --tsdf-voxel 1e-5", "--what tsdf --tsdf-voxel -1",
                                   "--what ellipsoids --ellipsoid-slices 100000",
                                   "--what ellipsoids --ellipsoid-stacks 100000"}) {
    const std::string name = option.substr(option.find(" --", 2) + 1);
    cases.push_back({option, [option](const std::string&, const std::string& o) { return ExportWith(o, option); },
                     name.substr(0, name.find(' '))});
  }
  // --- paths of the wrong kind
  cases.push_back({"detections naming a folder",
                   [](const std::string& d, const std::string& o) { return RunWith(o, "--detections " + d); }, ""});
  cases.push_back({"sequence naming a file",
                   [](const std::string&, const std::string& o) {
                     return "run --out " + o + " --sequence " + Shared().seq + "/rgb.txt";
                   },
                   "rgb.txt"});
  cases.push_back({"map naming a folder",
                   [](const std::string& d, const std::string& o) { return "export --map " + d + " --out " + o; },
                   "--map"});
  cases.push_back({"ground truth naming a folder",
                   [](const std::string& d, const std::string&) {
                     return "eval --groundtruth " + d + " --estimate " + Shared().seq + "/groundtruth.txt";
                   },
                   ""});
  cases.push_back({"run output naming a file",
                   [](const std::string& d, const std::string&) {
                     WriteFile(d + "/file", "x");
                     return RunWith(d + "/file", "");
                   },
                   "/file"});
  cases.push_back({"render output naming a folder",
                   [](const std::string& d, const std::string&) {
                     return "render --map " + Shared().map + " --out " + d;
                   },
                   ""});
  // --- crafted map files
  cases.push_back({"empty map file",
                   [](const std::string& d, const std::string& o) {
                     WriteFile(d + "/empty.voom", "");
                     return "export --map " + d + "/empty.voom --out " + o;
                   },
                   "empty.voom"});
  cases.push_back({"map cut after 64 bytes",
                   [](const std::string& d, const std::string& o) {
                     WriteFile(d + "/cut.voom", ReadFile(Shared().map).substr(0, 64));
                     return "export --map " + d + "/cut.voom --out " + o;
                   },
                   "cut.voom"});
  cases.push_back({"map with its payload overwritten",
                   [](const std::string& d, const std::string& o) {
                     std::string bytes = ReadFile(Shared().map);
                     for (size_t i = 32; i < bytes.size(); i += 7) bytes[i] = char(0xff);
                     WriteFile(d + "/flipped.voom", bytes);
                     return "render --map " + d + "/flipped.voom --out " + o + "/x.png";
                   },
                   "flipped.voom"});
  // --- malformed camera and detection files
  cases.push_back({"camera file that is not YAML",
                   [](const std::string& d, const std::string& o) {
                     return "run --out " + o + " --sequence " +
                            SequenceWithCamera(d, [](std::string) { return std::string("%YAML:1.0\n: : [\n"); });
                   },
                   "camera.yaml"});
  cases.push_back({"camera file without Camera.fx",
                   [](const std::string& d, const std::string& o) {
                     return "run --out " + o + " --sequence " + SequenceWithCamera(d, [](std::string text) {
                              const size_t at = text.find("Camera.fx:");
                              return text.erase(at, text.find('\n', at) - at);
                            });
                   },
                   "Camera.fx"});
  cases.push_back({"unknown key in --set",
                   [](const std::string&, const std::string& o) { return RunWith(o, "--set Tracking.chi2Mon=3"); },
                   "Tracking.chi2Mon"});
  cases.push_back({"detections that are not JSON",
                   [](const std::string& d, const std::string& o) {
                     WriteFile(d + "/det.json", "{\"images\": [");
                     return RunWith(o, "--detections " + d + "/det.json");
                   },
                   "det.json"});
  cases.push_back({"detections with a box of the wrong type",
                   [](const std::string& d, const std::string& o) {
                     WriteFile(d + "/det.json", "[{\"file_name\": \"rgb/x.png\", \"bbox\": \"wide\"}]");
                     return RunWith(o, "--detections " + d + "/det.json");
                   },
                   "det.json"});
  cases.push_back({"ground truth with a malformed line",
                   [](const std::string& d, const std::string&) {
                     WriteFile(d + "/gt.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 zero 0 0 0 1\n");
                     return "eval --groundtruth " + d + "/gt.txt --estimate " + Shared().seq + "/groundtruth.txt";
                   },
                   "gt.txt"});
  return cases;
}

TEST(BadInputCorpus, EveryCaseIsAClearErrorWithNothingWritten) {
  const std::vector<BadInput> cases = Corpus();
  ASSERT_GE(cases.size(), 35u);
  for (size_t i = 0; i < cases.size(); ++i) {
    const BadInput& c = cases[i];
    const std::string dir = TempDir("case" + std::to_string(i));
    const std::string out = dir + "/out";
    const std::string args = c.make(dir, out);
    const auto r = RunVoom(args);
    SCOPED_TRACE(c.name + ": voom " + args + "\n" + r.output);
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(r.output.find("internal error"), std::string::npos);
    EXPECT_NE(r.output.find("error"), std::string::npos) << "no error message";
    if (!c.expected.empty()) { EXPECT_NE(r.output.find(c.expected), std::string::npos) << "message names " << c.expected; }
    // Nothing written: no output folder with products (a pre-existing folder stays empty).
    if (fs::is_directory(out)) {
      for (const auto& entry : fs::directory_iterator(out)) ADD_FAILURE() << "left behind: " << entry.path();
    }
  }
}

}  // namespace
}  // namespace voom
