// Rolling-shutter rendering: every image row is a global-shutter rendering at its own pose.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <vector>

#include "voom/core/error.h"
#include "voom/synth/generator.h"

namespace voom::synth {
namespace {

constexpr int kWidth = 320, kHeight = 240;

RenderOptions Options(int threads, bool noise) {
  RenderOptions options;
  options.threads = threads;
  options.depth_noise.enabled = noise;
  options.noise_seed = 41;
  return options;
}

// Largest difference between row v of two images (any type, any channel count).
double RowDifference(const cv::Mat& a, const cv::Mat& b, int v) { return cv::norm(a.row(v), b.row(v), cv::NORM_INF); }

void ExpectSame(const RenderedFrame& a, const RenderedFrame& b) {
  EXPECT_EQ(cv::norm(a.color, b.color, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.instances, b.instances, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.true_depth, b.true_depth, cv::NORM_INF), 0);
}

TEST(SynthRollingShutter, EqualRowPosesGiveRenderFrame) {
  const SynthSetup setup = BuildSynthSetup(Preset::kHard, 5, 10, kWidth, kHeight);
  const Rigid3& world_from_cam = setup.trajectory[9].world_from_cam;
  const std::vector<Rigid3> rows(kHeight, world_from_cam);
  for (bool noise : {false, true}) {
    const RenderedFrame global = RenderFrame(setup.scene, setup.camera, world_from_cam, Options(2, noise));
    ExpectSame(RenderFrameRowPoses(setup.scene, setup.camera, rows, Options(1, noise)), global);
    ExpectSame(RenderFrameRowPoses(setup.scene, setup.camera, rows, Options(3, noise)), global);
  }
}

TEST(SynthRollingShutter, NeedsOnePosePerRow) {
  const SynthSetup setup = BuildSynthSetup(Preset::kEasy, 1, 1, kWidth, kHeight);
  const std::vector<Rigid3> rows(kHeight - 1, setup.trajectory[0].world_from_cam);
  EXPECT_THROW(RenderFrameRowPoses(setup.scene, setup.camera, rows, Options(1, false)), ConfigError);
}

// The revisit turn at 6 s (~0.8 rad/s about the vertical) over a 30 ms readout.
TEST(SynthRollingShutter, EachRowIsTheGlobalRenderingAtItsPose) {
  const uint64_t seed = 2;
  const double t = 6.0, readout = 0.03;
  const SynthSetup setup = BuildSynthSetup(Preset::kRevisit, seed, 1, kWidth, kHeight);
  const std::vector<Rigid3> rows = RowPoses(Preset::kRevisit, seed, t, readout, kHeight);
  ASSERT_EQ(rows.size(), size_t(kHeight));
  // Row y at t + (y / height - 1/2) readout: the top row half a readout early, the middle on time.
  for (int v : {0, kHeight / 2, kHeight - 1}) {
    const Rigid3 expected = CameraPose(Preset::kRevisit, seed, t + (double(v) / kHeight - 0.5) * readout);
    EXPECT_EQ(rows[size_t(v)].translation(), expected.translation()) << "row " << v;
    EXPECT_EQ(rows[size_t(v)].rotation().coeffs(), expected.rotation().coeffs()) << "row " << v;
  }
  EXPECT_EQ(rows.front().translation(), CameraPose(Preset::kRevisit, seed, t - readout / 2).translation());
  // The path does rotate over the readout (>= 0.5 deg from the first row to the last).
  const double turn = Eigen::AngleAxisd(rows.front().rotation().inverse() * rows.back().rotation()).angle();
  ASSERT_GT(turn, 0.5 * M_PI / 180) << turn;

  const RenderOptions options = Options(2, false);
  const RenderedFrame rolling = RenderFrameRowPoses(setup.scene, setup.camera, rows, options);
  const Rigid3 middle_pose = CameraPose(Preset::kRevisit, seed, t);
  const RenderedFrame middle = RenderFrame(setup.scene, setup.camera, middle_pose, options);
  for (int v : {0, 1, kHeight / 4, kHeight / 2, 3 * kHeight / 4, kHeight - 1}) {
    const RenderedFrame global = RenderFrame(setup.scene, setup.camera, rows[size_t(v)], options);
    EXPECT_EQ(RowDifference(rolling.color, global.color, v), 0) << "row " << v;
    EXPECT_EQ(RowDifference(rolling.depth, global.depth, v), 0) << "row " << v;
    EXPECT_EQ(RowDifference(rolling.true_depth, global.true_depth, v), 0) << "row " << v;
    EXPECT_EQ(RowDifference(rolling.instances, global.instances, v), 0) << "row " << v;
  }
  // The middle row has the frame's pose; the top and bottom rows do not.
  EXPECT_EQ(RowDifference(rolling.color, middle.color, kHeight / 2), 0);
  EXPECT_EQ(RowDifference(rolling.depth, middle.depth, kHeight / 2), 0);
  for (int v : {0, kHeight - 1}) {
    EXPECT_GT(RowDifference(rolling.color, middle.color, v), 20) << "row " << v;
    EXPECT_GT(RowDifference(rolling.depth, middle.depth, v), 1e-3) << "row " << v;
  }
  // Determinism for any thread count holds per row too.
  const RenderedFrame one = RenderFrameRowPoses(setup.scene, setup.camera, rows, Options(1, true));
  const RenderedFrame three = RenderFrameRowPoses(setup.scene, setup.camera, rows, Options(3, true));
  ExpectSame(one, three);
}

}  // namespace
}  // namespace voom::synth
