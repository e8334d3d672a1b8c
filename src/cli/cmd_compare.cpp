// `voom compare REF TEST`: a cloud or mesh against a reference (accuracy, completeness,
// precision / recall / F-score at tau, Chamfer, Hausdorff), or a PNG against a PNG. The
// exit code follows the thresholds given, so a user's regression test is one command:
// 0 = every threshold met, 2 = a threshold missed, 1 = bad input.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli/commands.h"
#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/core/output_set.h"
#include "voom/core/timing.h"
#include "voom/eval/image_compare.h"
#include "voom/eval/transform_file.h"
#include "voom/export/compare.h"

namespace voom::cli {

namespace {

namespace fs = std::filesystem;

constexpr int kThresholdMissed = 2;
constexpr double kUnset = std::numeric_limits<double>::quiet_NaN();

struct CompareArgs {
  std::string ref, test;
  std::string taus = "0.01,0.02,0.05";
  SamplingOptions sampling;
  std::string transform;
  bool align = false;
  IcpOptions icp;
  bool json = false;
  std::string colored;
  double color_max = kUnset;
  // Thresholds (unset = not checked).
  double max_accuracy = kUnset, max_accuracy_mean = kUnset, max_completeness = kUnset, max_chamfer = kUnset,
         max_hausdorff = kUnset, min_precision = kUnset, min_recall = kUnset, min_fscore = kUnset;
  // Images.
  ImageCompareOptions image;
  std::string diff;
};

std::vector<double> ParseTaus(const std::string& text) {
  std::vector<double> taus;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (item.find_first_not_of(" \t") == std::string::npos) continue;
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    while (end && (*end == ' ' || *end == '\t')) ++end;
    if (end == item.c_str() || *end != '\0' || !std::isfinite(v) || !(v > 0))
      throw ConfigError("compare: --tau: '" + item + "' is not a positive distance in metres");
    taus.push_back(v);
  }
  if (taus.empty()) throw ConfigError("compare: --tau needs at least one distance");
  return taus;
}

bool IsPng(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".png";
}

struct Check {
  std::string name;
  double limit, value;
  bool at_most;  // value <= limit passes, else value >= limit
  bool pass() const { return at_most ? value <= limit : value >= limit; }
};

nlohmann::json StatsJson(const DistanceStats& s) {
  return {{"count", s.count}, {"mean", s.mean}, {"median", s.median}, {"p90", s.p90}, {"max", s.max}};
}

nlohmann::json GeometryJson(const Geometry& g) {
  nlohmann::json j = {{"path", g.path}, {"kind", g.is_mesh ? "mesh" : "cloud"}, {"points", g.points.size()},
                      {"dropped_non_finite", g.dropped_non_finite}};
  if (g.is_mesh) {
    j["triangles"] = g.mesh.triangles.size();
    j["area_m2"] = g.area;
    j["samples"] = g.points.size();
  }
  return j;
}

std::string GeometryText(const Geometry& g) {
  char line[256];
  if (g.is_mesh) {
    std::snprintf(line, sizeof(line), "mesh, %zu triangles, %.3f m^2, %zu area samples", g.mesh.triangles.size(),
                  g.area, g.points.size());
  } else {
    std::snprintf(line, sizeof(line), "cloud, %zu points", g.points.size());
  }
  std::string text = line;
  if (g.dropped_non_finite > 0) text += " (" + std::to_string(g.dropped_non_finite) + " non-finite dropped)";
  return text;
}

int Report(const std::vector<Check>& checks, nlohmann::json* json, bool print_json, std::string* text) {
  bool pass = true;
  nlohmann::json list = nlohmann::json::array();
  for (const Check& c : checks) {
    pass = pass && c.pass();
    list.push_back({{"name", c.name}, {"limit", c.limit}, {"value", c.value}, {"pass", c.pass()}});
    char line[256];
    std::snprintf(line, sizeof(line), "  %-26s %.6g %s %.6g: %s\n", c.name.c_str(), c.value, c.at_most ? "<=" : ">=",
                  c.limit, c.pass() ? "ok" : "MISSED");
    *text += line;
  }
  (*json)["thresholds"] = list;
  (*json)["pass"] = pass;
  if (!checks.empty()) *text += pass ? "all thresholds met\n" : "a threshold was missed (exit code 2)\n";
  if (print_json) {
    std::printf("%s\n", json->dump(2).c_str());
  } else {
    std::printf("%s", text->c_str());
  }
  return pass ? 0 : kThresholdMissed;
}

int RunImageCompare(const CompareArgs& args) {
  const ImageComparison c = CompareImageFiles(args.ref, args.test, args.image);
  if (!args.diff.empty()) {
    AtomicPath out(args.diff);
    if (!cv::imwrite(out.temp(), AmplifiedDifference(c))) throw OutputError(args.diff + ": cannot write the image");
    out.Commit();
  }
  nlohmann::json json = {{"ref", args.ref},
                         {"test", args.test},
                         {"kind", "image"},
                         {"width", c.width},
                         {"height", c.height},
                         {"match_fraction", c.match_fraction},
                         {"differing_pixels", c.differing},
                         {"max_difference", c.max_difference},
                         {"mean_difference", c.mean_difference},
                         {"psnr_db", std::isfinite(c.psnr) ? nlohmann::json(c.psnr) : nlohmann::json("inf")},
                         {"pixel_tolerance", args.image.tolerance}};
  char buffer[512];
  std::snprintf(buffer, sizeof(buffer),
                "voom compare: images %dx%d\n  pixels within %d: %.4f%% (%zu differ), largest difference %d, mean "
                "%.3f, PSNR %.2f dB\n",
                c.width, c.height, args.image.tolerance, 100 * c.match_fraction, c.differing, c.max_difference,
                c.mean_difference, c.psnr);
  std::string text = buffer;
  if (!args.diff.empty()) text += "  difference (x16): " + args.diff + "\n";
  const std::vector<Check> checks = {{"match fraction", args.image.min_match, c.match_fraction, false}};
  return Report(checks, &json, args.json, &text);
}

int RunCompare(const CompareArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  if (IsPng(args.ref) != IsPng(args.test))
    throw InputError("compare: " + (IsPng(args.ref) ? args.ref : args.test) +
                     " is an image but the other file is not; compare images with images");
  // Outputs of a voom run, export or render killed while swapping them in are finished first.
  FinishPendingOutputs(args.ref);
  FinishPendingOutputs(args.test);
  if (IsPng(args.ref)) return RunImageCompare(args);

  CompareOptions options;
  options.taus = ParseTaus(args.taus);
  options.Check();
  args.sampling.Check();
  if (args.align) args.icp.Check();
  Eigen::Matrix4d ref_from_test = Eigen::Matrix4d::Identity();
  if (!args.transform.empty()) ref_from_test = TransformMatrix(ReadTransformFile(args.transform));
  const double color_max = std::isnan(args.color_max) ? options.taus.back() : args.color_max;
  if (!args.colored.empty() && !(std::isfinite(color_max) && color_max > 0))
    throw ConfigError("compare: --color-max must be a positive distance");

  const Geometry ref = LoadGeometry(args.ref, args.sampling);
  Geometry test = LoadGeometry(args.test, args.sampling);
  const double load_seconds = MillisecondsSince(start) / 1000.0;
  nlohmann::json json = {{"ref", GeometryJson(ref)}, {"test", GeometryJson(test)}};
  std::string text = "voom compare\n  REF  " + args.ref + ": " + GeometryText(ref) + "\n  TEST " + args.test + ": " +
                     GeometryText(test) + "\n";
  if (args.align) {
    const IcpResult icp = AlignIcp(ref, test, args.icp, ref_from_test);
    ref_from_test = icp.ref_from_test;
    json["icp"] = {{"converged", icp.converged},
                   {"fitness_m2", icp.fitness},
                   {"ref_points", icp.ref_points},
                   {"test_points", icp.test_points}};
    char line[200];
    std::snprintf(line, sizeof(line), "  ICP (point-to-plane, %zu / %zu points): %s, fitness %.3g m^2\n",
                  icp.ref_points, icp.test_points, icp.converged ? "converged" : "NOT converged", icp.fitness);
    text += line;
  }
  // The coloured output stays in TEST's own frame, so it overlays the map it came from.
  const std::vector<Eigen::Vector3d> test_points_own_frame = test.points;
  if (args.align || !args.transform.empty()) {
    TransformGeometry(ref_from_test, &test);
    nlohmann::json rows = nlohmann::json::array();
    std::ostringstream matrix;
    matrix.precision(9);
    for (int r = 0; r < 4; ++r) {
      rows.push_back({ref_from_test(r, 0), ref_from_test(r, 1), ref_from_test(r, 2), ref_from_test(r, 3)});
      matrix << "    " << ref_from_test.row(r) << "\n";
    }
    json["ref_from_test"] = rows;
    text += "  TEST moved into REF's frame by ref_from_test =\n" + matrix.str();
  }

  const auto compare_start = std::chrono::steady_clock::now();
  const SurfaceComparison c = CompareSurfaces(ref, test, options);
  const double compare_seconds = MillisecondsSince(compare_start) / 1000.0;
  json["accuracy"] = StatsJson(c.accuracy);
  json["completeness"] = StatsJson(c.completeness);
  json["chamfer"] = c.chamfer;
  json["hausdorff"] = c.hausdorff;
  nlohmann::json fscores = nlohmann::json::array();
  char line[256];
  const auto stats_line = [&](const char* name, const DistanceStats& s) {
    std::snprintf(line, sizeof(line), "  %-27s mean %.5f  median %.5f  p90 %.5f  max %.5f m\n", name, s.mean,
                  s.median, s.p90, s.max);
    text += line;
  };
  stats_line("accuracy (TEST -> REF)", c.accuracy);
  stats_line("completeness (REF -> TEST)", c.completeness);
  for (const FScore& f : c.fscores) {
    fscores.push_back({{"tau", f.tau}, {"precision", f.precision}, {"recall", f.recall}, {"fscore", f.fscore}});
    std::snprintf(line, sizeof(line), "  tau %.4f m: precision %.4f  recall %.4f  F-score %.4f\n", f.tau, f.precision,
                  f.recall, f.fscore);
    text += line;
  }
  json["fscores"] = fscores;
  std::snprintf(line, sizeof(line), "  chamfer %.5f m  hausdorff %.5f m\n", c.chamfer, c.hausdorff);
  text += line;

  if (!args.colored.empty()) {
    WriteDistanceColoredPly(args.colored, test_points_own_frame, c.test_to_ref, color_max);
    json["colored"] = {{"path", args.colored}, {"color_max", color_max}};
    std::snprintf(line, sizeof(line), "  TEST coloured by distance (blue 0, green %.4g, red >= %.4g m): ",
                  color_max / 2, color_max);
    text += line + args.colored + "\n";
  }

  std::vector<Check> checks;
  const auto add = [&](const char* name, double limit, double value, bool at_most) {
    if (!std::isnan(limit)) checks.push_back({name, limit, value, at_most});
  };
  add("accuracy median", args.max_accuracy, c.accuracy.median, true);
  add("accuracy mean", args.max_accuracy_mean, c.accuracy.mean, true);
  add("completeness median", args.max_completeness, c.completeness.median, true);
  add("chamfer", args.max_chamfer, c.chamfer, true);
  add("hausdorff", args.max_hausdorff, c.hausdorff, true);
  for (const FScore& f : c.fscores) {
    char name[64];
    std::snprintf(name, sizeof(name), "precision @ %.4g m", f.tau);
    add(name, args.min_precision, f.precision, false);
    std::snprintf(name, sizeof(name), "recall @ %.4g m", f.tau);
    add(name, args.min_recall, f.recall, false);
    std::snprintf(name, sizeof(name), "F-score @ %.4g m", f.tau);
    add(name, args.min_fscore, f.fscore, false);
  }
  const double seconds = MillisecondsSince(start) / 1000.0;
  json["seconds"] = seconds;
  json["seconds_reading"] = load_seconds;
  json["seconds_distances"] = compare_seconds;
  std::snprintf(line, sizeof(line), "  %.2f s (reading and sampling %.2f s, distances %.2f s)\n", seconds, load_seconds,
                compare_seconds);
  text += line;
  return Report(checks, &json, args.json, &text);
}

}  // namespace

