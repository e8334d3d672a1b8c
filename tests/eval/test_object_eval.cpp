// 3D IoU of ellipsoids against closed forms, optimal matching on hand-made cases, and the
// `voom eval --objects` CLI.
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/test_support.h"
#include "voom/eval/object_eval.h"
#include "voom/io/object_file.h"

namespace voom::eval {
namespace {

using nlohmann::json;

Ellipsoid Sphere(const Eigen::Vector3d& center, double radius) {
  Ellipsoid e;
  e.center = center;
  e.axes = Eigen::Vector3d::Constant(radius);
  return e;
}

Ellipsoid MakeEllipsoid(const Eigen::Vector3d& center, const Eigen::Vector3d& axes, const Eigen::Quaterniond& q) {
  Ellipsoid e;
  e.center = center;
  e.axes = axes;
  e.rotation = q.normalized();
  return e;
}

// Volume of the lens where two spheres of radii r1, r2 at distance d overlap.
double LensVolume(double r1, double r2, double d) {
  if (d >= r1 + r2) return 0;
  if (d <= std::abs(r1 - r2)) return 4.0 / 3.0 * M_PI * std::pow(std::min(r1, r2), 3);
  return M_PI * std::pow(r1 + r2 - d, 2) * (d * d + 2 * d * r2 - 3 * r2 * r2 + 2 * d * r1 + 6 * r1 * r2 - 3 * r1 * r1) /
         (12 * d);
}

double SphereIoU(double r1, double r2, double d) {
  const double inter = LensVolume(r1, r2, d);
  return inter / (4.0 / 3.0 * M_PI * (r1 * r1 * r1 + r2 * r2 * r2) - inter);
}

const Eigen::Quaterniond kTilted(Eigen::AngleAxisd(0.83, Eigen::Vector3d(0.2, -0.7, 0.5).normalized()));

TEST(EllipsoidIoU, IdenticalIsOne) {
  const Ellipsoid e = MakeEllipsoid(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(0.5, 0.2, 0.1), kTilted);
  EXPECT_NEAR(EllipsoidIoU(e, e), 1.0, 1e-12);
  EXPECT_NEAR(EllipsoidIoU(Sphere(Eigen::Vector3d::Zero(), 2.0), Sphere(Eigen::Vector3d::Zero(), 2.0)), 1.0, 1e-12);
}

TEST(EllipsoidIoU, RotatedEllipsoidAgainstItselfIsOne) {
  // The same solid written with a different frame: rotating by 180 degrees about an own
  // axis, or permuting the axes together with a 90-degree turn, leaves it unchanged.
  const Ellipsoid e = MakeEllipsoid(Eigen::Vector3d(-1, 0.5, 2), Eigen::Vector3d(0.6, 0.3, 0.15), kTilted);
  Ellipsoid flipped = e;
  flipped.rotation = e.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
  EXPECT_NEAR(EllipsoidIoU(e, flipped), 1.0, 1e-9);
  Ellipsoid permuted = e;
  permuted.axes = Eigen::Vector3d(0.3, 0.6, 0.15);
  permuted.rotation = e.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  EXPECT_NEAR(EllipsoidIoU(e, permuted), 1.0, 1e-9);
}

TEST(EllipsoidIoU, DisjointIsZero) {
  const Ellipsoid a = MakeEllipsoid(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.0, 0.2, 0.2), kTilted);
  const Ellipsoid b = MakeEllipsoid(Eigen::Vector3d(3, 0, 0), Eigen::Vector3d(1.0, 0.2, 0.2), kTilted);
  EXPECT_EQ(EllipsoidIoU(a, b), 0.0);
  // Bounding spheres overlap but the thin ellipsoids do not: parallel needles side by side.
  const Ellipsoid n1 = MakeEllipsoid(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.0, 0.05, 0.05),
                                     Eigen::Quaterniond::Identity());
  const Ellipsoid n2 = MakeEllipsoid(Eigen::Vector3d(0, 0.2, 0), Eigen::Vector3d(1.0, 0.05, 0.05),
                                     Eigen::Quaterniond::Identity());
  EXPECT_EQ(EllipsoidIoU(n1, n2), 0.0);
}

