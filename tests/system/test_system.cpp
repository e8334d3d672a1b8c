// voom::System, the library's entry point: a run through the API gives the CLI's files byte
// for byte (sequence reader, threaded and in-memory frames), the readers agree with the saved
// map, and every error, from any thread, reaches the caller as a documented voom::Error.
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "support/test_support.h"
#include "system/system_test_access.h"
#include "voom/system.h"

namespace voom {
namespace {

namespace fs = std::filesystem;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// What `voom run` writes from a System, with the library's writers (stats.json aside: the
// CLI's own report, compared field by field below).
void WriteOutputs(const System& system, const std::string& out) {
  fs::create_directories(out);
  WriteTumTrajectory(out + "/trajectory.txt", system.Trajectory());
  WriteTumTrajectory(out + "/keyframes.txt", system.KeyframeTrajectory());
  system.SaveMap(out + "/map.voom");
  WriteObjectFile(out + "/objects.json", system.Objects(), true);
}

void ExpectSameFiles(const std::string& cli, const std::string& api, const std::string& label) {
  for (const char* file : {"trajectory.txt", "keyframes.txt", "map.voom", "objects.json"}) {
    const std::string a = ReadFile(cli + "/" + file), b = ReadFile(api + "/" + file);
    EXPECT_FALSE(a.empty()) << file;
    EXPECT_TRUE(a == b) << label << ": " << file << " differs from the CLI's (" << a.size() << " against "
                        << b.size() << " bytes)";
  }
}

void ExpectStatsEqual(const RunStats& s, const nlohmann::json& j) {
  EXPECT_EQ(s.frames, j["frames"].get<size_t>());
  EXPECT_EQ(s.tracked, j["tracked_frames"].get<size_t>());
  EXPECT_EQ(s.lost, j["lost_frames"].get<size_t>());
  EXPECT_EQ(s.relocalised, j["relocalised"].get<size_t>());
  EXPECT_EQ(s.descriptor_recoveries, j["descriptor_recoveries"].get<size_t>());
  EXPECT_EQ(s.keyframes, j["keyframes"].get<size_t>());
  EXPECT_EQ(s.map_points, j["map_points"].get<size_t>());
  EXPECT_EQ(s.objects, j["objects"].get<size_t>());
  EXPECT_EQ(s.guided_matches, j["guided"]["matches"].get<size_t>());
  EXPECT_EQ(s.guided_inliers, j["guided"]["inliers_after_first_optimisation"].get<size_t>());
  EXPECT_EQ(s.local_map_object_keyframes, j["local_map"]["object_keyframes"].get<size_t>());
  EXPECT_EQ(s.local_ba_windows, j["local_ba"]["windows"].get<size_t>());
  EXPECT_EQ(s.local_ba_object_keyframes, j["local_ba"]["object_keyframes"].get<size_t>());
  EXPECT_EQ(s.local_ba_object_keyframes_max, j["local_ba"]["object_keyframes_max_per_window"].get<size_t>());
  EXPECT_EQ(s.guided_drift_frames, j["guided"]["drift_frames"].get<size_t>());
  EXPECT_EQ(s.guided_snaps, j["guided"]["snaps"].get<size_t>());
  EXPECT_EQ(s.guided_snaps_refused, j["guided"]["snaps_refused"].get<size_t>());
  EXPECT_EQ(s.object_fusion_keyframes, j["object_fusion"]["keyframes"].get<size_t>());
  EXPECT_EQ(s.object_fusion_points, j["object_fusion"]["points"].get<size_t>());
  EXPECT_EQ(s.drift_corrections, j["object_fusion"]["drift_corrections"].get<size_t>());
}

// One test, so the synthetic sequence is rendered once (~10 s): the CLI's run against the
// API's sequence reader (one thread, then threaded) and in-memory frames.
TEST(SystemApi, RunsThroughTheApiGiveTheCliFilesByteForByte) {
  const std::string seq = test::TempDir("seq");
  ASSERT_EQ(test::RunVoom("synth --out " + seq + " --preset easy --frames 60 --seed 4").exit_code, 0);
  const std::string cli = test::TempDir("cli");
  const auto r = test::RunVoom("run --sequence " + seq + " --out " + cli + " --sequential");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json cli_stats = nlohmann::json::parse(ReadFile(cli + "/stats.json"));

  const DetectionFile detections = DetectionFile::Read(seq + "/detections.json");
  const TumSequence sequence = TumSequence::Open(seq);
  for (const MappingMode mode : {MappingMode::kSequential, MappingMode::kLockstep}) {
    const std::string label = mode == MappingMode::kSequential ? "sequential" : "lockstep";
    SystemOptions options;
    options.mapping = mode;
    System system(seq + "/camera.yaml", options);
    SequenceOptions run;
    run.detections = &detections;
    size_t calls = 0;
    run.progress = [&calls](size_t done, size_t total) {
      ++calls;
      EXPECT_EQ(done, calls);
      EXPECT_EQ(total, 60u);
    };
    EXPECT_EQ(system.RunSequence(sequence, run), 60u);
    EXPECT_EQ(calls, 60u);
    EXPECT_EQ(system.State(), TrackState::kOk);
    system.Shutdown();
    const std::string api = test::TempDir("api_" + label);
    WriteOutputs(system, api);
    ExpectSameFiles(cli, api, label);
    ExpectStatsEqual(system.Stats(), cli_stats);

    // The readers describe the map that was saved.
    const MapData map = System::LoadMap(api + "/map.voom");
    const auto keyframes = system.Keyframes();
    const auto points = system.MapPoints();
    ASSERT_EQ(keyframes.size(), map.keyframes.size());
    ASSERT_EQ(points.size(), map.points.size());
    EXPECT_EQ(system.Objects().size(), map.objects.size());
    EXPECT_GE(map.objects.size(), 5u);
    for (size_t k = 0; k < keyframes.size(); ++k) {
      EXPECT_EQ(keyframes[k].id, map.keyframes[k].id);
      EXPECT_EQ(keyframes[k].rgb_path, map.keyframes[k].rgb_path);
    }
    for (size_t k = 0; k < points.size(); ++k) {
      EXPECT_EQ(points[k].id, map.points[k].id);
      EXPECT_EQ(points[k].num_keyframes, map.points[k].observations.size());
      EXPECT_EQ(points[k].position, map.points[k].position);
    }
    const auto trajectory = system.Trajectory();
    ASSERT_EQ(trajectory.size(), 60u);
    // The last frame's pose as tracked, near its final (re-expressed) one.
    const auto current = system.CurrentWorldFromCam();
    ASSERT_TRUE(current.has_value());
    EXPECT_LT((current->translation() - trajectory.back().world_from_cam.translation()).norm(), 0.01);
  }

  // In-memory frames, read as a user would (cv::imread) with the detections as values; image
  // paths given so that the map stores them as the CLI's does.
  SystemOptions options;
  options.mapping = MappingMode::kSequential;
  options.sequence_dir = fs::absolute(seq).lexically_normal().string();
  System system(seq + "/camera.yaml", options);
  for (size_t i = 0; i < sequence.size(); ++i) {
    const RgbdEntry& e = sequence.entry(i);
    RgbdFrame frame;
    frame.timestamp = e.rgb_time;
    frame.depth_timestamp = e.depth_time;
    frame.color = cv::imread(sequence.RgbPath(i), cv::IMREAD_UNCHANGED);
    frame.depth = cv::imread(sequence.DepthPath(i), cv::IMREAD_UNCHANGED);  // 16-bit: the System scales it
    if (const FrameDetections* d = detections.Find(e.rgb_path)) frame.detections = d->detections;
    frame.rgb_path = e.rgb_path;
    frame.depth_path = e.depth_path;
    EXPECT_NE(system.Track(std::move(frame)), TrackState::kLost) << i;
  }
  system.Shutdown();
  const std::string api = test::TempDir("api_in_memory");
  WriteOutputs(system, api);
  ExpectSameFiles(cli, api, "in-memory frames");
  ExpectStatsEqual(system.Stats(), cli_stats);
}

// A textured 640x480 frame (noise, blurred so FAST finds corners) on a plane 1.5 m away,
// enough for the map to start on it; `shift` moves the texture by pixels.
RgbdFrame TexturedFrame(double timestamp, int shift = 0) {
  cv::Mat noise(480 + 8, 640 + 8, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(noise, noise, cv::Size(5, 5), 1.2);
  RgbdFrame frame;
  frame.timestamp = timestamp;
  frame.color = noise(cv::Rect(shift, 0, 640, 480)).clone();
  frame.depth = cv::Mat(480, 640, CV_32F, cv::Scalar(1.5));
  return frame;
}

SystemConfig Fr1Config() {
  SystemConfig config;
  config.camera = test::Fr1Camera();
  return config;
}

TEST(SystemApi, BadFramesAreInputErrorsAndLeaveTheSystemUsable) {
  SystemOptions options;
  options.mapping = MappingMode::kSequential;
  System system(Fr1Config(), options);
  const auto expect_input_error = [&](RgbdFrame frame, const std::string& words) {
    try {
      system.Track(std::move(frame));
      ADD_FAILURE() << "no error for: " << words;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  RgbdFrame small = TexturedFrame(0.0);
  cv::resize(small.color, small.color, cv::Size(320, 240));
  expect_input_error(small, "colour image size 320x240 differs from the camera's 640x480");
  RgbdFrame no_depth = TexturedFrame(0.0);
  no_depth.depth = cv::Mat();
  expect_input_error(no_depth, "depth image is empty");
  RgbdFrame wrong_depth = TexturedFrame(0.0);
  wrong_depth.depth.convertTo(wrong_depth.depth, CV_64F);
  expect_input_error(wrong_depth, "depth image must be CV_32FC1 (metres) or CV_16UC1");
  RgbdFrame nan_detection = TexturedFrame(0.0);
  Detection d;
  d.score = 0.9;
  d.x1 = 10, d.y1 = 10, d.x2 = 100, d.y2 = std::numeric_limits<double>::quiet_NaN();
  nan_detection.detections.push_back(d);
  expect_input_error(nan_detection, "frame at t=0.000000: detection 0 has a non-finite number");
  EXPECT_EQ(system.State(), TrackState::kNotInitialised);
  EXPECT_FALSE(system.CurrentWorldFromCam().has_value());

  // The bad frames touched nothing: the map starts on the next good one.
  EXPECT_EQ(system.Track(TexturedFrame(0.0)), TrackState::kOk);
  EXPECT_EQ(system.Track(TexturedFrame(1.0 / 30, 1)), TrackState::kOk);
  ASSERT_TRUE(system.CurrentWorldFromCam().has_value());
  EXPECT_EQ(system.Keyframes().size(), 1u);
  EXPECT_GT(system.MapPoints().size(), 100u);
  EXPECT_TRUE(system.Objects().empty());
  system.Shutdown();
  EXPECT_TRUE(system.IsShutdown());
  EXPECT_NO_THROW(system.Shutdown());
  EXPECT_THROW(system.Track(TexturedFrame(2.0 / 30)), UsageError);
  EXPECT_EQ(system.Trajectory().size(), 2u);
}

TEST(SystemApi, ConfigErrorsComeFromTheConstructor) {
  SystemOptions options;
  options.objects_mode = "sometimes";
  EXPECT_THROW(System(Fr1Config(), options), ConfigError);
  EXPECT_THROW(System(test::TempDir("missing") + "/camera.yaml"), ConfigError);
  SystemConfig config = Fr1Config();
  config.camera.fx = -1;
  EXPECT_THROW(System{config}, ConfigError);
}

// The map and the object map stay in agreement while keyframes, points and objects are culled
// and objects merged: every point-object link names an object of the object map and is in the
// map's index, and objects are observed only from live keyframes, the ones the map's object
// graph lists. Checked before every keyframe's object update and at the end, in both
// deterministic modes, with keyframe culling made frequent.
TEST(SystemApi, MapAndObjectLandmarksAgreeThroughCulling) {
  const std::string seq = test::TempDir("link_seq");
  ASSERT_EQ(test::RunVoom("synth --out " + seq + " --preset easy --frames 120 --seed 2").exit_code, 0);
  const DetectionFile detections = DetectionFile::Read(seq + "/detections.json");
  for (const MappingMode mode : {MappingMode::kSequential, MappingMode::kLockstep}) {
    SystemConfig config = SystemConfig::Load(seq + "/camera.yaml");
    config.mapping.keyframe_redundancy = 0.2;
    SystemOptions options;
    options.mapping = mode;
    System system(config, options);
    std::vector<std::string> problems;
    int checks = 0;
    SystemTestAccess::BeforeEachObjectUpdate(system, [&] {
      ++checks;
      for (const std::string& p : SystemTestAccess::LandmarkLinkProblems(system))
        problems.push_back("before object update " + std::to_string(checks) + ": " + p);
    });
    SequenceOptions run;
    run.detections = &detections;
    system.RunSequence(seq, run);
    system.Shutdown();
    for (const std::string& p : SystemTestAccess::LandmarkLinkProblems(system)) problems.push_back("at the end: " + p);
    const auto keyframes = system.Keyframes();
    const int64_t made = keyframes.back().id + 1;
    size_t attached = 0;
    for (const MapPointInfo& p : system.MapPoints()) attached += p.object_id >= 0 ? 1 : 0;
    std::cout << "[ links ] " << made << " keyframes made, " << keyframes.size() << " kept, " << system.Objects().size()
              << " objects, " << attached << " points attached, " << checks << " checks\n";
    EXPECT_LT(int64_t(keyframes.size()), made) << "no keyframe was culled: the test checks little";
    EXPECT_GT(attached, 100u);
    EXPECT_GE(checks, 5);
    EXPECT_TRUE(problems.empty()) << problems.size() << " problems, the first: " << problems.front();
  }
}

// The fault runs where local mapping updates the objects, in the mapping thread when there is
// one; whatever it throws reaches the caller at its next call as a voom::Error.
TEST(SystemApi, AMappingThreadErrorReachesTheCaller) {
  SystemOptions options;
  options.mapping = MappingMode::kLockstep;
  const SystemConfig config = Fr1Config();
  System system(config, options);
  SystemTestAccess::FailMappingAfterKeyframes(system, 1, [] { throw std::out_of_range("injected fault"); });
  EXPECT_EQ(system.Track(TexturedFrame(0.0)), TrackState::kOk);  // the first keyframe goes to the mapping thread
  // The objects update after the first keyframe's BA (where the fault is) is joined before the
  // frame Mapping.bundleAdjustmentLag frames later; the frames before it track normally.
  const int lag = config.mapping.bundle_adjustment_lag;
  for (int frame = 1; frame < lag; ++frame) {
    EXPECT_EQ(system.Track(TexturedFrame(frame / 30.0, frame)), TrackState::kOk) << frame;
  }
  for (int attempt = 0; attempt < 2; ++attempt) {
    try {
      system.Track(TexturedFrame(lag / 30.0, lag));
      FAIL() << "Track() returned although the mapping thread threw";
    } catch (const InternalError& e) {
      EXPECT_EQ(std::string(e.what()), "local mapping thread: injected fault");
    }
  }
  EXPECT_THROW(system.Shutdown(), InternalError);
  EXPECT_NO_THROW(system.Shutdown());
  EXPECT_EQ(system.Trajectory().size(), size_t(lag));  // what was tracked stays readable
}

TEST(SystemApi, VoomErrorsFromTheMappingThreadKeepTheirType) {
  for (const MappingMode mode : {MappingMode::kSequential, MappingMode::kLockstep, MappingMode::kFree}) {
    SystemOptions options;
    options.mapping = mode;
    System system(Fr1Config(), options);
    SystemTestAccess::FailMappingAfterKeyframes(system, 1, [] { throw OutputError("disk full"); });
    bool thrown = false;
    try {
      system.Track(TexturedFrame(0.0));
      system.Track(TexturedFrame(1.0 / 30, 1));
      system.Shutdown();
    } catch (const OutputError& e) {
      thrown = true;
      EXPECT_EQ(std::string(e.what()), "disk full");
    }
    EXPECT_TRUE(thrown) << int(mode);
  }
}

TEST(SystemApi, OtherErrorsInTheCallersThreadNameIt) {
  SystemOptions options;
  options.mapping = MappingMode::kSequential;
  const SystemConfig config = Fr1Config();
  System system(config, options);
  SystemTestAccess::FailMappingAfterKeyframes(system, 1, [] { throw std::logic_error("bug"); });
  // Inline, the first keyframe's objects update (after its local BA) runs where a lockstep
  // thread's would be joined: before tracking the frame Mapping.bundleAdjustmentLag later.
  const int lag = config.mapping.bundle_adjustment_lag;
  for (int frame = 0; frame < lag; ++frame) {
    EXPECT_EQ(system.Track(TexturedFrame(frame / 30.0, frame)), TrackState::kOk) << frame;
  }
  try {
    system.Track(TexturedFrame(lag / 30.0, lag));
    FAIL() << "no error";
  } catch (const InternalError& e) {
    EXPECT_EQ(std::string(e.what()), "tracking and mapping: bug");
  }
  EXPECT_THROW(system.Track(TexturedFrame((lag + 1) / 30.0, lag + 1)), InternalError);  // kept
}

// A tiny TUM-layout sequence of textured frames, the third colour image corrupt: the prefetch
// thread's error arrives in order, after the good frames were tracked.
TEST(SystemApi, APrefetchThreadErrorReachesTheCallerInOrder) {
  const std::string dir = test::TempDir("bad_sequence");
  fs::create_directories(dir + "/rgb");
  fs::create_directories(dir + "/depth");
  std::ofstream associations(dir + "/associations.txt");
  for (int i = 0; i < 5; ++i) {
    const RgbdFrame frame = TexturedFrame(i / 30.0, i);
    const std::string name = std::to_string(i) + ".png";
    cv::Mat depth16;
    frame.depth.convertTo(depth16, CV_16U, 5000);
    cv::imwrite(dir + "/rgb/" + name, frame.color);
    cv::imwrite(dir + "/depth/" + name, depth16);
    associations << frame.timestamp << " rgb/" << name << " " << frame.timestamp << " depth/" << name << "\n";
  }
  associations.close();
  std::ofstream(dir + "/rgb/2.png") << "not a PNG";
  for (const MappingMode mode : {MappingMode::kSequential, MappingMode::kLockstep}) {
    SystemOptions options;
    options.mapping = mode;
    System system(Fr1Config(), options);
    size_t done = 0;
    SequenceOptions run;
    run.progress = [&done](size_t n, size_t) { done = n; };
    try {
      system.RunSequence(dir, run);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("rgb/2.png"), std::string::npos) << e.what();
    }
    EXPECT_EQ(done, 2u);
    EXPECT_EQ(system.Trajectory().size(), 2u);
    EXPECT_NO_THROW(system.Shutdown());  // a file error is not the System's
  }
}

}  // namespace
}  // namespace voom
