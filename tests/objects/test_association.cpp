// Detection filter, Hungarian assignment and DA1-DA4 association.
#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/config.h"
#include "voom/core/error.h"
#include "voom/io/detections.h"
#include "voom/objects/association.h"
#include "voom/objects/detection_filter.h"
#include "voom/objects/ellipsoid.h"
#include "voom/objects/hungarian.h"

namespace voom {
namespace {

PinholeCamera Camera() { return test::Vga525Camera(); }

Detection MakeRaw(double x1, double y1, double x2, double y2, int category = 41, double score = 0.8) {
  Detection d;
  d.category_id = category;
  d.score = score;
  d.x1 = x1;
  d.y1 = y1;
  d.x2 = x2;
  d.y2 = y2;
  d.ellipse_cx = 0.5 * (x1 + x2);
  d.ellipse_cy = 0.5 * (y1 + y2);
  d.ellipse_w = x2 - x1;
  d.ellipse_h = y2 - y1;
  d.ellipse_theta = 0;
  return d;
}

// ---------------------------------------------------------------------------------------
// Filter.

TEST(DetectionFilter, RejectsWithTheRightReason) {
  const PinholeCamera cam = Camera();
  const ObjectOptions options;
  struct Case {
    Detection d;
    RejectReason reason;
  };
  std::vector<Case> cases;
  cases.push_back({MakeRaw(100, 100, 200, 180), RejectReason::kNone});
  cases.push_back({MakeRaw(100, 100, 100, 180), RejectReason::kZeroSize});
  cases.push_back({MakeRaw(100, 100, 200, 100), RejectReason::kZeroSize});
  Detection nan_box = MakeRaw(100, 100, 200, 180);
  nan_box.x2 = std::nan("");
  cases.push_back({nan_box, RejectReason::kNonFinite});
  Detection nan_ellipse = MakeRaw(100, 100, 200, 180);
  nan_ellipse.ellipse_theta = std::numeric_limits<double>::infinity();
  cases.push_back({nan_ellipse, RejectReason::kNonFinite});
  Detection nan_score = MakeRaw(100, 100, 200, 180);
  nan_score.score = std::nan("");
  cases.push_back({nan_score, RejectReason::kNonFinite});
  Detection flat_ellipse = MakeRaw(100, 100, 200, 180);
  flat_ellipse.ellipse_h = 0;
  cases.push_back({flat_ellipse, RejectReason::kDegenerateEllipse});
  cases.push_back({MakeRaw(2000, 100, 2100, 180), RejectReason::kOutsideImage});
  cases.push_back({MakeRaw(600, 100, 760, 180), RejectReason::kOutsideImage});  // 25% inside
  Detection far_ellipse = MakeRaw(100, 100, 200, 180);
  far_ellipse.ellipse_cx = 5000;
  cases.push_back({far_ellipse, RejectReason::kOutsideImage});
  cases.push_back({MakeRaw(100, 100, 200, 180, 41, 0.19), RejectReason::kLowScore});
  cases.push_back({MakeRaw(100, 100, 110, 110), RejectReason::kTooSmall});  // 100 px^2
  cases.push_back({MakeRaw(0, 0, 600, 400), RejectReason::kTooLarge});      // 78% of the image
  Detection moved = MakeRaw(100, 100, 200, 180);
  moved.ellipse_cx = 300;  // centre far from the box
  cases.push_back({moved, RejectReason::kInconsistent});
  Detection tiny_ellipse = MakeRaw(100, 100, 200, 180);
  tiny_ellipse.ellipse_w = 5;
  tiny_ellipse.ellipse_h = 5;
  cases.push_back({tiny_ellipse, RejectReason::kInconsistent});
  for (size_t i = 0; i < cases.size(); ++i) {
    EXPECT_EQ(CheckDetection(cases[i].d, cam, options), cases[i].reason)
        << "case " << i << ": got " << RejectReasonName(CheckDetection(cases[i].d, cam, options));
  }
  // Thresholds come from the options.
  ObjectOptions strict;
  strict.min_score = 0.9;
  EXPECT_EQ(CheckDetection(MakeRaw(100, 100, 200, 180, 41, 0.8), cam, strict), RejectReason::kLowScore);
}

TEST(DetectionFilter, FlagsBoxesCutByTheImageBorder) {
  const PinholeCamera cam = Camera();
  ObjectOptions options;  // border margin 5 px
  const std::vector<Detection> detections = {MakeRaw(100, 100, 200, 180), MakeRaw(560, 300, 640, 480, 56),
                                             MakeRaw(2, 100, 90, 180, 62), MakeRaw(6, 6, 120, 120, 73)};
  const FilterResult r = FilterDetections(detections, cam, options);
  ASSERT_EQ(r.kept.size(), 4u);
  EXPECT_FALSE(r.kept[0].truncated);
  EXPECT_TRUE(r.kept[1].truncated);   // touches the right and bottom borders
  EXPECT_TRUE(r.kept[2].truncated);   // 2 px from the left border
  EXPECT_FALSE(r.kept[3].truncated);  // 6 px from the borders
  options.border_margin = 10;
  EXPECT_TRUE(FilterDetections(detections, cam, options).kept[3].truncated);
}

TEST(DetectionFilter, DropsDuplicatesKeepingTheHigherScore) {
  const PinholeCamera cam = Camera();
  std::vector<Detection> ds = {
      MakeRaw(100, 100, 200, 200, 41, 0.5),   // 0: dropped by 1 (same category, IoU 0.68)
      MakeRaw(110, 105, 210, 205, 41, 0.9),   // 1: kept
      MakeRaw(150, 100, 250, 200, 41, 0.4),   // 2: IoU with 1 = 0.43 > 0.3 same category -> dropped
      MakeRaw(115, 108, 212, 206, 62, 0.6),   // 3: other category, IoU with 1 ~0.9 > 0.6 -> dropped
      MakeRaw(160, 110, 260, 210, 62, 0.5),   // 4: other category, IoU with 1 ~0.4 < 0.6 -> kept
      MakeRaw(400, 300, 500, 400, 41, 0.3),   // 5: elsewhere -> kept
  };
  const FilterResult r = FilterDetections(ds, cam, ObjectOptions());
  std::vector<int> kept;
  for (const auto& k : r.kept) kept.push_back(k.index);
  EXPECT_EQ(kept, (std::vector<int>{1, 4, 5}));
  ASSERT_EQ(r.rejected.size(), 3u);
  for (const auto& rej : r.rejected) EXPECT_EQ(rej.reason, RejectReason::kDuplicate);
  // Kept detections carry both observation ellipses; without distortion they are the raw ones.
  EXPECT_NEAR(r.kept[0].ellipse.a, 50, 1e-12);
  EXPECT_NEAR(r.kept[0].box_ellipse.center.x(), 160, 1e-12);
  EXPECT_EQ(r.kept[0].Observed(ObservationModel::kM1).a, r.kept[0].box_ellipse.a);
}

TEST(DetectionFilter, RealTumDetectionsFilterPlausibly) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150/detections.json");
  const std::string dir = test::DataPath("tum_fr1_rpy_0_150");
  const SystemConfig config = SystemConfig::Load(dir + "/camera.yaml");
  const DetectionFile file = DetectionFile::Read(dir + "/detections.json");
  ASSERT_EQ(file.frames().size(), 150u);
  size_t total = 0, kept = 0;
  std::map<RejectReason, int> reasons;
  int max_per_frame = 0;
  for (const auto& frame : file.frames()) {
    const FilterResult r = FilterDetections(frame.detections, config.camera, config.objects);
    EXPECT_EQ(r.kept.size() + r.rejected.size(), frame.detections.size());
    total += frame.detections.size();
    kept += r.kept.size();
    max_per_frame = std::max(max_per_frame, int(r.kept.size()));
    for (const auto& rej : r.rejected) reasons[rej.reason]++;
    for (size_t i = 0; i < r.kept.size(); ++i) {
      EXPECT_GE(r.kept[i].score, 0.2);
      EXPECT_GE(r.kept[i].raw_box.Area(), 300.0);
      EXPECT_TRUE(r.kept[i].ellipse.IsFinite());
      EXPECT_GT(r.kept[i].ellipse.b, 0.0);
      for (size_t j = i + 1; j < r.kept.size(); ++j) {
        const double iou = BoxIoU(r.kept[i].raw_box, r.kept[j].raw_box);
        EXPECT_LE(iou, r.kept[i].category == r.kept[j].category ? 0.3 : 0.6);
      }
    }
  }
  EXPECT_EQ(total, 2301u);
  const double per_frame = double(kept) / 150.0;
  // The 0.1-0.2 score band is mostly clutter: about half to three quarters go.
  EXPECT_GT(per_frame, 2.0);
  EXPECT_LT(per_frame, 12.0);
  EXPECT_LE(max_per_frame, 25);
  EXPECT_GT(reasons[RejectReason::kLowScore], 0);
  std::cout << "[ real TUM ] " << total << " detections, kept " << kept << " (" << per_frame << " per frame, max "
            << max_per_frame << "); rejected:";
  for (const auto& [reason, count] : reasons) std::cout << " " << RejectReasonName(reason) << "=" << count;
  std::cout << "\n";
}

// ---------------------------------------------------------------------------------------
// Hungarian.

double BruteForceMinCost(const Eigen::MatrixXd& cost) {
  // Rows <= cols: every row to a distinct column.
  const int n = int(cost.rows()), m = int(cost.cols());
  std::vector<bool> used(m, false);
  double best = 1e300;
  std::function<void(int, double)> rec = [&](int row, double acc) {
    if (row == n) {
      best = std::min(best, acc);
      return;
    }
    for (int j = 0; j < m; ++j) {
      if (used[j]) continue;
      used[j] = true;
      rec(row + 1, acc + cost(row, j));
      used[j] = false;
    }
  };
  rec(0, 0.0);
  return best;
}

double BruteForceMaxScore(const Eigen::MatrixXd& score, const Eigen::Matrix<bool, -1, -1>& valid) {
  const int n = int(score.rows()), m = int(score.cols());
  std::vector<bool> used(m, false);
  double best = 0;
  std::function<void(int, double)> rec = [&](int row, double acc) {
    if (row == n) {
      best = std::max(best, acc);
      return;
    }
    rec(row + 1, acc);  // row unmatched
    for (int j = 0; j < m; ++j) {
      if (used[j] || !valid(row, j)) continue;
      used[j] = true;
      rec(row + 1, acc + score(row, j));
      used[j] = false;
    }
  };
  rec(0, 0.0);
  return best;
}

TEST(Hungarian, MatchesBruteForceOnRandomRectangularMatrices) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-5, 10);
  std::uniform_int_distribution<int> size(1, 6);
  for (int trial = 0; trial < 400; ++trial) {
    const int n = size(rng), m = size(rng);
    Eigen::MatrixXd cost(n, m);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) cost(i, j) = (trial % 3 == 0) ? std::round(u(rng)) : u(rng);  // ties too
    const std::vector<int> a = SolveAssignment(cost);
    ASSERT_EQ(int(a.size()), n);
    std::vector<bool> used(m, false);
    double total = 0;
    int assigned = 0;
    for (int i = 0; i < n; ++i) {
      if (a[i] < 0) continue;
      ASSERT_LT(a[i], m);
      EXPECT_FALSE(used[a[i]]) << "column used twice";
      used[a[i]] = true;
      total += cost(i, a[i]);
      ++assigned;
    }
    EXPECT_EQ(assigned, std::min(n, m));
    const double expected = n <= m ? BruteForceMinCost(cost) : BruteForceMinCost(cost.transpose());
    EXPECT_NEAR(total, expected, 1e-9) << n << "x" << m;

    // Partial matching with validity.
    Eigen::MatrixXd score = (cost.array() + 5.0).matrix();
    Eigen::Matrix<bool, -1, -1> valid(n, m);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) valid(i, j) = u(rng) > 2.5;
    const std::vector<int> b = MaxScoreMatching(score, valid);
    double got = 0;
    std::fill(used.begin(), used.end(), false);
    for (int i = 0; i < n; ++i) {
      if (b[i] < 0) continue;
      EXPECT_TRUE(valid(i, b[i]));
      EXPECT_FALSE(used[b[i]]);
      used[b[i]] = true;
      got += score(i, b[i]);
    }
    EXPECT_NEAR(got, BruteForceMaxScore(score, valid), 1e-9);
  }
}