void AddCompareCommand(CLI::App& app, CommandAction& action) {
  auto args = std::make_shared<CompareArgs>();
  CLI::App* sub = app.add_subcommand("compare", kCompareDescription);
  sub->add_option("REF", args->ref, "reference cloud, mesh or PNG")->required();
  sub->add_option("TEST", args->test, "cloud, mesh or PNG to measure")->required();
  sub->add_option("--tau", args->taus, "comma-separated distance thresholds of precision / recall / F-score, metres")
      ->capture_default_str();
  sub->add_option("--density", args->sampling.density, "mesh area samples per m^2")->capture_default_str();
  sub->add_option("--samples", args->sampling.count, "mesh area samples per mesh (overrides --density)");
  sub->add_option("--seed", args->sampling.seed, "seed of the mesh sampling")->capture_default_str();
  sub->add_option("--transform", args->transform,
                                    "4x4 ref_from_test (16 numbers, row-major) moving TEST into REF's frame");
  sub->add_flag("--align", args->align,
                "refine TEST's pose by point-to-plane ICP (after --transform when given)");
  sub->add_option("--icp-iterations", args->icp.max_iterations, "ICP iteration limit")->capture_default_str();
  sub->add_option("--icp-max-distance", args->icp.max_correspondence_distance,
                  "ICP correspondence distance limit, metres")
      ->capture_default_str();
  sub->add_option("--icp-voxel", args->icp.voxel, "thin both sets to one point per voxel before ICP, metres")
      ->capture_default_str();
  sub->add_flag("--json", args->json, "print one JSON object instead of text");
  sub->add_option("--colored", args->colored,
                  "write TEST's points (in TEST's own frame) coloured by distance to REF (PLY: blue 0, green "
                  "--color-max/2, red >= --color-max; property 'distance' in metres); `voom render --dense` draws it");
  sub->add_option("--color-max", args->color_max, "distance shown red, metres (default: the largest --tau)");
  sub->add_option("--max-accuracy", args->max_accuracy, "fail (exit 2) when the accuracy median exceeds this, m");
  sub->add_option("--max-accuracy-mean", args->max_accuracy_mean, "fail when the accuracy mean exceeds this, m");
  sub->add_option("--max-completeness", args->max_completeness,
                  "fail when the completeness median exceeds this, m");
  sub->add_option("--max-chamfer", args->max_chamfer, "fail when the Chamfer distance exceeds this, m");
  sub->add_option("--max-hausdorff", args->max_hausdorff, "fail when the Hausdorff distance exceeds this, m");
  sub->add_option("--min-precision", args->min_precision, "fail when the precision at any tau is below this");
  sub->add_option("--min-recall", args->min_recall, "fail when the recall at any tau is below this");
  sub->add_option("--min-fscore", args->min_fscore, "fail when the F-score at any tau is below this");
  sub->add_option("--pixel-tolerance", args->image.tolerance, "images: largest channel difference of a matching pixel")
      ->capture_default_str();
  sub->add_option("--min-match", args->image.min_match, "images: fraction of matching pixels needed")
      ->capture_default_str();
  sub->add_option("--diff", args->diff, "images: write the per-pixel difference (x16) as PNG");
  sub->callback([args, &action] { action = [args] { return RunCompare(*args); }; });
}

}  // namespace voom::cli