TEST(EllipsoidIoU, ConcentricSpheresAreRadiusRatioCubed) {
  for (double r2 : {0.3, 0.5, 0.8, 0.95}) {
    EXPECT_NEAR(EllipsoidIoU(Sphere(Eigen::Vector3d(1, 1, 1), 1.0), Sphere(Eigen::Vector3d(1, 1, 1), r2)),
                r2 * r2 * r2, 1e-12)
        << r2;
  }
  // Nested ellipsoids: the inner one's volume over the outer one's.
  const Ellipsoid outer = MakeEllipsoid(Eigen::Vector3d::Zero(), Eigen::Vector3d(2, 1, 0.5), kTilted);
  const Ellipsoid inner = MakeEllipsoid(Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0.5, 0.25), kTilted);
  EXPECT_NEAR(EllipsoidIoU(outer, inner), 0.125, 1e-12);
}

TEST(EllipsoidIoU, OverlappingSpheresMatchTheLensFormula) {
  for (double d : {0.2, 0.5, 0.9, 1.3, 1.8}) {
    const double expected = SphereIoU(1.0, 1.0, d);
    EXPECT_NEAR(EllipsoidIoU(Sphere(Eigen::Vector3d::Zero(), 1.0), Sphere(Eigen::Vector3d(d, 0, 0), 1.0)), expected,
                5e-3)
        << "d = " << d;
  }
  for (double d : {0.3, 0.8, 1.2}) {
    const double expected = SphereIoU(1.0, 0.6, d);
    EXPECT_NEAR(EllipsoidIoU(Sphere(Eigen::Vector3d::Zero(), 1.0), Sphere(Eigen::Vector3d(0, d, d) / std::sqrt(2), 0.6)),
                expected, 5e-3)
        << "d = " << d;
  }
}

TEST(EllipsoidIoU, AffineImageOfSpheresKeepsTheirIoU) {
  // Two equal ellipsoids with the same frame, offset along their own x axis by half the
  // x semi-axis: the affine map to the unit sphere turns them into unit spheres 0.5 apart,
  // and volume ratios survive affine maps.
  const Eigen::Vector3d axes(0.8, 0.3, 0.2);
  const Ellipsoid a = MakeEllipsoid(Eigen::Vector3d(1, -2, 0.5), axes, kTilted);
  const Ellipsoid b = MakeEllipsoid(a.center + kTilted * Eigen::Vector3d(0.4, 0, 0), axes, kTilted);
  EXPECT_NEAR(EllipsoidIoU(a, b), SphereIoU(1, 1, 0.5), 5e-3);
  // Diagonal offset (0.3, 0.1, 0.1) in axis units: distance sqrt(0.11) between unit spheres.
  const Ellipsoid c = MakeEllipsoid(a.center + kTilted * Eigen::Vector3d(0.24, 0.03, 0.02), axes, kTilted);
  EXPECT_NEAR(EllipsoidIoU(a, c), SphereIoU(1, 1, std::sqrt(0.11)), 5e-3);
}

TEST(EllipsoidIoU, SymmetricAndInvariantToAMotionOfBoth) {
  const Ellipsoid a = MakeEllipsoid(Eigen::Vector3d(0.1, 0.0, 0.2), Eigen::Vector3d(0.5, 0.3, 0.2), kTilted);
  const Ellipsoid b = MakeEllipsoid(Eigen::Vector3d(0.3, 0.15, 0.1), Eigen::Vector3d(0.4, 0.4, 0.1),
                                    Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())));
  const double ab = EllipsoidIoU(a, b);
  EXPECT_GT(ab, 0.05);
  EXPECT_LT(ab, 0.95);
  EXPECT_EQ(ab, EllipsoidIoU(b, a));
  // Equal volumes take the other branch (both directions averaged): still symmetric.
  const Ellipsoid c = MakeEllipsoid(Eigen::Vector3d(0.2, 0.1, 0.0), Eigen::Vector3d(0.2, 0.3, 0.5), kTilted.conjugate());
  EXPECT_EQ(EllipsoidIoU(a, c), EllipsoidIoU(c, a));
  // Moving both by one rigid motion changes only the sampling error.
  const Eigen::Quaterniond q(Eigen::AngleAxisd(2.0, Eigen::Vector3d(1, 1, 0).normalized()));
  const Eigen::Vector3d t(5, -3, 2);
  auto moved = [&](const Ellipsoid& e) { return MakeEllipsoid(q * e.center + t, e.axes, q * e.rotation); };
  EXPECT_NEAR(EllipsoidIoU(moved(a), moved(b)), ab, 5e-3);
  // A finer grid agrees to the stated accuracy.
  EXPECT_NEAR(EllipsoidIoU(a, b, 96), ab, 5e-3);
}