TEST(Hungarian, EdgeCases) {
  EXPECT_TRUE(SolveAssignment(Eigen::MatrixXd(0, 3)).empty());
  EXPECT_EQ(SolveAssignment(Eigen::MatrixXd(2, 0)), (std::vector<int>{-1, -1}));
  Eigen::MatrixXd one(1, 1);
  one << 3.0;
  EXPECT_EQ(SolveAssignment(one), (std::vector<int>{0}));
  // Greedy would take (0,0) = 1 and then (1,1) = 100; optimal is 2 + 2.
  Eigen::MatrixXd trap(2, 2);
  trap << 1, 2, 2, 100;
  EXPECT_EQ(SolveAssignment(trap), (std::vector<int>{1, 0}));
}

// ---------------------------------------------------------------------------------------
// Association over a synthetic sequence.

ObjectDetection FromEllipse(const Ellipse& e, int category, double score = 0.8) {
  ObjectDetection d;
  d.category = category;
  d.score = score;
  d.ellipse = e;
  d.box = e.BoundingBox();
  d.raw_box = d.box;
  d.box_ellipse = Ellipse::InscribedInBox(d.box);
  return d;
}

struct SceneObject {
  Ellipsoid ellipsoid;
  int category;
};

std::vector<SceneObject> Scene() {
  std::vector<SceneObject> scene(4);
  scene[0].ellipsoid.center = {-0.5, 0.1, 2.5};
  scene[0].ellipsoid.axes = {0.15, 0.1, 0.1};
  scene[0].category = 41;  // cup
  scene[1].ellipsoid.center = {0.0, 0.0, 3.0};
  scene[1].ellipsoid.axes = {0.3, 0.2, 0.05};
  scene[1].category = 62;  // tv
  scene[2].ellipsoid.center = {0.45, 0.2, 2.2};
  scene[2].ellipsoid.axes = {0.1, 0.1, 0.12};
  scene[2].category = 39;  // bottle
  scene[3].ellipsoid.center = {0.1, 0.35, 2.0};
  scene[3].ellipsoid.axes = {0.2, 0.05, 0.1};
  scene[3].ellipsoid.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitY()));
  scene[3].category = 66;  // keyboard
  return scene;
}

