// Runs an RGB-D sequence (TUM layout, e.g. from `voom synth`) through voom::System and prints
// one line per frame: "timestamp state tx ty tz qx qy qz qw" (world_from_cam, as tracked), then
// the map's size. Usage: run_sequence SEQUENCE_DIR [CONFIG.yaml]
#include <cstdio>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "voom/system.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s SEQUENCE_DIR [CONFIG.yaml]\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  try {
    const voom::TumSequence sequence = voom::TumSequence::Open(dir);
    voom::SystemOptions options;
    options.objects = false;  // points only: this example passes no detections
    voom::System slam(argc > 2 ? argv[2] : dir + "/camera.yaml", options);
    for (size_t i = 0; i < sequence.size(); ++i) {
      // Frames as a camera driver would hand them over: colour (BGR) and 16-bit depth.
      const cv::Mat color = cv::imread(sequence.RgbPath(i), cv::IMREAD_COLOR);
      const cv::Mat depth = cv::imread(sequence.DepthPath(i), cv::IMREAD_UNCHANGED);
      const double t = sequence.entry(i).rgb_time;
      const voom::TrackState state = slam.Track(color, depth, t);
      const auto pose = slam.CurrentWorldFromCam();
      if (!pose) {
        std::printf("%.6f %s\n", t, voom::ToString(state));
        continue;
      }
      const Eigen::Vector3d& p = pose->translation();
      const Eigen::Quaterniond& q = pose->rotation();
      std::printf("%.6f %s %.4f %.4f %.4f %.4f %.4f %.4f %.4f\n", t, voom::ToString(state), p.x(), p.y(), p.z(),
                  q.x(), q.y(), q.z(), q.w());
    }
    slam.Shutdown();
    std::printf("tracked %zu of %zu frames, %zu keyframes, %zu map points\n", slam.Trajectory().size(),
                sequence.size(), slam.Keyframes().size(), slam.MapPoints().size());
  } catch (const voom::Error& e) {  // InputError, ConfigError, ... (voom/core/error.h)
    std::fprintf(stderr, "run_sequence: %s\n", e.what());
    return 1;
  }
  return 0;
}