TEST(EllipsoidIoU, BoxIsComparedAsItsInscribedEllipsoid) {
  ObjectRecord box;
  box.shape = "box";
  box.center = Eigen::Vector3d(1, 2, 3);
  box.axes = Eigen::Vector3d(0.4, 0.2, 0.1);
  box.rotation = kTilted;
  const Ellipsoid e = EllipsoidOf(box);
  EXPECT_EQ(e.center, box.center);
  EXPECT_EQ(e.axes, box.axes);
  EXPECT_NEAR(e.Volume(), 4.0 / 3.0 * M_PI * 0.4 * 0.2 * 0.1, 1e-15);
  EXPECT_TRUE(e.Contains(box.center + kTilted * Eigen::Vector3d(0.39, 0, 0)));
  EXPECT_FALSE(e.Contains(box.center + kTilted * Eigen::Vector3d(0.39, 0.19, 0)));  // a box corner region
}

TEST(Matching, HungarianBeatsGreedy) {
  // Greedy takes 0.9 and then nothing; the optimum pairs crosswise for 0.8 + 0.85.
  Eigen::MatrixXd w(2, 2);
  w << 0.9, 0.8, 0.85, 0.0;
  const auto m = MaxWeightMatching(w, 0.0);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0], std::make_pair(size_t{0}, size_t{1}));
  EXPECT_EQ(m[1], std::make_pair(size_t{1}, size_t{0}));
}

TEST(Matching, RectangularThresholdAndEmpty) {
  Eigen::MatrixXd w(3, 4);
  w << 0.12, 0.0, 0.7, 0.0,  //
      0.0, 0.0, 0.6, 0.05,   //
      0.0, 0.0, 0.0, 0.0;    // row 2 overlaps nothing
  auto m = MaxWeightMatching(w, 0.0);
  ASSERT_EQ(m.size(), 2u);
  // 0.7 + 0.05 = 0.75 beats 0.12 + 0.6 = 0.72.
  EXPECT_EQ(m[0], std::make_pair(size_t{0}, size_t{2}));
  EXPECT_EQ(m[1], std::make_pair(size_t{1}, size_t{3}));
  // With a minimum of 0.08 the 0.05 pair is not allowed: 0.12 + 0.6 beats 0.7 alone.
  m = MaxWeightMatching(w, 0.08);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0], std::make_pair(size_t{0}, size_t{0}));
  EXPECT_EQ(m[1], std::make_pair(size_t{1}, size_t{2}));
  // Transposed shape gives the transposed answer.
  const auto mt = MaxWeightMatching(w.transpose(), 0.0);
  ASSERT_EQ(mt.size(), 2u);
  EXPECT_EQ(mt[0], std::make_pair(size_t{2}, size_t{0}));
  EXPECT_EQ(mt[1], std::make_pair(size_t{3}, size_t{1}));
  EXPECT_TRUE(MaxWeightMatching(Eigen::MatrixXd(0, 3), 0.0).empty());
  EXPECT_TRUE(MaxWeightMatching(Eigen::MatrixXd::Zero(2, 2), 0.0).empty());
}