Rigid3 CamFromWorldAt(int frame) {
  // Sliding sideways and rotating slightly: world_from_cam.
  const double t = 0.05 * frame;
  const Rigid3 world_from_cam(Eigen::Quaterniond(Eigen::AngleAxisd(-0.04 * frame, Eigen::Vector3d::UnitY())),
                              Eigen::Vector3d(t, 0.01 * frame, 0));
  return world_from_cam.Inverse();
}

TEST(Association, SyntheticSequenceIdentities) {
  const PinholeCamera cam = Camera();
  const std::vector<SceneObject> scene = Scene();
  std::mt19937 rng(12);
  std::normal_distribution<double> noise(0, 2.0);
  std::uniform_real_distribution<double> coin(0, 1);
  const ObjectOptions options;
  int frames_checked = 0, flipped = 0;
  std::map<AssociationMethod, int> correct, wrong, missed_flipped;
  for (int frame = 0; frame < 10; ++frame) {
    const Rigid3 cam_from_world = CamFromWorldAt(frame);
    std::vector<ObjectProjection> objects;
    std::vector<ObjectDetection> detections;
    std::vector<int64_t> truth;
    std::vector<bool> is_flipped;
    for (size_t k = 0; k < scene.size(); ++k) {
      // The map's estimate: slightly off the truth (a few cm).
      Ellipsoid estimate = scene[k].ellipsoid;
      estimate.center += Eigen::Vector3d(0.02, -0.01, 0.03);
      const ProjectionResult est = ProjectEllipsoid(estimate, cam_from_world, cam);
      const ProjectionResult obs = ProjectEllipsoid(scene[k].ellipsoid, cam_from_world, cam);
      ASSERT_TRUE(est.visible() && obs.visible());
      objects.push_back({int64_t(100 + k), scene[k].category, est.ellipse});
      Ellipse e = obs.ellipse;
      e.center += Eigen::Vector2d(noise(rng), noise(rng));
      e = Ellipse::FromAxes(e.center, e.a + noise(rng), e.b + noise(rng), e.angle + 0.02 * noise(rng));
      // A detector class flip on ~30% of detections.
      const bool flip = coin(rng) < 0.3;
      flipped += flip;
      detections.push_back(FromEllipse(e, flip ? 63 : scene[k].category));
      truth.push_back(100 + k);
      is_flipped.push_back(flip);
    }
    // Shuffle detection order; add one false positive far from every object.
    std::vector<size_t> order(detections.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<ObjectDetection> shuffled;
    std::vector<int64_t> shuffled_truth;
    std::vector<bool> shuffled_flip;
    for (size_t i : order) {
      shuffled.push_back(detections[i]);
      shuffled_truth.push_back(truth[i]);
      shuffled_flip.push_back(is_flipped[i]);
    }
    shuffled.push_back(FromEllipse(Ellipse::FromAxes({600, 40}, 15, 10, 0), 41));
    shuffled_truth.push_back(-1);
    shuffled_flip.push_back(false);

    for (AssociationMethod method : {AssociationMethod::kDA1, AssociationMethod::kDA2, AssociationMethod::kDA3,
                                     AssociationMethod::kDA4}) {
      for (ObservationModel model : {ObservationModel::kM1, ObservationModel::kM2}) {
        const std::vector<int> match = AssociateDetections(shuffled, objects, method, model, options);
        ASSERT_EQ(match.size(), shuffled.size());
        for (size_t i = 0; i < match.size(); ++i) {
          const int64_t got = match[i] >= 0 ? objects[match[i]].object_id : -1;
          if (got == shuffled_truth[i]) {
            ++correct[method];
          } else if (got == -1 && shuffled_flip[i]) {
            ++missed_flipped[method];
          } else {
            ++wrong[method];
          }
        }
      }
    }
    ++frames_checked;
  }
  ASSERT_GT(flipped, 3);
  const int total = frames_checked * 5 * 2;
  // DA4 and DA2 are tolerant of class flips: every identity right, the false positive unmatched.
  EXPECT_EQ(correct[AssociationMethod::kDA4], total);
  EXPECT_EQ(correct[AssociationMethod::kDA2], total);
  // DA1 never matches across categories: flipped detections stay unmatched (never wrong).
  EXPECT_EQ(wrong[AssociationMethod::kDA1], 0);
  EXPECT_EQ(missed_flipped[AssociationMethod::kDA1], flipped * 2);
  EXPECT_EQ(correct[AssociationMethod::kDA1], total - flipped * 2);
  // DA3 matches flipped detections only above the cross-category IoU threshold; never wrong.
  EXPECT_EQ(wrong[AssociationMethod::kDA3], 0);
  EXPECT_GE(correct[AssociationMethod::kDA3], total - flipped * 2);
}

TEST(Association, OneToOneUnderAmbiguity) {
  // Two detections of nearly the same place, one object: only one gets it, the better one.
  const ObjectOptions options;
  const Ellipse object_ellipse = Ellipse::FromAxes({300, 200}, 40, 20, 0.1);
  const std::vector<ObjectProjection> objects = {{7, 41, object_ellipse}};
  const std::vector<ObjectDetection> detections = {
      FromEllipse(Ellipse::FromAxes({310, 205}, 40, 20, 0.1), 41),
      FromEllipse(Ellipse::FromAxes({302, 201}, 40, 20, 0.1), 41)};
  for (AssociationMethod method : {AssociationMethod::kDA1, AssociationMethod::kDA2, AssociationMethod::kDA3,
                                   AssociationMethod::kDA4}) {
    const std::vector<int> match = AssociateDetections(detections, objects, method, ObservationModel::kM2, options);
    EXPECT_EQ(match, (std::vector<int>{-1, 0})) << AssociationMethodName(method);
  }
  // NWD threshold: a detection 60 px away is beyond exp(-6) < 0.005.
  const std::vector<ObjectDetection> far = {FromEllipse(Ellipse::FromAxes({360, 200}, 40, 20, 0.1), 41)};
  EXPECT_EQ(AssociateDetections(far, objects, AssociationMethod::kDA4, ObservationModel::kM2, options),
            (std::vector<int>{-1}));
  // DA3 accepts the same label down to IoU 0.1, other labels need 0.3.
  const Ellipse shifted = Ellipse::FromAxes({300 + 52, 200}, 40, 20, 0.1);
  const double iou = BoxIoU(FromEllipse(shifted, 41).box, objects[0].BoundingBox());
  ASSERT_GT(iou, 0.1);
  ASSERT_LT(iou, 0.3);
  EXPECT_EQ(AssociateDetections({FromEllipse(shifted, 41)}, objects, AssociationMethod::kDA3, ObservationModel::kM2,
                                options),
            (std::vector<int>{0}));
  EXPECT_EQ(AssociateDetections({FromEllipse(shifted, 62)}, objects, AssociationMethod::kDA3, ObservationModel::kM2,
                                options),
            (std::vector<int>{-1}));
  EXPECT_EQ(ParseAssociationMethod("da3"), AssociationMethod::kDA3);
  EXPECT_THROW(ParseAssociationMethod("da9"), Error);
  EXPECT_THROW(ParseObservationModel("m3"), Error);
}

}  // namespace
}  // namespace voom
