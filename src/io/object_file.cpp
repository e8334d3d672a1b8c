#include "voom/io/object_file.h"

#include <cmath>
#include <fstream>
#include <limits>

#include <nlohmann/json.hpp>

#include "voom/core/atomic_file.h"
#include "voom/core/coco.h"
#include "voom/core/error.h"

namespace voom {

using nlohmann::json;

namespace {
std::vector<double> Numbers(const json& j, size_t n, const std::string& where) {
  if (!j.is_array() || j.size() != n) throw InputError(where + " must be a list of " + std::to_string(n) + " numbers");
  std::vector<double> v;
  for (const auto& x : j) {
    if (!x.is_number() || !std::isfinite(x.get<double>())) throw InputError(where + " must hold finite numbers");
    v.push_back(x.get<double>());
  }
  return v;
}
}  // namespace

ObjectRecord ToObjectRecord(const ObjectData& object) {
  ObjectRecord r;
  r.id = int(object.id);
  r.category = object.category;
  r.shape = "ellipsoid";
  r.center = object.center;
  r.axes = object.axes;
  r.rotation = object.rotation;
  r.observations = int(object.observations.size());
  r.score = object.score;
  r.map_points = object.map_point_ids;
  return r;
}

std::vector<ObjectRecord> ReadObjectFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open object file");
  json root;
  try {
    root = json::parse(in);
  } catch (const json::exception& e) {
    // parse_error for syntax (NaN, truncation), out_of_range for numbers such as 1e400.
    throw InputError(path + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!root.is_object() || !root.contains("objects") || !root["objects"].is_array())
    throw InputError(path + ": expected {\"objects\": [...]}");
  std::vector<ObjectRecord> objects;
  const json& list = root["objects"];
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string where = path + ": object " + std::to_string(i);
    const json& o = list[i];
    if (!o.is_object()) throw InputError(where + " must be an object");
    for (const char* key : {"id", "category", "center", "axes", "rotation"})
      if (!o.contains(key)) throw InputError(where + " has no '" + key + "'");
    ObjectRecord r;
    auto integer = [&](const char* key, int64_t lo, int64_t hi) {
      const json& v = o[key];
      if (!v.is_number_integer()) throw InputError(where + " " + key + " must be an integer");
      // Unsigned JSON integers above INT64_MAX are out of range too.
      if (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(hi))
        throw InputError(where + " " + key + " is out of range");
      const int64_t x = v.get<int64_t>();
      if (x < lo || x > hi)
        throw InputError(where + " " + key + " " + std::to_string(x) + " is out of range [" + std::to_string(lo) +
                         ", " + std::to_string(hi) + "]");
      return x;
    };
    r.id = int(integer("id", std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
    r.category = int(integer("category", 0, kNumCocoCategories - 1));
    if (o.contains("shape")) {
      if (!o["shape"].is_string()) throw InputError(where + " shape must be \"ellipsoid\" or \"box\"");
      r.shape = o["shape"].get<std::string>();
      if (r.shape != "ellipsoid" && r.shape != "box") throw InputError(where + " shape must be ellipsoid or box");
    }
    auto c = Numbers(o["center"], 3, where + " center");
    auto a = Numbers(o["axes"], 3, where + " axes");
    auto q = Numbers(o["rotation"], 4, where + " rotation");
    r.center = {c[0], c[1], c[2]};
    r.axes = {a[0], a[1], a[2]};
    if ((r.axes.array() <= 0).any()) throw InputError(where + " axes must be positive");
    r.rotation = Eigen::Quaterniond(q[3], q[0], q[1], q[2]);
    if (r.rotation.norm() < 1e-6) throw InputError(where + " rotation is a zero quaternion");
    r.rotation.normalize();
    if (o.contains("observations")) r.observations = int(integer("observations", 0, std::numeric_limits<int>::max()));
    if (o.contains("score")) {
      const json& v = o["score"];
      if (!v.is_number() || !std::isfinite(v.get<double>())) throw InputError(where + " score must be a finite number");
      r.score = v.get<double>();
    }
    if (o.contains("map_points")) {
      const json& v = o["map_points"];
      if (!v.is_array()) throw InputError(where + " map_points must be a list of integer ids");
      for (size_t k = 0; k < v.size(); ++k) {
        if (!v[k].is_number_integer() || (v[k].is_number_unsigned() && v[k].get<uint64_t>() > uint64_t(INT64_MAX)))
          throw InputError(where + " map_points[" + std::to_string(k) + "] must be an integer id");
        r.map_points.push_back(v[k].get<int64_t>());
      }
    }
    objects.push_back(r);
  }
  return objects;
}

void WriteObjectFile(const std::string& path, const std::vector<ObjectRecord>& objects, bool estimated) {
  json list = json::array();
  for (const auto& r : objects) {
    json o = {{"id", r.id},
              {"category", r.category},
              {"category_name", CocoName(r.category)},
              {"shape", r.shape},
              {"center", {r.center.x(), r.center.y(), r.center.z()}},
              {"axes", {r.axes.x(), r.axes.y(), r.axes.z()}},
              {"rotation", {r.rotation.x(), r.rotation.y(), r.rotation.z(), r.rotation.w()}}};
    if (estimated) {
      o["observations"] = r.observations;
      o["score"] = r.score;
      o["map_points"] = r.map_points;
    }
    list.push_back(o);
  }
  json root = {{"objects", list}};
  WriteFileAtomically(path, [&](std::ostream& out) { out << root.dump(1) << "\n"; });
}

}  // namespace voom