TEST(Matching, OptimalOnRandomSmallCasesByBruteForce) {
  // 4 x 4 weights from a fixed linear congruential sequence, some forbidden (<= 0.3):
  // the Hungarian total equals the best over all 24 permutations.
  uint32_t state = 12345;
  auto next = [&] {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / double(1 << 24);
  };
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::MatrixXd w(4, 4);
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) w(i, j) = next();
    double best = 0;
    std::vector<int> perm = {0, 1, 2, 3};
    do {
      double sum = 0;
      for (int i = 0; i < 4; ++i)
        if (w(i, perm[i]) > 0.3) sum += w(i, perm[i]);
      best = std::max(best, sum);
    } while (std::next_permutation(perm.begin(), perm.end()));
    double got = 0;
    for (const auto& [i, j] : MaxWeightMatching(w, 0.3)) {
      EXPECT_GT(w(i, j), 0.3);
      got += w(i, j);
    }
    EXPECT_NEAR(got, best, 1e-12) << "trial " << trial;
  }
}

ObjectRecord Obj(int id, int category, const Eigen::Vector3d& center, double radius) {
  ObjectRecord r;
  r.id = id;
  r.category = category;
  r.center = center;
  r.axes = Eigen::Vector3d::Constant(radius);
  return r;
}

// Ground truth: cup (41) at x=0, chair (56) at x=3, tv (62) at x=6 (never found).
// Estimates: the cup shifted by 0.2, the chair shifted by 0.5 but labelled couch (57),
// and a false keyboard (66) far away.
struct HandMadeScene {
  std::vector<ObjectRecord> gt = {Obj(1, 41, {0, 0, 0}, 0.5), Obj(2, 56, {3, 0, 0}, 1.0), Obj(3, 62, {6, 0, 0}, 0.4)};
  std::vector<ObjectRecord> est = {Obj(10, 57, {3.5, 0, 0}, 1.0), Obj(11, 41, {0.2, 0, 0}, 0.5),
                                   Obj(12, 66, {0, 5, 0}, 0.3)};
};

