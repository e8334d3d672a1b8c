// SystemConfig: loading the real fr1 camera file and the shipped config/tum*.yaml,
// defaults for absent voom keys, every error path (missing key, wrong type, malformed
// YAML, missing file, bad values, unknown --set keys) and the Save/Load round trip.
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/config.h"
#include "voom/core/error.h"

namespace voom {
namespace {

namespace fs = std::filesystem;

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

// The fr1 camera keys only (the required ones plus k3), no voom keys.
const char* kMinimalCamera =
    "%YAML:1.0\n"
    "Camera.fx: 517.306408\n"
    "Camera.fy: 516.469215\n"
    "Camera.cx: 318.643040\n"
    "Camera.cy: 255.313989\n"
    "Camera.k1: 0.262383\n"
    "Camera.k2: -0.953104\n"
    "Camera.p1: -0.005358\n"
    "Camera.p2: 0.002628\n"
    "Camera.width: 640\n"
    "Camera.height: 480\n";

std::string ReplaceLine(std::string text, const std::string& key, const std::string& new_line) {
  const size_t at = text.find(key + ":");
  EXPECT_NE(at, std::string::npos) << key;
  const size_t end = text.find('\n', at);
  return text.replace(at, end - at, new_line);
}

// Message of the ConfigError that `fn` throws; fails the test when it throws anything else.
template <class F>
std::string ConfigErrorOf(F&& fn) {
  try {
    fn();
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected ConfigError, got another exception: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected ConfigError, nothing was thrown";
  return {};
}

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

void ExpectFr1Camera(const SystemConfig& c) {
  EXPECT_DOUBLE_EQ(c.camera.fx, 517.306408);
  EXPECT_DOUBLE_EQ(c.camera.fy, 516.469215);
  EXPECT_DOUBLE_EQ(c.camera.cx, 318.643040);
  EXPECT_DOUBLE_EQ(c.camera.cy, 255.313989);
  EXPECT_DOUBLE_EQ(c.camera.k1, 0.262383);
  EXPECT_DOUBLE_EQ(c.camera.k2, -0.953104);
  EXPECT_DOUBLE_EQ(c.camera.p1, -0.005358);
  EXPECT_DOUBLE_EQ(c.camera.p2, 0.002628);
  EXPECT_EQ(c.camera.width, 640);
  EXPECT_EQ(c.camera.height, 480);
}

void ExpectVoomDefaults(const SystemConfig& c) {
  const SystemConfig d;
  EXPECT_EQ(c.tracking.match_threshold_high, 100);
  EXPECT_EQ(c.tracking.match_threshold_low, 50);
  EXPECT_DOUBLE_EQ(c.tracking.ratio_frame, 0.9);
  EXPECT_DOUBLE_EQ(c.tracking.ratio_local_map, 0.8);
  EXPECT_DOUBLE_EQ(c.tracking.chi2_mono, 5.991);
  EXPECT_DOUBLE_EQ(c.tracking.chi2_stereo, 7.815);
  EXPECT_EQ(c.tracking.min_tracked_points, d.tracking.min_tracked_points);
  EXPECT_EQ(c.tracking.max_frames_between_keyframes, 0);
  EXPECT_EQ(c.mapping.ba_iterations_first, 5);
  EXPECT_EQ(c.mapping.ba_iterations_second, 10);
  EXPECT_EQ(c.mapping.covisible_keyframes, d.mapping.covisible_keyframes);
  EXPECT_DOUBLE_EQ(c.mapping.keyframe_redundancy, 0.9);
  EXPECT_EQ(c.objects.mode, "full");
  EXPECT_EQ(c.objects.association, "da4");
  EXPECT_EQ(c.objects.observation, "m2");
  EXPECT_DOUBLE_EQ(c.objects.min_score, 0.2);
  EXPECT_DOUBLE_EQ(c.objects.min_box_area, 300.0);
  EXPECT_DOUBLE_EQ(c.objects.max_box_area_fraction, 0.5);
  EXPECT_DOUBLE_EQ(c.objects.duplicate_iou_same, 0.3);
  EXPECT_DOUBLE_EQ(c.objects.duplicate_iou_other, 0.6);
  EXPECT_DOUBLE_EQ(c.objects.iou_threshold, 0.3);
  EXPECT_DOUBLE_EQ(c.objects.nwd_constant, 10.0);
  EXPECT_DOUBLE_EQ(c.objects.nwd_threshold, 0.005);
  EXPECT_EQ(c.objects.min_points_new_object, 5);
  EXPECT_EQ(c.objects.cull_min_keyframes, 2);
  EXPECT_EQ(c.objects.cull_after_keyframes, 5);
}

TEST(SystemConfig, LoadsTheSharedFr1CameraFile) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150/camera.yaml");
  const std::string path = test::DataPath("tum_fr1_rpy_0_150/camera.yaml");
  const SystemConfig c = SystemConfig::Load(path);
  ExpectFr1Camera(c);
  EXPECT_DOUBLE_EQ(c.camera.k3, 1.163314);
  EXPECT_DOUBLE_EQ(c.fps, 30.0);
  EXPECT_EQ(c.rgb, 1);
  EXPECT_DOUBLE_EQ(c.bf, 40.0);
  EXPECT_DOUBLE_EQ(c.th_depth, 40.0);
  EXPECT_DOUBLE_EQ(c.depth_map_factor, 5000.0);
  EXPECT_EQ(c.orb.num_features, 1000);
  EXPECT_DOUBLE_EQ(c.orb.scale_factor, 1.2);
  EXPECT_EQ(c.orb.num_levels, 8);
  EXPECT_EQ(c.orb.initial_fast_threshold, 20);
  EXPECT_EQ(c.orb.min_fast_threshold, 7);
  ExpectVoomDefaults(c);  // the file has no voom keys
  EXPECT_EQ(c.source, path);
  // Derived values: close depth = 40 * 40 / fx; keyframe spacing = fps.
  EXPECT_NEAR(c.CloseDepth(), 1600.0 / 517.306408, 1e-12);
  EXPECT_EQ(c.MaxFramesBetweenKeyframes(), 30);
}

TEST(SystemConfig, ShippedTumConfigsHaveThePublishedCalibrations) {
  const fs::path dir = fs::path(test::SourceDir()) / "config";
  const SystemConfig fr1 = SystemConfig::Load((dir / "tum1.yaml").string());
  ExpectFr1Camera(fr1);
  EXPECT_DOUBLE_EQ(fr1.camera.k3, 1.163314);
  EXPECT_DOUBLE_EQ(fr1.depth_map_factor, 5000.0);
  ExpectVoomDefaults(fr1);

  const SystemConfig fr2 = SystemConfig::Load((dir / "tum2.yaml").string());
  EXPECT_DOUBLE_EQ(fr2.camera.fx, 520.908620);
  EXPECT_DOUBLE_EQ(fr2.camera.fy, 521.007327);
  EXPECT_DOUBLE_EQ(fr2.camera.cx, 325.141442);
  EXPECT_DOUBLE_EQ(fr2.camera.cy, 249.701764);
  EXPECT_DOUBLE_EQ(fr2.camera.k1, 0.231222);
  EXPECT_DOUBLE_EQ(fr2.camera.k2, -0.784899);
  EXPECT_DOUBLE_EQ(fr2.camera.p1, -0.003257);
  EXPECT_DOUBLE_EQ(fr2.camera.p2, -0.000105);
  EXPECT_DOUBLE_EQ(fr2.camera.k3, 0.917205);
  EXPECT_DOUBLE_EQ(fr2.depth_map_factor, 5208.0);
  ExpectVoomDefaults(fr2);

  const SystemConfig fr3 = SystemConfig::Load((dir / "tum3.yaml").string());
  EXPECT_DOUBLE_EQ(fr3.camera.fx, 535.4);
  EXPECT_DOUBLE_EQ(fr3.camera.fy, 539.2);
  EXPECT_DOUBLE_EQ(fr3.camera.cx, 320.1);
  EXPECT_DOUBLE_EQ(fr3.camera.cy, 247.6);
  EXPECT_FALSE(fr3.camera.HasDistortion());
  EXPECT_DOUBLE_EQ(fr3.depth_map_factor, 5000.0);
  ExpectVoomDefaults(fr3);
  for (const SystemConfig* c : {&fr1, &fr2, &fr3}) {
    EXPECT_EQ(c->camera.width, 640);
    EXPECT_EQ(c->camera.height, 480);
    EXPECT_DOUBLE_EQ(c->fps, 30.0);
    EXPECT_DOUBLE_EQ(c->bf, 40.0);
    EXPECT_DOUBLE_EQ(c->th_depth, 40.0);
    EXPECT_EQ(c->rgb, 1);
    EXPECT_EQ(c->orb.num_features, 1000);
  }
}

TEST(SystemConfig, AbsentOptionalKeysTakeTheirDefaults) {
  const std::string path = test::TempDir("cfg") + "/camera.yaml";
  WriteText(path, kMinimalCamera);
  const SystemConfig c = SystemConfig::Load(path);
  ExpectFr1Camera(c);
  EXPECT_EQ(c.camera.k3, 0.0);  // optional, default 0
  EXPECT_DOUBLE_EQ(c.fps, 30.0);
  EXPECT_EQ(c.rgb, 1);
  EXPECT_DOUBLE_EQ(c.bf, 40.0);
  EXPECT_DOUBLE_EQ(c.th_depth, 40.0);
  EXPECT_DOUBLE_EQ(c.depth_map_factor, 5000.0);
  EXPECT_EQ(c.orb.num_features, 1000);
  EXPECT_EQ(c.orb.num_levels, 8);
  ExpectVoomDefaults(c);
}

TEST(SystemConfig, VoomKeysInTheFileOverrideDefaults) {
  const std::string path = test::TempDir("cfg") + "/camera.yaml";
  WriteText(path, std::string(kMinimalCamera) +
                      "Objects.mode: \"odometry\"\nObjects.association: da1\nObjects.minScore: 0.35\n"
                      "Tracking.maxFrames: 12\nMapping.baIterationsFirst: 7\nORBextractor.nFeatures: 2000\n"
                      "Camera.fps: 15\n");
  const SystemConfig c = SystemConfig::Load(path);
  EXPECT_EQ(c.objects.mode, "odometry");
  EXPECT_EQ(c.objects.association, "da1");
  EXPECT_DOUBLE_EQ(c.objects.min_score, 0.35);
  EXPECT_EQ(c.tracking.max_frames_between_keyframes, 12);
  EXPECT_EQ(c.MaxFramesBetweenKeyframes(), 12);
  EXPECT_EQ(c.mapping.ba_iterations_first, 7);
  EXPECT_EQ(c.orb.num_features, 2000);
  EXPECT_DOUBLE_EQ(c.fps, 15.0);  // an integer literal is accepted for a real key
}

TEST(SystemConfig, MissingRequiredKeyNamesFileAndKey) {
  const std::string dir = test::TempDir("cfg");
  for (const std::string key : {"Camera.fx", "Camera.fy", "Camera.cx", "Camera.cy", "Camera.k1", "Camera.k2",
                                "Camera.p1", "Camera.p2", "Camera.width", "Camera.height"}) {
    const std::string path = dir + "/missing.yaml";
    WriteText(path, ReplaceLine(kMinimalCamera, key, "# removed"));
    const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
    EXPECT_TRUE(Contains(msg, path)) << msg;
    EXPECT_TRUE(Contains(msg, key)) << msg;
    EXPECT_TRUE(Contains(msg, "missing")) << msg;
  }
}

TEST(SystemConfig, WrongTypeNamesTheKey) {
  const std::string dir = test::TempDir("cfg");
  const std::string path = dir + "/wrong.yaml";
  struct Case {
    std::string key, line;
  };
  const Case cases[] = {
      {"Camera.fx", "Camera.fx: \"five hundred\""},
      {"Camera.width", "Camera.width: 640.5"},
      {"Camera.height", "Camera.height: \"480\""},
      {"Camera.k1", "Camera.k1: [0.1, 0.2]"},
  };
  for (const auto& c : cases) {
    WriteText(path, ReplaceLine(kMinimalCamera, c.key, c.line));
    const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
    EXPECT_TRUE(Contains(msg, path)) << msg;
    EXPECT_TRUE(Contains(msg, c.key)) << msg;
  }
  // Whole reals beyond int's range (the fuzzer's `Camera.RGB: 11e308` reached an
  // undefined inf-to-int conversion; input in tests/core/fuzz_regressions/).
  for (const char* line : {"Camera.width: 11e308", "Camera.width: -1e10", "Camera.width: 3e9"}) {
    WriteText(path, ReplaceLine(kMinimalCamera, "Camera.width", line));
    const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
    EXPECT_TRUE(Contains(msg, path)) << msg;
    EXPECT_TRUE(Contains(msg, "Camera.width")) << msg;
    EXPECT_TRUE(Contains(msg, "must be an integer in")) << line << ": " << msg;
  }
  const std::string regression = test::SourceDir() + "/tests/core/fuzz_regressions/real_inf_as_int.yaml";
  const std::string msg_inf = ConfigErrorOf([&] { SystemConfig::Load(regression); });
  EXPECT_TRUE(Contains(msg_inf, regression)) << msg_inf;
  // A number where a string is expected.
  WriteText(path, std::string(kMinimalCamera) + "Objects.mode: 3\n");
  std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
  EXPECT_TRUE(Contains(msg, "Objects.mode")) << msg;
  // A string where an integer is expected.
  WriteText(path, std::string(kMinimalCamera) + "ORBextractor.nLevels: eight\n");
  msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
  EXPECT_TRUE(Contains(msg, "ORBextractor.nLevels")) << msg;
}

TEST(SystemConfig, InvalidValuesInTheFileAreRejectedByName) {
  const std::string path = test::TempDir("cfg") + "/bad.yaml";
  const std::pair<std::string, std::string> cases[] = {
      {"Camera.fx: -517.0", "Camera.fx"},
      {"Camera.width: 0", "Camera.width"},
      {"Camera.width: 2000000000", "Camera.width"},  // used to hang in the border loops
      {"Camera.height: 20000", "Camera.height"},
  };
  for (const auto& [line, key] : cases) {
    WriteText(path, ReplaceLine(kMinimalCamera, key, line));
    const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
    EXPECT_TRUE(Contains(msg, path)) << msg;
    EXPECT_TRUE(Contains(msg, key)) << msg;
  }
  const std::pair<std::string, std::string> extra[] = {
      {"Objects.mode: bogus\n", "Objects.mode"},
      {"Objects.association: da5\n", "Objects.association"},
      {"Objects.observation: m3\n", "Objects.observation"},
      {"Objects.minScore: 1.5\n", "Objects.minScore"},
      {"DepthMapFactor: 0.0\n", "DepthMapFactor"},
      {"Camera.RGB: 2\n", "Camera.RGB"},
      {"ORBextractor.scaleFactor: 1.0\n", "ORBextractor.scaleFactor"},
      {"ORBextractor.minThFAST: 30\n", "ORBextractor.minThFAST"},
      {"Tracking.depthEdgeRadius: -1\n", "Tracking.depthEdgeRadius"},
      {"Tracking.depthEdgeTolerance: -0.1\n", "Tracking.depthEdgeTolerance"},
      {"Tracking.farDepth: 2\n", "Tracking.farDepth"},
      {"Tracking.shutterRateSigma: -0.5\n", "Tracking.shutterRateSigma"},
      {"Tracking.shutterTranslation: 2\n", "Tracking.shutterTranslation"},
      {"Tracking.descriptorFallback: 2\n", "Tracking.descriptorFallback"},
      {"Tracking.confirmSnapByMap: 2\n", "Tracking.confirmSnapByMap"},
      {"Tracking.mapDriftByMajority: 2\n", "Tracking.mapDriftByMajority"},
      {"Mapping.fuseCorrectedWindow: 2\n", "Mapping.fuseCorrectedWindow"},
      {"Mapping.confirmCorrectionByOldMap: 2\n", "Mapping.confirmCorrectionByOldMap"},
      // Each in range, together a sub-pixel top level (resize asserted).
      {"ORBextractor.nLevels: 16\nORBextractor.scaleFactor: 2.0\n", "ORBextractor.nLevels"},
      {"ORBextractor.scaleFactor: 3.0\n", "ORBextractor.nLevels"},
      {"ORBextractor.nFeatures: 2000000000\n", "ORBextractor.nFeatures"},
  };
  for (const auto& [text, key] : extra) {
    WriteText(path, std::string(kMinimalCamera) + text);
    const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
    EXPECT_TRUE(Contains(msg, path)) << msg;
    EXPECT_TRUE(Contains(msg, key)) << msg;
  }
}

TEST(SystemConfig, MalformedYamlIsAConfigErrorNotACvException) {
  const std::string dir = test::TempDir("cfg");
  const std::string texts[] = {
      "%YAML:1.0\nCamera.fx: [1, 2\nCamera.fy: 3\n",         // unterminated list
      "%YAML:1.0\nCamera.fx: {a: 1\n",                        // unterminated map
      "%YAML:1.0\n  Camera.fx: 1\n Camera.fy: 2\n\t- x: [\n",  // bad indentation
      "\x01\x02\x03 not yaml at all \xff\xfe\n",
      "%YAML:1.0\n- 1\n- 2\n",  // a list, not a map of keys
      "",                         // empty file
  };
  int i = 0;
  for (const auto& text : texts) {
    const std::string path = dir + "/malformed" + std::to_string(i++) + ".yaml";
    WriteText(path, text);
    const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
    EXPECT_TRUE(Contains(msg, path)) << "case " << i << ": " << msg;
  }
}

TEST(SystemConfig, FileWithoutTheYamlDirectiveLoads) {
  // Plain YAML as people write it by hand, without ORB-SLAM2's "%YAML:1.0" first line.
  const std::string path = test::TempDir("cfg") + "/plain.yaml";
  const std::string text = kMinimalCamera;
  WriteText(path, text.substr(text.find('\n') + 1));
  const SystemConfig c = SystemConfig::Load(path);
  ExpectFr1Camera(c);
}

TEST(SystemConfig, RepeatedKeyIsAnError) {
  // OpenCV would keep the first value and ignore an edit appended at the end.
  const std::string path = test::TempDir("cfg") + "/dup.yaml";
  WriteText(path, std::string(kMinimalCamera) + "Camera.fx: 600.0\n");
  const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
  EXPECT_TRUE(Contains(msg, path)) << msg;
  EXPECT_TRUE(Contains(msg, "Camera.fx")) << msg;
  EXPECT_TRUE(Contains(msg, "twice")) << msg;
  // Unknown keys (an ORB-SLAM2 Viewer section, say) are fine.
  WriteText(path, std::string(kMinimalCamera) + "Viewer.KeyFrameSize: 0.05\nViewer.ViewpointF: 500\n");
  EXPECT_NO_THROW(SystemConfig::Load(path));
}

TEST(SystemConfig, MissingFileIsAConfigErrorNamingIt) {
  const std::string path = test::TempDir("cfg") + "/does_not_exist.yaml";
  const std::string msg = ConfigErrorOf([&] { SystemConfig::Load(path); });
  EXPECT_TRUE(Contains(msg, path)) << msg;
  // A directory is not a config file either.
  const std::string dir = test::TempDir("cfgdir");
  const std::string msg2 = ConfigErrorOf([&] { SystemConfig::Load(dir); });
  EXPECT_TRUE(Contains(msg2, dir)) << msg2;
}

TEST(SystemConfig, SetOverridesAndChecks) {
  SystemConfig c;
  c.camera.fx = c.camera.fy = 500;
  c.camera.cx = 320;
  c.camera.cy = 240;
  c.camera.width = 640;
  c.camera.height = 480;
  EXPECT_NO_THROW(c.Check());

  c.Set("Objects.mode", "mapping");
  EXPECT_EQ(c.objects.mode, "mapping");
  c.Set("Objects.minScore", "0.4");
  EXPECT_DOUBLE_EQ(c.objects.min_score, 0.4);
  c.Set("ORBextractor.nFeatures", "1500");
  EXPECT_EQ(c.orb.num_features, 1500);
  c.Set("Camera.fx", "525.5");
  EXPECT_DOUBLE_EQ(c.camera.fx, 525.5);
  c.Set("Tracking.ratioFrame", "1e-1");
  EXPECT_DOUBLE_EQ(c.tracking.ratio_frame, 0.1);
  EXPECT_NO_THROW(c.Check());

  // A bogus mode is accepted by Set (a string) and rejected by Check, by name.
  c.Set("Objects.mode", "bogus");
  std::string msg = ConfigErrorOf([&] { c.Check(); });
  EXPECT_TRUE(Contains(msg, "Objects.mode")) << msg;
  EXPECT_TRUE(Contains(msg, "bogus")) << msg;
  c.Set("Objects.mode", "off");
  EXPECT_NO_THROW(c.Check());

  // Unknown keys and unparsable values fail in Set itself, naming the key.
  msg = ConfigErrorOf([&] { c.Set("Objects.nonsense", "1"); });
  EXPECT_TRUE(Contains(msg, "Objects.nonsense")) << msg;
  EXPECT_TRUE(Contains(msg, "unknown")) << msg;
  msg = ConfigErrorOf([&] { c.Set("camera.fx", "1"); });  // keys are case-sensitive
  EXPECT_TRUE(Contains(msg, "camera.fx")) << msg;
  const double fx_before = c.camera.fx;
  for (const std::string bad : {"abc", "12abc", "", "1.5.2"}) {
    msg = ConfigErrorOf([&] { c.Set("Camera.fx", bad); });
    EXPECT_TRUE(Contains(msg, "Camera.fx")) << msg;
  }
  EXPECT_EQ(c.camera.fx, fx_before);
  for (const std::string bad : {"1.5", "x", "99999999999999999999", ""}) {
    msg = ConfigErrorOf([&] { c.Set("ORBextractor.nLevels", bad); });
    EXPECT_TRUE(Contains(msg, "ORBextractor.nLevels")) << msg;
  }
  EXPECT_EQ(c.orb.num_levels, 8);
  // Values Set accepts but Check must reject.
  c.Set("Camera.fx", "nan");
  EXPECT_TRUE(Contains(ConfigErrorOf([&] { c.Check(); }), "Camera.fx"));
  c.Set("Camera.fx", "500");
  c.Set("Objects.nwdThreshold", "1");
  EXPECT_TRUE(Contains(ConfigErrorOf([&] { c.Check(); }), "Objects.nwdThreshold"));
}

TEST(SystemConfig, SaveLoadRoundTripIsExact) {
  const std::string dir = test::TempDir("cfg");
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    SystemConfig c;
    c.camera.fx = 400 + 300 * u(rng);
    c.camera.fy = 400 + 300 * u(rng);
    c.camera.cx = 300 + 40 * u(rng);
    c.camera.cy = 200 + 40 * u(rng);
    c.camera.k1 = u(rng) - 0.5;
    c.camera.k2 = (u(rng) - 0.5) * 1e-7;  // tiny values print in exponent form
    c.camera.p1 = trial == 0 ? 0.0 : (u(rng) - 0.5) * 0.01;
    c.camera.p2 = -1e-20;
    c.camera.k3 = 1.0 / 3.0;
    c.camera.width = 320 + trial;
    c.camera.height = 240 + 2 * trial;
    c.fps = trial % 2 ? 30.0 : 29.97;
    c.rgb = trial % 2;
    c.bf = 40 + u(rng);
    c.th_depth = 35 + u(rng);
    c.depth_map_factor = trial % 3 ? 5000.0 : 5208.0;
    c.orb.num_features = 500 + trial;
    c.orb.scale_factor = 1.1 + 0.3 * u(rng);
    c.tracking.ratio_frame = 0.1 + 0.2;  // not exactly representable in 10 digits
    c.tracking.chi2_mono = 5.991;
    c.tracking.max_frames_between_keyframes = trial;
    c.mapping.keyframe_redundancy = u(rng);
    c.objects.mode = trial % 4 == 0 ? "off" : "odometry";
    c.objects.association = "da3";
    c.objects.observation = "m1";
    c.objects.min_score = u(rng);
    c.objects.min_box_area = 1e6 * u(rng);
    c.objects.nwd_constant = 1e12;
    c.objects.nwd_threshold = 1e-4 * u(rng) + 1e-9;
    ASSERT_NO_THROW(c.Check());
    const std::string path = dir + "/saved.yaml";
    c.Save(path);
    const SystemConfig back = SystemConfig::Load(path);
    EXPECT_EQ(back.source, path);
    // Every key compares exactly, through the same Visit list the code uses.
    struct Collect {
      std::vector<std::string> keys, values;
      void operator()(const std::string& k, double v, bool) {
        keys.push_back(k);
        char b[64];
        std::snprintf(b, sizeof(b), "%a", v);
        values.push_back(b);
      }
      void operator()(const std::string& k, int v, bool) {
        keys.push_back(k);
        values.push_back(std::to_string(v));
      }
      void operator()(const std::string& k, const std::string& v, bool) {
        keys.push_back(k);
        values.push_back(v);
      }
    };
    Collect a, b;
    SystemConfig c_copy = c, back_copy = back;
    c_copy.Visit(a);
    back_copy.Visit(b);
    ASSERT_EQ(a.keys, b.keys);
    for (size_t i = 0; i < a.keys.size(); ++i) EXPECT_EQ(a.values[i], b.values[i]) << a.keys[i];
    EXPECT_GT(a.keys.size(), 40u);
  }
  // No temporary file is left beside the saved one.
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1u);
}

TEST(SystemConfig, SaveRefusesAnUnwritablePath) {
  SystemConfig c;
  const std::string path = test::TempDir("cfg") + "/no/such/dir/saved.yaml";
  EXPECT_THROW(c.Save(path), OutputError);
}

}  // namespace
}  // namespace voom