TEST(ObjectEval, HandMadeSceneHasTheKnownAnswer) {
  const HandMadeScene s;
  const ObjectEvalResult r = EvaluateObjects(s.gt, s.est);
  EXPECT_EQ(r.gt_count, 3u);
  EXPECT_EQ(r.est_count, 3u);
  ASSERT_EQ(r.matches.size(), 2u);
  EXPECT_EQ(r.matches[0].gt_id, 1);
  EXPECT_EQ(r.matches[0].est_id, 11);
  EXPECT_EQ(r.matches[1].gt_id, 2);
  EXPECT_EQ(r.matches[1].est_id, 10);
  EXPECT_NEAR(r.matches[0].center_error, 0.2, 1e-12);
  EXPECT_NEAR(r.matches[1].center_error, 0.5, 1e-12);
  EXPECT_NEAR(r.mean_center_error, 0.35, 1e-12);
  const double iou_cup = SphereIoU(0.5, 0.5, 0.2), iou_chair = SphereIoU(1, 1, 0.5);
  EXPECT_NEAR(r.matches[0].iou, iou_cup, 5e-3);
  EXPECT_NEAR(r.matches[1].iou, iou_chair, 5e-3);
  EXPECT_NEAR(r.mean_iou, 0.5 * (iou_cup + iou_chair), 5e-3);
  EXPECT_EQ(r.same_category_matches, 1u);
  EXPECT_NEAR(r.precision, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(r.recall, 2.0 / 3.0, 1e-12);
  // Categories 41, 56, 57, 62, 66 in ascending order.
  ASSERT_EQ(r.per_category.size(), 5u);
  const int expected_categories[] = {41, 56, 57, 62, 66};
  const size_t gt_counts[] = {1, 1, 0, 1, 0}, est_counts[] = {1, 0, 1, 0, 1}, matched[] = {1, 1, 0, 0, 0},
               same[] = {1, 0, 0, 0, 0};
  for (size_t k = 0; k < 5; ++k) {
    EXPECT_EQ(r.per_category[k].category, expected_categories[k]);
    EXPECT_EQ(r.per_category[k].gt, gt_counts[k]) << k;
    EXPECT_EQ(r.per_category[k].est, est_counts[k]) << k;
    EXPECT_EQ(r.per_category[k].matched, matched[k]) << k;
    EXPECT_EQ(r.per_category[k].matched_same_class, same[k]) << k;
  }
}

TEST(ObjectEval, SameCategoryAndMinimumIoUOptions) {
  const HandMadeScene s;
  ObjectEvalOptions same;
  same.same_category = true;
  const ObjectEvalResult r = EvaluateObjects(s.gt, s.est, same);
  ASSERT_EQ(r.matches.size(), 1u);
  EXPECT_EQ(r.matches[0].gt_id, 1);
  ObjectEvalOptions strict;
  strict.min_iou = 0.5;  // the cup pair (~0.54) passes, the chair pair (~0.46) does not
  const ObjectEvalResult r2 = EvaluateObjects(s.gt, s.est, strict);
  ASSERT_EQ(r2.matches.size(), 1u);
  EXPECT_EQ(r2.matches[0].est_id, 11);
  const ObjectEvalResult none = EvaluateObjects(s.gt, {});
  EXPECT_TRUE(none.matches.empty());
  EXPECT_EQ(none.mean_iou, 0.0);
  EXPECT_EQ(none.recall, 0.0);
}

TEST(ObjectEval, MatchingIsOptimalNotGreedy) {
  // Unit spheres. The best single pair is A-1 (distance 0.3, IoU 0.63); taking it first,
  // as a greedy matcher would, leaves B-2 (distance 1.5, IoU 0.05): total 0.68. The
  // optimum is A-2 and B-1 (distance 0.6 each, IoU 0.39 + 0.39 = 0.78).
  const std::vector<ObjectRecord> gt = {Obj(1, 0, {0, 0, 0}, 1.0), Obj(2, 0, {0.9, 0, 0}, 1.0)};
  const std::vector<ObjectRecord> est = {Obj(7, 0, {0.3, 0, 0}, 1.0), Obj(8, 0, {-0.6, 0, 0}, 1.0)};
  const ObjectEvalResult r = EvaluateObjects(gt, est);
  ASSERT_EQ(r.matches.size(), 2u);
  EXPECT_EQ(r.matches[0].gt_id, 1);
  EXPECT_EQ(r.matches[0].est_id, 8);
  EXPECT_EQ(r.matches[1].gt_id, 2);
  EXPECT_EQ(r.matches[1].est_id, 7);
}

TEST(ObjectEvalCli, JsonAndTextReport) {
  const std::string dir = test::TempDir("objects");
  const HandMadeScene s;
  WriteObjectFile(dir + "/objects_gt.json", s.gt, false);
  WriteObjectFile(dir + "/objects.json", s.est, true);
  // The hand-made files share one frame.
  const std::string files =
      "--objects-gt '" + dir + "/objects_gt.json' --objects '" + dir + "/objects.json' --no-align";
  const auto r = test::RunVoom("eval " + files + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json j = json::parse(r.output);
  EXPECT_FALSE(j.contains("ate"));
  EXPECT_EQ(j.at("objects_alignment").at("source"), "none");
  EXPECT_EQ(j.at("objects_alignment").at("scale").get<double>(), 1.0);
  const json& o = j.at("objects");
  EXPECT_EQ(o.at("gt_count").get<int>(), 3);
  EXPECT_EQ(o.at("est_count").get<int>(), 3);
  EXPECT_EQ(o.at("matched").get<int>(), 2);
  EXPECT_NEAR(o.at("mean_center_error").get<double>(), 0.35, 1e-9);
  EXPECT_NEAR(o.at("mean_iou").get<double>(), 0.5 * (SphereIoU(0.5, 0.5, 0.2) + SphereIoU(1, 1, 0.5)), 5e-3);
  ASSERT_EQ(o.at("per_category").size(), 5u);
  EXPECT_EQ(o.at("per_category")[0].at("name"), "cup");
  EXPECT_EQ(o.at("per_category")[0].at("matched").get<int>(), 1);

  const auto text = test::RunVoom("eval " + files);
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_NE(text.output.find("ground-truth objects  3"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("matched               2"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("mean centre error     0.350000 m"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("chair"), std::string::npos) << text.output;

  const auto strict = test::RunVoom("eval " + files + " --json --min-iou 0.5 --match-category");
  ASSERT_EQ(strict.exit_code, 0) << strict.output;
  EXPECT_EQ(json::parse(strict.output).at("objects").at("matched").get<int>(), 1);

  const auto missing =
      test::RunVoom("eval --objects-gt '" + dir + "/nope.json' --objects '" + dir + "/objects.json' --no-align");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.output.find("nope.json"), std::string::npos) << missing.output;
  const auto half = test::RunVoom("eval --objects '" + dir + "/objects.json'");
  EXPECT_NE(half.exit_code, 0);
}

// Without trajectories, --transform or --no-align the two object files live in different
// frames: refused with the reason and the remedies, not reported as "0 matched".
TEST(ObjectEvalCli, ObjectsWithoutAnAlignmentAreRefused) {
  const std::string dir = test::TempDir("objects_noalign");
  const HandMadeScene s;
  WriteObjectFile(dir + "/objects_gt.json", s.gt, false);
  WriteObjectFile(dir + "/objects.json", s.est, true);
  const auto r = test::RunVoom("eval --objects-gt '" + dir + "/objects_gt.json' --objects '" + dir + "/objects.json'");
  EXPECT_NE(r.exit_code, 0);
  for (const std::string word : {"--groundtruth", "--estimate", "--transform", "--no-align", "frame"})
    EXPECT_NE(r.output.find(word), std::string::npos) << word << " missing in: " << r.output;
}

// --transform FILE applies gt_from_est to the estimated objects: estimates moved by the
// inverse of a known similarity come back onto the ground truth, and the report states it.
TEST(ObjectEvalCli, TransformFileAlignsTheObjects) {
  const std::string dir = test::TempDir("objects_transform");
  const HandMadeScene s;
  WriteObjectFile(dir + "/objects_gt.json", s.gt, false);
  // gt_from_est: rotation of 90 degrees about z, scale 2, translation (1, 2, 3).
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double scale = 2.0;
  const Eigen::Vector3d translation(1, 2, 3);
  std::vector<ObjectRecord> moved = s.est;
  for (ObjectRecord& o : moved) {
    o.center = rotation.transpose() * (o.center - translation) / scale;
    o.axes /= scale;
    o.rotation = Eigen::Quaterniond(rotation.transpose()) * o.rotation;
  }
  WriteObjectFile(dir + "/objects.json", moved, true);
  {
    std::ofstream t(dir + "/gt_from_est.txt");
    for (int r = 0; r < 3; ++r)
      t << scale * rotation(r, 0) << " " << scale * rotation(r, 1) << " " << scale * rotation(r, 2) << " "
        << translation(r) << "\n";
    t << "0 0 0 1\n";
  }
  const std::string files = "--objects-gt '" + dir + "/objects_gt.json' --objects '" + dir + "/objects.json'";
  const auto aligned = test::RunVoom("eval " + files + " --transform '" + dir + "/gt_from_est.txt' --json");
  ASSERT_EQ(aligned.exit_code, 0) << aligned.output;
  const json j = json::parse(aligned.output);
  EXPECT_EQ(j.at("objects_alignment").at("source"), "transform");
  EXPECT_NEAR(j.at("objects_alignment").at("scale").get<double>(), 2.0, 1e-9);
  EXPECT_NEAR(j.at("objects_alignment").at("translation")[2].get<double>(), 3.0, 1e-9);
  // The same figures as the hand-made scene compared in one frame.
  EXPECT_EQ(j.at("objects").at("matched").get<int>(), 2);
  EXPECT_NEAR(j.at("objects").at("mean_center_error").get<double>(), 0.35, 1e-6);

  const auto unaligned = test::RunVoom("eval " + files + " --no-align --json");
  ASSERT_EQ(unaligned.exit_code, 0) << unaligned.output;
  EXPECT_LT(json::parse(unaligned.output).at("objects").at("matched").get<int>(), 2);

  {
    std::ofstream t(dir + "/bad.txt");
    t << "1 0 0 0\n0 1 0 0\n0 0 1 0\n";
  }
  const auto bad = test::RunVoom("eval " + files + " --transform '" + dir + "/bad.txt'");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("bad.txt"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("16 numbers"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace voom::eval
