// The Python module voom._voom (pybind11): voom::System, the map file and the trajectory
// evaluation with numpy arrays in and out. python/voom/__init__.py re-exports it; the
// documentation users read is in the docstrings here and the README's "Python" section.
//
// Conventions: arrays come back as fresh numpy arrays (copies, float64 unless said); poses
// are world_from_cam, as TUM rows [t tx ty tz qx qy qz qw] or 4x4 matrices. voom's error
// types become the voom.Error hierarchy with the same messages. Every call that can take a
// while (tracking, a sequence, shutdown, readers that wait for local mapping, files) runs
// with the GIL released.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "voom/core/error.h"
#include "voom/eval/trajectory_eval.h"
#include "voom/io/detections.h"
#include "voom/io/object_file.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"
#include "voom/map/map_data.h"
#include "voom/system.h"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace voom::python {
namespace {

// ---------------------------------------------------------------------------------------
// Exceptions: voom.Error(RuntimeError) and one subclass per voom error type. InputError and
// ConfigError are also ValueErrors, OutputError an OSError, so generic handlers catch them.
struct ErrorTypes {
  PyObject* error = nullptr;
  PyObject* input = nullptr;
  PyObject* config = nullptr;
  PyObject* output = nullptr;
  PyObject* usage = nullptr;
  PyObject* internal = nullptr;
};
ErrorTypes g_errors;  // owned by the module (references kept for the process's life)

PyObject* NewError(py::module_& m, const char* name, PyObject* bases, const char* doc) {
  const std::string qualified = std::string("voom.") + name;
  PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc, bases, nullptr);
  if (!type) throw py::error_already_set();
  m.add_object(name, py::handle(type));  // add_object steals nothing: it increfs
  return type;
}

PyObject* Bases(std::initializer_list<PyObject*> bases) {
  PyObject* tuple = PyTuple_New(Py_ssize_t(bases.size()));
  Py_ssize_t i = 0;
  for (PyObject* b : bases) {
    Py_INCREF(b);
    PyTuple_SET_ITEM(tuple, i++, b);
  }
  return tuple;
}

void RegisterErrors(py::module_& m) {
  g_errors.error = NewError(m, "Error", PyExc_RuntimeError,
                            "Base of every error voom reports (voom::Error); str() is voom's message.");
  g_errors.input = NewError(m, "InputError", Bases({g_errors.error, PyExc_ValueError}),
                            "A file or value that cannot be used: missing, unreadable or malformed file (the "
                            "message names it), a frame of the wrong size, dtype or shape.");
  g_errors.config = NewError(m, "ConfigError", Bases({g_errors.error, PyExc_ValueError}),
                             "A camera/config file or key, or an option, that cannot be used (names the key).");
  g_errors.output = NewError(m, "OutputError", Bases({g_errors.error, PyExc_OSError}),
                             "An output file cannot be written.");
  g_errors.usage = NewError(m, "UsageError", g_errors.error,
                            "A call out of order, e.g. System.track() after shutdown().");
  g_errors.internal = NewError(m, "InternalError", g_errors.error,
                               "Something went wrong inside voom (a bug); the message names the thread.");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(g_errors.input, e.what());
    } catch (const ConfigError& e) {
      PyErr_SetString(g_errors.config, e.what());
    } catch (const OutputError& e) {
      PyErr_SetString(g_errors.output, e.what());
    } catch (const UsageError& e) {
      PyErr_SetString(g_errors.usage, e.what());
    } catch (const InternalError& e) {
      PyErr_SetString(g_errors.internal, e.what());
    } catch (const Error& e) {
      PyErr_SetString(g_errors.error, e.what());
    }
  });
}

// ---------------------------------------------------------------------------------------
// Small conversions.

std::string PathString(const py::handle& path) {
  // str or os.PathLike (pathlib.Path), as open() takes.
  return py::str(py::module_::import("os").attr("fspath")(path)).cast<std::string>();
}

bool IsPath(const py::handle& h) {
  return py::isinstance<py::str>(h) || py::hasattr(h, "__fspath__");
}

std::string DtypeName(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

std::string ShapeText(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

py::array_t<double> Matrix4(const Rigid3& pose) {
  py::array_t<double> out({4, 4});
  auto m = out.mutable_unchecked<2>();
  const Eigen::Matrix4d matrix = pose.Matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = matrix(r, c);
  return out;
}

void TumRow(double* row, double t, const Rigid3& pose) {
  const Eigen::Vector3d& p = pose.translation();
  const Eigen::Quaterniond& q = pose.rotation();
  const double v[8] = {t, p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()};
  std::copy(v, v + 8, row);
}

// N x 8 rows [t tx ty tz qx qy qz qw].
py::array_t<double> TumArray(const std::vector<StampedPose>& poses) {
  py::array_t<double> out({py::ssize_t(poses.size()), py::ssize_t(8)});
  double* data = out.mutable_data();
  for (size_t i = 0; i < poses.size(); ++i) TumRow(data + 8 * i, poses[i].timestamp, poses[i].world_from_cam);
  return out;
}

// (timestamps (N,), poses (N, 4, 4)).
py::tuple MatrixArrays(const std::vector<StampedPose>& poses) {
  py::array_t<double> times(py::ssize_t(poses.size()));
  py::array_t<double> matrices({py::ssize_t(poses.size()), py::ssize_t(4), py::ssize_t(4)});
  auto t = times.mutable_unchecked<1>();
  auto m = matrices.mutable_unchecked<3>();
  for (size_t i = 0; i < poses.size(); ++i) {
    t(i) = poses[i].timestamp;
    const Eigen::Matrix4d matrix = poses[i].world_from_cam.Matrix();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m(i, r, c) = matrix(r, c);
  }
  return py::make_tuple(times, matrices);
}

// An N x 8 array of TUM rows back to poses, checked as ReadTumTrajectory checks a file.
std::vector<StampedPose> PosesFromArray(const py::handle& h, const std::string& what) {
  py::array a = py::array::ensure(h);
  if (!a) throw InputError(what + ": expected a trajectory file path or an N x 8 array of TUM rows");
  if (a.dtype().kind() != 'f' && a.dtype().kind() != 'i' && a.dtype().kind() != 'u')
    throw InputError(what + ": a trajectory array must be numeric, got dtype " + DtypeName(a));
  if (a.ndim() != 2 || a.shape(1) != 8)
    throw InputError(what + ": a trajectory array must be N x 8 (t tx ty tz qx qy qz qw), got shape " + ShapeText(a));
  const auto rows = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  const double* d = rows.data();
  std::vector<StampedPose> poses;
  poses.reserve(size_t(a.shape(0)));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    const double* v = d + 8 * i;
    for (int k = 0; k < 8; ++k)
      if (!std::isfinite(v[k])) throw InputError(what + ": row " + std::to_string(i) + ": non-finite value");
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (q.norm() < 1e-6) throw InputError(what + ": row " + std::to_string(i) + ": zero quaternion");
    poses.push_back({v[0], Rigid3(q, Eigen::Vector3d(v[1], v[2], v[3]))});
  }
  return poses;
}

// A path (read as `voom eval` reads it) or an N x 8 array.
std::vector<StampedPose> Trajectory(const py::handle& h, const std::string& what) {
  if (IsPath(h)) {
    const std::string path = PathString(h);
    py::gil_scoped_release release;
    return ReadTumTrajectory(path);
  }
  return PosesFromArray(h, what);
}

// ---------------------------------------------------------------------------------------
// Images: numpy in, cv::Mat headers over the same memory (Track copies them).

cv::Mat ColorMat(const py::handle& h, const std::string& color_order, py::array& keep) {
  if (!py::isinstance<py::array>(h))
    throw InputError("color: expected a numpy array (H x W x 3 uint8), got " +
                     py::str(py::type::of(h).attr("__name__")).cast<std::string>());
  py::array a = py::reinterpret_borrow<py::array>(h);
  if (!a.dtype().is(py::dtype::of<uint8_t>()))
    throw InputError("color: expected dtype uint8 (8-bit colour), got " + DtypeName(a));
  int channels = 0;
  if (a.ndim() == 2) {
    channels = 1;
  } else if (a.ndim() == 3 && (a.shape(2) == 1 || a.shape(2) == 3 || a.shape(2) == 4)) {
    channels = int(a.shape(2));
  } else {
    throw InputError("color: expected shape H x W x 3 (or H x W x 4, H x W grey), got " + ShapeText(a));
  }
  if (color_order != "bgr" && color_order != "rgb")
    throw InputError("color_order: expected 'bgr' or 'rgb', got '" + color_order + "'");
  keep = py::array_t<uint8_t, py::array::c_style>::ensure(a);
  cv::Mat mat(int(a.shape(0)), int(a.shape(1)), CV_8UC(channels), keep.mutable_data());
  if (color_order == "rgb" && channels >= 3) {
    cv::Mat bgr;
    cv::cvtColor(mat, bgr, channels == 3 ? cv::COLOR_RGB2BGR : cv::COLOR_RGBA2BGRA);
    return bgr;
  }
  return mat;
}

cv::Mat DepthMat(const py::handle& h, py::array& keep) {
  if (!py::isinstance<py::array>(h))
    throw InputError("depth: expected a numpy array (H x W uint16 raw or float32 metres), got " +
                     py::str(py::type::of(h).attr("__name__")).cast<std::string>());
  py::array a = py::reinterpret_borrow<py::array>(h);
  const bool u16 = a.dtype().is(py::dtype::of<uint16_t>());
  const bool f32 = a.dtype().is(py::dtype::of<float>());
  if (!u16 && !f32)
    throw InputError("depth: expected dtype uint16 (raw sensor units, divided by DepthMapFactor) or float32 "
                     "(metres), got " + DtypeName(a));
  if (!(a.ndim() == 2 || (a.ndim() == 3 && a.shape(2) == 1)))
    throw InputError("depth: expected shape H x W, got " + ShapeText(a));
  if (u16) {
    keep = py::array_t<uint16_t, py::array::c_style>::ensure(a);
    return cv::Mat(int(a.shape(0)), int(a.shape(1)), CV_16UC1, keep.mutable_data());
  }
  keep = py::array_t<float, py::array::c_style>::ensure(a);
  return cv::Mat(int(a.shape(0)), int(a.shape(1)), CV_32FC1, keep.mutable_data());
}

py::array MatToArray(const cv::Mat& mat) {
  cv::Mat m = mat.isContinuous() ? mat : mat.clone();
  std::vector<py::ssize_t> shape = {m.rows, m.cols};
  if (m.channels() > 1) shape.push_back(m.channels());
  if (m.depth() == CV_8U) {
    py::array_t<uint8_t> out(shape);
    std::memcpy(out.mutable_data(), m.data, m.total() * m.elemSize());
    return std::move(out);
  }
  if (m.depth() == CV_16U) {
    py::array_t<uint16_t> out(shape);
    std::memcpy(out.mutable_data(), m.data, m.total() * m.elemSize());
    return std::move(out);
  }
  if (m.depth() == CV_32F) {
    py::array_t<float> out(shape);
    std::memcpy(out.mutable_data(), m.data, m.total() * m.elemSize());
    return std::move(out);
  }
  throw InternalError("python: unexpected image type");
}

// Depth as stored: 16-bit single channel, checked and read as the sequence reader reads it.
cv::Mat ReadRawDepth(const std::string& path) {
  cv::Mat metres = ReadDepthImage(path, 1.0);  // the raw values, exactly, as float
  cv::Mat raw;
  metres.convertTo(raw, CV_16U);
  return raw;
}

// ---------------------------------------------------------------------------------------
// Detections: voom.Detection objects or dicts shaped like the VOOM JSON entries
// {"category_id", "detection_score", "bbox": [x1, y1, x2, y2], "ellipse": [cx, cy, w, h, theta]}.

double Number(const py::handle& h, const std::string& what) {
  if (py::isinstance<py::str>(h) || py::isinstance<py::bytes>(h)) throw InputError(what + ": expected a number");
  try {
    return h.cast<double>();
  } catch (const py::cast_error&) {
    throw InputError(what + ": expected a number");
  }
}

std::vector<double> Numbers(const py::handle& h, size_t n, const std::string& what) {
  std::vector<double> out;
  if (!py::isinstance<py::sequence>(h) && !py::isinstance<py::array>(h))
    throw InputError(what + ": expected " + std::to_string(n) + " numbers");
  for (const py::handle item : h) out.push_back(Number(item, what));
  if (out.size() != n) throw InputError(what + ": expected " + std::to_string(n) + " numbers, got " +
                                        std::to_string(out.size()));
  return out;
}

Detection DetectionFromPython(const py::handle& h, size_t index) {
  const std::string what = "detections[" + std::to_string(index) + "]";
  if (py::isinstance<Detection>(h)) return h.cast<Detection>();
  if (!py::isinstance<py::dict>(h))
    throw InputError(what + ": expected a voom.Detection or a dict with category_id, detection_score, bbox, ellipse");
  const py::dict d = py::reinterpret_borrow<py::dict>(h);
  for (const char* key : {"category_id", "bbox", "ellipse"})
    if (!d.contains(key)) throw InputError(what + ": missing key '" + key + "'");
  if (!d.contains("detection_score") && !d.contains("score"))
    throw InputError(what + ": missing key 'detection_score'");
  Detection det;
  const double category = Number(d["category_id"], what + ".category_id");
  if (category != std::floor(category)) throw InputError(what + ".category_id: expected an integer");
  det.category_id = int(category);
  det.score = Number(d.contains("detection_score") ? d["detection_score"] : d["score"], what + ".detection_score");
  const auto box = Numbers(d["bbox"], 4, what + ".bbox");
  det.x1 = box[0], det.y1 = box[1], det.x2 = box[2], det.y2 = box[3];
  const auto e = Numbers(d["ellipse"], 5, what + ".ellipse");
  det.ellipse_cx = e[0], det.ellipse_cy = e[1], det.ellipse_w = e[2], det.ellipse_h = e[3], det.ellipse_theta = e[4];
  return det;
}

std::vector<Detection> DetectionsFromPython(const py::handle& h) {
  std::vector<Detection> out;
  if (h.is_none()) return out;
  if (!py::isinstance<py::sequence>(h) || py::isinstance<py::str>(h))
    throw InputError("detections: expected a list of voom.Detection or dicts, or None");
  size_t i = 0;
  for (const py::handle item : h) out.push_back(DetectionFromPython(item, i++));
  return out;
}

py::dict DetectionDict(const Detection& d) {
  py::dict out;
  out["category_id"] = d.category_id;
  out["detection_score"] = d.score;
  out["bbox"] = py::make_tuple(d.x1, d.y1, d.x2, d.y2);
  out["ellipse"] = py::make_tuple(d.ellipse_cx, d.ellipse_cy, d.ellipse_w, d.ellipse_h, d.ellipse_theta);
  return out;
}

// ---------------------------------------------------------------------------------------
// Map contents as dicts of arrays (one row per keyframe / point / object).

// {timestamps, poses (N x 4 x 4 world_from_cam), tum (N x 8), rgb_paths, depth_paths} of
// keyframes or tracked frames.
template <class Imaged>
py::dict ImagedPosesDict(const std::vector<Imaged>& items) {
  const py::ssize_t n = py::ssize_t(items.size());
  py::array_t<double> times(n), poses({n, py::ssize_t(4), py::ssize_t(4)}), tum({n, py::ssize_t(8)});
  py::list rgb, depth;
  for (py::ssize_t i = 0; i < n; ++i) {
    const Imaged& k = items[size_t(i)];
    times.mutable_at(i) = k.timestamp;
    const Eigen::Matrix4d m = k.world_from_cam.Matrix();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) poses.mutable_at(i, r, c) = m(r, c);
    TumRow(tum.mutable_data(i, 0), k.timestamp, k.world_from_cam);
    rgb.append(k.rgb_path);
    depth.append(k.depth_path);
  }
  py::dict out;
  out["timestamps"] = times;
  out["poses"] = poses;
  out["tum"] = tum;
  out["rgb_paths"] = rgb;
  out["depth_paths"] = depth;
  return out;
}

py::dict KeyframesDict(const std::vector<KeyframeInfo>& keyframes) {
  const py::ssize_t n = py::ssize_t(keyframes.size());
  py::array_t<int64_t> ids(n), num_points(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    ids.mutable_at(i) = keyframes[size_t(i)].id;
    num_points.mutable_at(i) = int64_t(keyframes[size_t(i)].num_points);
  }
  py::dict out;
  out["ids"] = ids;
  for (const auto& [key, value] : ImagedPosesDict(keyframes)) out[key] = value;
  out["num_points"] = num_points;
  return out;
}

py::dict PointsDict(const std::vector<MapPointInfo>& points) {
  const py::ssize_t n = py::ssize_t(points.size());
  py::array_t<int64_t> ids(n), num_keyframes(n), object_ids(n);
  py::array_t<double> positions({n, py::ssize_t(3)});
  py::array_t<uint8_t> colors({n, py::ssize_t(3)});
  for (py::ssize_t i = 0; i < n; ++i) {
    const MapPointInfo& p = points[size_t(i)];
    ids.mutable_at(i) = p.id;
    num_keyframes.mutable_at(i) = int64_t(p.num_keyframes);
    object_ids.mutable_at(i) = p.object_id;
    for (int k = 0; k < 3; ++k) {
      positions.mutable_at(i, k) = p.position[k];
      colors.mutable_at(i, k) = p.color[size_t(k)];
    }
  }
  py::dict out;
  out["ids"] = ids;
  out["positions"] = positions;
  out["colors"] = colors;
  out["num_keyframes"] = num_keyframes;
  out["object_ids"] = object_ids;
  return out;
}

py::dict ObjectsDict(const std::vector<ObjectRecord>& objects) {
  const py::ssize_t n = py::ssize_t(objects.size());
  py::array_t<int64_t> ids(n), categories(n), observations(n);
  py::array_t<double> scores(n), centers({n, py::ssize_t(3)}), axes({n, py::ssize_t(3)}),
      rotations({n, py::ssize_t(4)}), matrices({n, py::ssize_t(3), py::ssize_t(3)});
  py::list names, map_points;
  for (py::ssize_t i = 0; i < n; ++i) {
    const ObjectRecord& o = objects[size_t(i)];
    ids.mutable_at(i) = o.id;
    categories.mutable_at(i) = o.category;
    observations.mutable_at(i) = o.observations;
    scores.mutable_at(i) = o.score;
    for (int k = 0; k < 3; ++k) {
      centers.mutable_at(i, k) = o.center[k];
      axes.mutable_at(i, k) = o.axes[k];
    }
    const double q[4] = {o.rotation.x(), o.rotation.y(), o.rotation.z(), o.rotation.w()};
    for (int k = 0; k < 4; ++k) rotations.mutable_at(i, k) = q[k];
    const Eigen::Matrix3d r = o.rotation.normalized().toRotationMatrix();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) matrices.mutable_at(i, a, b) = r(a, b);
    py::array_t<int64_t> points(py::ssize_t(o.map_points.size()));
    std::copy(o.map_points.begin(), o.map_points.end(), points.mutable_data());
    map_points.append(points);
  }
  py::dict out;
  out["ids"] = ids;
  out["categories"] = categories;
  out["centers"] = centers;
  out["axes"] = axes;
  out["rotations"] = rotations;
  out["rotation_matrices"] = matrices;
  out["scores"] = scores;
  out["observations"] = observations;
  out["map_points"] = map_points;
  return out;
}

py::array_t<int64_t> EdgesArray(const std::vector<CovisibilityEdgeData>& edges) {
  py::array_t<int64_t> out({py::ssize_t(edges.size()), py::ssize_t(3)});
  for (size_t i = 0; i < edges.size(); ++i) {
    out.mutable_at(i, 0) = edges[i].keyframe_a;
    out.mutable_at(i, 1) = edges[i].keyframe_b;
    out.mutable_at(i, 2) = edges[i].weight;
  }
  return out;
}

py::dict CameraDict(const PinholeCamera& c, double depth_map_factor, double bf) {
  py::dict out;
  out["fx"] = c.fx, out["fy"] = c.fy, out["cx"] = c.cx, out["cy"] = c.cy;
  out["k1"] = c.k1, out["k2"] = c.k2, out["p1"] = c.p1, out["p2"] = c.p2, out["k3"] = c.k3;
  out["width"] = c.width, out["height"] = c.height;
  out["depth_map_factor"] = depth_map_factor;
  out["bf"] = bf;
  return out;
}

// A map (map.voom or System.map()) read back as the System's readers give it.
std::vector<KeyframeInfo> KeyframeInfos(const MapData& map) {
  std::vector<KeyframeInfo> out;
  for (const KeyframeData& k : map.keyframes) {
    KeyframeInfo info;
    info.id = k.id;
    info.timestamp = k.timestamp;
    info.world_from_cam = k.world_from_cam;
    info.num_points = size_t(std::count_if(k.keypoint_point_ids.begin(), k.keypoint_point_ids.end(),
                                           [](int64_t id) { return id >= 0; }));
    info.rgb_path = k.rgb_path;
    info.depth_path = k.depth_path;
    out.push_back(std::move(info));
  }
  return out;
}

std::vector<MapPointInfo> PointInfos(const MapData& map) {
  std::vector<MapPointInfo> out;
  for (const MapPointData& p : map.points) {
    MapPointInfo info;
    info.id = p.id;
    info.position = p.position;
    info.color = p.color;
    info.num_keyframes = p.observations.size();
    info.object_id = p.object_id;
    out.push_back(info);
  }
  return out;
}

std::vector<ObjectRecord> ObjectRecords(const MapData& map) {
  std::vector<ObjectRecord> out;
  for (const ObjectData& d : map.objects) out.push_back(ToObjectRecord(d));
  return out;
}

std::vector<StampedPose> KeyframePoses(const MapData& map) {
  std::vector<StampedPose> out;
  for (const KeyframeData& k : map.keyframes) out.push_back({k.timestamp, k.world_from_cam});
  return out;
}

// ---------------------------------------------------------------------------------------
// voom.System: the C++ System behind a mutex, so Python threads that call it at once (the
// GIL is released during calls) take turns, as System's one-caller rule asks. The GIL is
// always released before the mutex is taken (a progress callback holds the mutex and takes
// the GIL).

MappingMode ParseMappingMode(const std::string& text) {
  if (text == "sequential") return MappingMode::kSequential;
  if (text == "lockstep") return MappingMode::kLockstep;
  if (text == "free") return MappingMode::kFree;
  throw ConfigError("mapping: expected 'lockstep' (default), 'sequential' or 'free', got '" + text + "'");
}

std::string OverrideValue(const py::handle& v) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "1" : "0";
  if (py::isinstance<py::float_>(v)) {
    return py::repr(v).cast<std::string>();  // shortest text that reads back to the same double
  }
  return py::str(v).cast<std::string>();
}

class PySystem {
 public:
  PySystem(const py::object& config, const std::string& mapping, bool objects, std::optional<std::string> objects_mode,
           std::optional<std::string> association, std::optional<std::string> observation,
           std::optional<py::object> sequence_dir, std::optional<py::dict> overrides) {
    if (!IsPath(config)) throw ConfigError("config: expected the path of a camera/config file (str or os.PathLike)");
    const std::string path = PathString(config);
    SystemOptions options;
    options.mapping = ParseMappingMode(mapping);
    options.objects = objects;
    options.objects_mode = objects_mode.value_or("");
    options.association = association.value_or("");
    options.observation = observation.value_or("");
    if (sequence_dir) options.sequence_dir = fs::absolute(PathString(*sequence_dir)).lexically_normal().string();
    std::vector<std::pair<std::string, std::string>> sets;
    if (overrides)
      for (const auto& [key, value] : *overrides) sets.emplace_back(py::str(key).cast<std::string>(), OverrideValue(value));
    py::gil_scoped_release release;
    SystemConfig loaded = SystemConfig::Load(path);
    for (const auto& [key, value] : sets) {
      try {
        loaded.Set(key, value);
      } catch (const ConfigError& e) {  // "--set K=V: why", the CLI's words, told as the keyword
        std::string what = e.what();
        if (what.rfind("--set ", 0) == 0) what = "overrides: " + what.substr(6);
        throw ConfigError(what);
      }
    }
    system_ = std::make_unique<System>(std::move(loaded), options);
  }

  System& system() { return *system_; }
  std::mutex& mutex() { return mutex_; }

  // Runs f(system) with the GIL released and the mutex held.
  template <class F>
  auto Call(F&& f) {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    return f(*system_);
  }

 private:
  std::unique_ptr<System> system_;
  std::mutex mutex_;
};

// Destroying a System drains local mapping and joins its threads (seconds, in the threaded
// modes): the GIL is released meanwhile, unless the interpreter is shutting down.
struct ReleaseGilDelete {
  void operator()(PySystem* system) const {
#if PY_VERSION_HEX >= 0x030D0000
    const bool finalizing = Py_IsFinalizing();
#else
    const bool finalizing = _Py_IsFinalizing();
#endif
    if (PyGILState_Check() && !finalizing) {
      py::gil_scoped_release release;
      delete system;
    } else {
      delete system;
    }
  }
};

// The sequence's detections as `voom run` finds them: "auto" = SEQUENCE/detections.json when
// present; None or "none" = no detections; else a file path.
std::unique_ptr<DetectionFile> SequenceDetections(const py::object& detections, const std::string& sequence_dir) {
  std::string path;
  if (detections.is_none()) return nullptr;
  if (IsPath(detections)) path = PathString(detections);
  else throw InputError("detections: expected 'auto', None, 'none' or the path of a VOOM detection file");
  if (path == "none") return nullptr;
  if (path == "auto") {
    const fs::path candidate = fs::path(sequence_dir) / "detections.json";
    if (!fs::exists(candidate)) return nullptr;
    path = candidate.string();
  }
  py::gil_scoped_release release;
  return std::make_unique<DetectionFile>(DetectionFile::Read(path));
}

void WriteOutputs(const System& system, const std::string& dir) {
  fs::create_directories(dir);
  WriteTumTrajectory((fs::path(dir) / "trajectory.txt").string(), system.Trajectory());
  WriteTumTrajectory((fs::path(dir) / "keyframes.txt").string(), system.KeyframeTrajectory());
  system.SaveMap((fs::path(dir) / "map.voom").string());
  WriteObjectFile((fs::path(dir) / "objects.json").string(), system.Objects(), true);
}

py::dict StatsDict(const RunStats& s) {
  py::dict timing;
  for (const auto& [stage, t] : s.timing) {
    py::dict d;
    d["count"] = t.count, d["median_ms"] = t.median_ms, d["p90_ms"] = t.p90_ms, d["mean_ms"] = t.mean_ms,
    d["total_ms"] = t.total_ms;
    timing[py::str(stage)] = d;
  }
  py::dict out;
  out["frames"] = s.frames, out["tracked_frames"] = s.tracked, out["lost_frames"] = s.lost;
  out["relocalised"] = s.relocalised, out["keyframes"] = s.keyframes, out["map_points"] = s.map_points;
  out["descriptor_recoveries"] = s.descriptor_recoveries;
  out["objects"] = s.objects;
  py::dict guided;
  guided["matches"] = s.guided_matches, guided["frames"] = s.guided_frames;
  guided["median_per_frame"] = s.guided_median_per_frame;
  guided["inliers_after_first_optimisation"] = s.guided_inliers;
  guided["median_age_keyframes"] = s.guided_median_age_keyframes;
  guided["drift_frames"] = s.guided_drift_frames, guided["snaps"] = s.guided_snaps;
  guided["snaps_refused"] = s.guided_snaps_refused;
  out["guided"] = guided;
  py::dict local_map;
  local_map["object_keyframes"] = s.local_map_object_keyframes;
  local_map["object_keyframes_median_per_frame"] = s.local_map_object_keyframes_median;
  out["local_map"] = local_map;
  py::dict local_ba;
  local_ba["windows"] = s.local_ba_windows, local_ba["object_keyframes"] = s.local_ba_object_keyframes;
  local_ba["object_keyframes_median_per_window"] = s.local_ba_object_keyframes_median;
  local_ba["object_keyframes_max_per_window"] = s.local_ba_object_keyframes_max;
  out["local_ba"] = local_ba;
  out["timing_ms"] = timing;
  return out;
}

// ---------------------------------------------------------------------------------------
// Evaluation results as dicts: the keys of `voom eval --json` (ate / rpe) plus arrays.

py::dict AteDict(const AteResult& ate) {
  const Eigen::Quaterniond q(ate.gt_from_est.rotation);
  const auto& s = ate.stats;
  py::dict out;
  out["pairs"] = s.count, out["rmse"] = s.rmse, out["mean"] = s.mean, out["median"] = s.median;
  out["std"] = s.std, out["min"] = s.min, out["max"] = s.max, out["scale"] = ate.gt_from_est.scale;
  out["rotation"] = py::make_tuple(q.x(), q.y(), q.z(), q.w());
  const Eigen::Vector3d& t = ate.gt_from_est.translation;
  out["translation"] = py::make_tuple(t.x(), t.y(), t.z());
  py::array_t<double> gt_from_est({4, 4});
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      gt_from_est.mutable_at(r, c) =
          r < 3 ? (c < 3 ? ate.gt_from_est.scale * ate.gt_from_est.rotation(r, c) : t[r]) : (c < 3 ? 0.0 : 1.0);
  out["gt_from_est"] = gt_from_est;
  const py::ssize_t n = py::ssize_t(ate.pairs.size());
  py::array_t<double> errors(n), gt_times(n), est_times(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    errors.mutable_at(i) = ate.pairs[size_t(i)].error;
    gt_times.mutable_at(i) = ate.pairs[size_t(i)].gt_time;
    est_times.mutable_at(i) = ate.pairs[size_t(i)].est_time;
  }
  out["errors"] = errors, out["gt_times"] = gt_times, out["est_times"] = est_times;
  return out;
}

py::dict RpeDict(const RpeResult& rpe) {
  const auto& t = rpe.trans;
  const auto& r = rpe.rot_deg;
  py::dict out;
  out["pairs"] = t.count, out["delta"] = rpe.options.delta, out["unit"] = DeltaUnitName(rpe.options.unit);
  out["trans_rmse"] = t.rmse, out["trans_mean"] = t.mean, out["trans_median"] = t.median, out["trans_std"] = t.std;
  out["trans_min"] = t.min, out["trans_max"] = t.max;
  out["rot_rmse_deg"] = r.rmse, out["rot_mean_deg"] = r.mean, out["rot_median_deg"] = r.median;
  out["rot_std_deg"] = r.std, out["rot_min_deg"] = r.min, out["rot_max_deg"] = r.max;
  const py::ssize_t n = py::ssize_t(rpe.pairs.size());
  py::array_t<double> trans(n), rot(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    trans.mutable_at(i) = rpe.pairs[size_t(i)].trans_error;
    rot.mutable_at(i) = rpe.pairs[size_t(i)].rot_error_rad;
  }
  out["trans_errors"] = trans, out["rot_errors_rad"] = rot;
  return out;
}

// Both trajectories as `voom eval` takes them: not empty.
std::pair<std::vector<StampedPose>, std::vector<StampedPose>> EvalInputs(const py::handle& gt, const py::handle& est) {
  auto g = Trajectory(gt, "groundtruth");
  auto e = Trajectory(est, "estimate");
  if (g.empty()) throw InputError((IsPath(gt) ? PathString(gt) : std::string("groundtruth")) +
                                  ": no poses in the ground-truth trajectory");
  if (e.empty()) throw InputError((IsPath(est) ? PathString(est) : std::string("estimate")) +
                                  ": no poses in the estimated trajectory");
  return {std::move(g), std::move(e)};
}

}  // namespace

void Bind(py::module_& m) {
  RegisterErrors(m);

  py::enum_<TrackState>(m, "TrackState", "The result of tracking one frame (System.track()).")
      .value("NOT_INITIALISED", TrackState::kNotInitialised, "no map yet (the first frame with enough depth starts it)")
      .value("OK", TrackState::kOk, "tracked")
      .value("RELOCALISED", TrackState::kRelocalised, "tracked, after being lost")
      .value("LOST", TrackState::kLost, "not tracked: no pose, left out of trajectory()")
      .def_property_readonly("label", [](TrackState s) { return std::string(ToString(s)); },
                             "'not_initialised', 'ok', 'relocalised' or 'lost'");

  py::class_<Detection>(m, "Detection",
                        "One object detection of a frame: category (COCO id 0..79), score, box [x1, y1, x2, y2] "
                        "and ellipse [cx, cy, w, h, theta] (full axis lengths, radians, as OpenCV fitEllipse), "
                        "pixels. System.track() also takes dicts shaped like the VOOM detection JSON.")
      .def(py::init([](int category_id, double score, std::vector<double> bbox, std::vector<double> ellipse) {
             if (bbox.size() != 4) throw InputError("Detection: bbox needs 4 numbers (x1, y1, x2, y2)");
             if (ellipse.size() != 5) throw InputError("Detection: ellipse needs 5 numbers (cx, cy, w, h, theta)");
             Detection d;
             d.category_id = category_id;
             d.score = score;
             d.x1 = bbox[0], d.y1 = bbox[1], d.x2 = bbox[2], d.y2 = bbox[3];
             d.ellipse_cx = ellipse[0], d.ellipse_cy = ellipse[1], d.ellipse_w = ellipse[2], d.ellipse_h = ellipse[3];
             d.ellipse_theta = ellipse[4];
             return d;
           }),
           py::arg("category_id"), py::arg("score"), py::arg("bbox"), py::arg("ellipse"))
      .def_readwrite("category_id", &Detection::category_id)
      .def_readwrite("score", &Detection::score)
      .def_property_readonly("bbox", [](const Detection& d) { return py::make_tuple(d.x1, d.y1, d.x2, d.y2); })
      .def_property_readonly("ellipse",
                             [](const Detection& d) {
                               return py::make_tuple(d.ellipse_cx, d.ellipse_cy, d.ellipse_w, d.ellipse_h,
                                                     d.ellipse_theta);
                             })
      .def("to_dict", &DetectionDict, "The detection as a VOOM detection JSON entry.")
      .def("__repr__", [](const Detection& d) {
        std::ostringstream s;
        s << "voom.Detection(category_id=" << d.category_id << ", score=" << d.score << ", bbox=(" << d.x1 << ", "
          << d.y1 << ", " << d.x2 << ", " << d.y2 << "))";
        return s.str();
      });

  m.def(
      "read_detections",
      [](const py::object& path) {
        const std::string p = PathString(path);
        DetectionFile file;
        {
          py::gil_scoped_release release;
          file = DetectionFile::Read(p);
        }
        py::dict out;
        for (const FrameDetections& f : file.frames()) out[py::str(f.file_name)] = py::cast(f.detections);
        return out;
      },
      py::arg("path"),
      "Reads a VOOM detection file: {image basename: [voom.Detection, ...]} (look frames up by "
      "os.path.basename of their rgb path). InputError names the file and entry when it is malformed.");

  // ------------------------------------------------------------------------------------
  py::class_<TumSequence>(m, "Sequence",
                          "A TUM-layout RGB-D sequence folder (rgb/, depth/, rgb.txt, depth.txt or "
                          "associations.txt), read as `voom run` reads it. Frames are loaded on request.")
      .def(py::init([](const py::object& dir) {
             const std::string d = PathString(dir);
             py::gil_scoped_release release;
             return TumSequence::Open(d);
           }),
           py::arg("dir"))
      .def_property_readonly("dir", &TumSequence::dir)
      .def("__len__", &TumSequence::size)
      .def_property_readonly("groundtruth_path", &TumSequence::GroundTruthPath,
                             "DIR/groundtruth.txt (may not exist).")
      .def(
          "entry",
          [](const TumSequence& s, size_t i) {
            if (i >= s.size()) throw py::index_error("frame " + std::to_string(i) + " of " + std::to_string(s.size()));
            const RgbdEntry& e = s.entry(i);
            py::dict out;
            out["timestamp"] = e.rgb_time, out["rgb_path"] = e.rgb_path;
            out["depth_timestamp"] = e.depth_time, out["depth_path"] = e.depth_path;
            return out;
          },
          py::arg("i"), "Frame i: {timestamp, rgb_path, depth_timestamp, depth_path} (paths relative to dir).")
      .def(
          "color",
          [](const TumSequence& s, size_t i) {
            if (i >= s.size()) throw py::index_error("frame " + std::to_string(i) + " of " + std::to_string(s.size()));
            cv::Mat image;
            {
              py::gil_scoped_release release;
              image = s.LoadColor(i);
            }
            return MatToArray(image);
          },
          py::arg("i"), "Frame i's colour image: H x W x 3 uint8, BGR (as cv2.imread).")
      .def(
          "depth",
          [](const TumSequence& s, size_t i) {
            if (i >= s.size()) throw py::index_error("frame " + std::to_string(i) + " of " + std::to_string(s.size()));
            cv::Mat image;
            {
              py::gil_scoped_release release;
              image = ReadRawDepth(s.DepthPath(i));
            }
            return MatToArray(image);
          },
          py::arg("i"), "Frame i's depth image as stored: H x W uint16, sensor units (System.track() divides by "
                        "the camera's DepthMapFactor).");

  // ------------------------------------------------------------------------------------
  py::class_<MapData>(m, "Map",
                      "A map as plain data (map.voom): from voom.load_map() or System.map(). Its readers "
                      "return the same arrays as the System's.")
      .def("keyframes", [](const MapData& map) { return KeyframesDict(KeyframeInfos(map)); },
           "Keyframes by id: {ids, timestamps, poses (N x 4 x 4 world_from_cam), tum (N x 8), num_points, "
           "rgb_paths, depth_paths}.")
      .def("map_points", [](const MapData& map) { return PointsDict(PointInfos(map)); },
           "Map points by id: {ids, positions (N x 3, metres), colors (N x 3 uint8 RGB), num_keyframes, "
           "object_ids (-1 = none)}.")
      .def("points", [](const MapData& map) { return py::array(PointsDict(PointInfos(map))["positions"]); },
           "Map point positions, N x 3 (world, metres).")
      .def("objects", [](const MapData& map) { return ObjectsDict(ObjectRecords(map)); },
           "Objects: {ids, categories, centers (N x 3), axes (N x 3 semi-axes), rotations (N x 4 qx qy qz qw, "
           "world_from_object), rotation_matrices (N x 3 x 3), scores, observations, map_points (list of id "
           "arrays)}.")
      .def("keyframe_trajectory", [](const MapData& map) { return TumArray(KeyframePoses(map)); },
           "Keyframe poses as N x 8 TUM rows (what keyframes.txt holds).")
      .def("frames", [](const MapData& map) { return ImagedPosesDict(map.frames); },
           "Every tracked frame at its final pose (what trajectory.txt holds, and what `voom export --frames all` "
           "fuses): {timestamps, poses (N x 4 x 4 world_from_cam), tum (N x 8), rgb_paths, depth_paths}.")
      .def("covisibility", [](const MapData& map) { return EdgesArray(map.covisibility); },
           "Point covisibility graph: E x 3 (keyframe a, keyframe b, shared points).")
      .def("object_covisibility", [](const MapData& map) { return EdgesArray(map.object_covisibility); },
           "Object covisibility graph: E x 3 (keyframe a, keyframe b, shared objects).")
      .def_property_readonly("camera", [](const MapData& map) {
        return CameraDict(map.camera, map.depth_map_factor, map.bf);
      })
      .def_readonly("sequence_dir", &MapData::sequence_dir)
      .def(
          "save",
          [](const MapData& map, const py::object& path) {
            const std::string p = PathString(path);
            py::gil_scoped_release release;
            SaveMapFile(p, map);
          },
          py::arg("path"), "Writes map.voom (atomically); OutputError when it cannot.")
      .def("__repr__", [](const MapData& map) {
        return "<voom.Map " + std::to_string(map.keyframes.size()) + " keyframes, " +
               std::to_string(map.points.size()) + " points, " + std::to_string(map.objects.size()) + " objects>";
      });

  m.def(
      "load_map",
      [](const py::object& path) {
        const std::string p = PathString(path);
        py::gil_scoped_release release;
        return System::LoadMap(p);
      },
      py::arg("path"), "Reads a map.voom (InputError naming the file when it cannot) as a voom.Map.");

  // ------------------------------------------------------------------------------------
  py::class_<PySystem, std::unique_ptr<PySystem, ReleaseGilDelete>>(m, "System", R"doc(RGB-D object SLAM (voom::System, include/voom/system.h).

    System(config, *, mapping="lockstep", objects=True, objects_mode=None, association=None,
           observation=None, sequence_dir=None, overrides=None)

config: the camera/config file (OpenCV YAML, as config/tum1.yaml or a `voom synth` camera.yaml).
mapping: "lockstep" (mapping thread, deterministic, the default), "sequential" (one thread, the
same results) or "free" (mapping never waited for, as a live camera; not deterministic).
objects: False = no object landmarks at all (detections are ignored; `voom run --detections none`).
objects_mode ("off" | "odometry" | "mapping" | "full"), association ("da1".."da4"), observation
("m1" | "m2"): replace the config's Objects.* keys. sequence_dir: the folder frames' rgb_path /
depth_path are relative to (stored in the map). overrides: {"Tracking.minTracked": 20, ...}, as
`voom run --set`. ConfigError names the file or key that cannot be used.

Use it as a context manager (shutdown() on exit) or call shutdown() when done.)doc")
      .def(py::init<const py::object&, const std::string&, bool, std::optional<std::string>,
                    std::optional<std::string>, std::optional<std::string>, std::optional<py::object>,
                    std::optional<py::dict>>(),
           py::arg("config"), py::kw_only(), py::arg("mapping") = "lockstep", py::arg("objects") = true,
           py::arg("objects_mode") = py::none(), py::arg("association") = py::none(),
           py::arg("observation") = py::none(), py::arg("sequence_dir") = py::none(),
           py::arg("overrides") = py::none())
      .def(
          "track",
          [](PySystem& self, const py::handle& color, const py::handle& depth, double timestamp,
             const py::handle& detections, std::optional<double> depth_timestamp, const std::string& rgb_path,
             const std::string& depth_path, const std::string& color_order) {
            RgbdFrame frame;
            py::array keep_color, keep_depth;
            frame.color = ColorMat(color, color_order, keep_color);
            frame.depth = DepthMat(depth, keep_depth);
            frame.timestamp = timestamp;
            frame.detections = DetectionsFromPython(detections);
            if (depth_timestamp) frame.depth_timestamp = *depth_timestamp;
            frame.rgb_path = rgb_path;
            frame.depth_path = depth_path;
            // Track() copies the images; keep_* hold the arrays alive until it returns.
            return self.Call([&](System& s) { return s.Track(std::move(frame)); });
          },
          py::arg("color"), py::arg("depth"), py::arg("timestamp"), py::arg("detections") = py::none(),
          py::kw_only(), py::arg("depth_timestamp") = py::none(), py::arg("rgb_path") = "",
          py::arg("depth_path") = "", py::arg("color_order") = "bgr",
          R"doc(Tracks one frame (and maps it when it becomes a keyframe); returns a voom.TrackState.

color: H x W x 3 uint8 in BGR order (as cv2.imread gives; color_order="rgb" for RGB arrays, e.g.
from PIL or imageio); H x W x 4 and H x W grey are converted. depth: H x W, uint16 raw sensor
units (divided by the camera's DepthMapFactor, as a TUM depth PNG) or float32 metres (0 = no
reading). Both must have the camera's size. timestamp: seconds. detections: a list of
voom.Detection or dicts {"category_id", "detection_score", "bbox", "ellipse"} (VOOM JSON), or None.
depth_timestamp: the depth image's own time (Tracking.depthTimeCompensation); rgb_path/depth_path:
stored with keyframes, relative to sequence_dir. A frame that cannot be used raises InputError
and is skipped (the System stays usable).)doc")
      .def(
          "run_sequence",
          [](PySystem& self, const py::object& dir, const py::object& detections, size_t max_frames,
             const py::object& progress) {
            const std::string d = PathString(dir);
            std::unique_ptr<DetectionFile> file = SequenceDetections(detections, d);
            SequenceOptions options;
            options.max_frames = max_frames;
            options.detections = file.get();
            // After each frame, in this thread: Ctrl-C (KeyboardInterrupt) or an exception from the
            // callback stops the run there, the frames before it tracked and the System usable.
            options.progress = [&progress](size_t done, size_t total) {
              py::gil_scoped_acquire acquire;
              if (PyErr_CheckSignals() != 0) throw py::error_already_set();
              if (!progress.is_none()) progress(done, total);
            };
            return self.Call([&](System& s) { return s.RunSequence(d, options); });
          },
          py::arg("dir"), py::kw_only(), py::arg("detections") = "auto", py::arg("max_frames") = 0,
          py::arg("progress") = py::none(),
          R"doc(Tracks the frames of a TUM-layout sequence folder in order; returns the number tracked.

detections: "auto" (DIR/detections.json when present, as `voom run`), None or "none" (no
detections), or the path of a VOOM detection file. max_frames: 0 = every frame. progress: called
as progress(done, total) after each frame. Frames are read and their features extracted on a
prefetch thread unless mapping="sequential"; the results are the same. Ctrl-C, or an exception
raised by progress, stops the run after the current frame (the System stays usable).)doc")
      .def("shutdown", [](PySystem& self) { self.Call([](System& s) { s.Shutdown(); }); },
           "Finishes local mapping, refines the objects once more and joins the threads; raises the System's "
           "error if it has one. Idempotent.")
      .def_property_readonly("is_shutdown", [](PySystem& self) { return self.Call([](System& s) {
                               return s.IsShutdown(); }); })
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__",
           [](PySystem& self, const py::object& type, const py::object&, const py::object&) {
             if (type.is_none()) {
               self.Call([](System& s) { s.Shutdown(); });
             } else {
               // Already leaving with an exception: shut down, but do not hide it with a second one.
               self.Call([](System& s) {
                 try {
                   s.Shutdown();
                 } catch (const std::exception&) {
                 }
               });
             }
             return false;
           })
      .def_property_readonly("state", [](PySystem& self) { return self.Call([](System& s) { return s.State(); }); },
                             "voom.TrackState of the last track() (NOT_INITIALISED before any).")
      .def_property_readonly("objects_enabled",
                             [](PySystem& self) { return self.Call([](System& s) { return s.objects_enabled(); }); })
      .def_property_readonly("camera",
                             [](PySystem& self) {
                               const SystemConfig& c = self.system().config();
                               return CameraDict(c.camera, c.depth_map_factor, c.bf);
                             },
                             "The camera in use: {fx, fy, cx, cy, k1, k2, p1, p2, k3, width, height, "
                             "depth_map_factor, bf}.")
      .def(
          "current_pose",
          [](PySystem& self) -> py::object {
            const auto pose = self.Call([](System& s) { return s.CurrentWorldFromCam(); });
            if (!pose) return py::none();
            return Matrix4(*pose);
          },
          "The last frame's world_from_cam as tracked (4 x 4), None when it was lost or before any.")
      .def("trajectory", [](PySystem& self) { return TumArray(self.Call([](System& s) { return s.Trajectory(); })); },
           "Every tracked frame as N x 8 TUM rows [t tx ty tz qx qy qz qw] (world_from_cam; lost frames "
           "omitted): what `voom run` writes as trajectory.txt.")
      .def("trajectory_matrices",
           [](PySystem& self) { return MatrixArrays(self.Call([](System& s) { return s.Trajectory(); })); },
           "The trajectory as (timestamps (N,), world_from_cam (N x 4 x 4)).")
      .def("keyframe_trajectory",
           [](PySystem& self) { return TumArray(self.Call([](System& s) { return s.KeyframeTrajectory(); })); },
           "Keyframe poses after bundle adjustment, N x 8 TUM rows (keyframes.txt).")
      .def("keyframes", [](PySystem& self) { return KeyframesDict(self.Call([](System& s) { return s.Keyframes(); })); },
           "Live keyframes by id: {ids, timestamps, poses (N x 4 x 4), tum (N x 8), num_points, rgb_paths, "
           "depth_paths}.")
      .def("map_points", [](PySystem& self) { return PointsDict(self.Call([](System& s) { return s.MapPoints(); })); },
           "Live map points by id: {ids, positions (N x 3, metres), colors (N x 3 uint8 RGB), num_keyframes, "
           "object_ids (-1 = none)}.")
      .def("points",
           [](PySystem& self) {
             return py::array(PointsDict(self.Call([](System& s) { return s.MapPoints(); }))["positions"]);
           },
           "Map point positions, N x 3 (world, metres).")
      .def("objects", [](PySystem& self) { return ObjectsDict(self.Call([](System& s) { return s.Objects(); })); },
           "Objects seen by at least two keyframes (objects.json): {ids, categories, centers (N x 3), axes (N x 3 "
           "semi-axes), rotations (N x 4 qx qy qz qw, world_from_object), rotation_matrices (N x 3 x 3), scores, "
           "observations, map_points (list of id arrays)}. Final after shutdown().")
      .def("stats", [](PySystem& self) { return StatsDict(self.Call([](System& s) { return s.Stats(); })); },
           "Run statistics (the counts of stats.json; timing in ms varies run to run).")
      .def("map", [](PySystem& self) { return self.Call([](System& s) { return s.ExportMap(); }); },
           "The whole map as a voom.Map (what save_map() writes).")
      .def(
          "save_map",
          [](PySystem& self, const py::object& path) {
            const std::string p = PathString(path);
            self.Call([&](System& s) { s.SaveMap(p); });
          },
          py::arg("path"), "Writes map.voom atomically (OutputError when it cannot).")
      .def(
          "save_trajectory",
          [](PySystem& self, const py::object& path, bool keyframes) {
            const std::string p = PathString(path);
            self.Call([&](System& s) { WriteTumTrajectory(p, keyframes ? s.KeyframeTrajectory() : s.Trajectory()); });
          },
          py::arg("path"), py::kw_only(), py::arg("keyframes") = false,
          "Writes trajectory.txt (keyframes=True: keyframes.txt) with `voom run`'s writer.")
      .def(
          "save_outputs",
          [](PySystem& self, const py::object& dir) {
            const std::string d = PathString(dir);
            self.Call([&](System& s) { WriteOutputs(s, d); });
          },
          py::arg("dir"),
          "Writes what `voom run` writes into DIR, with the same writers (byte for byte the same files for "
          "the same frames): trajectory.txt, keyframes.txt, map.voom, objects.json (stats.json aside). Call "
          "shutdown() first for the final objects.");

  // ------------------------------------------------------------------------------------
  m.def(
      "read_trajectory",
      [](const py::object& path) {
        const std::string p = PathString(path);
        std::vector<StampedPose> poses;
        {
          py::gil_scoped_release release;
          poses = ReadTumTrajectory(p);
        }
        return TumArray(poses);
      },
      py::arg("path"), "Reads a TUM trajectory file as N x 8 rows [t tx ty tz qx qy qz qw] (quaternions normalised).");
  m.def(
      "write_trajectory",
      [](const py::object& path, const py::handle& poses) {
        const std::string p = PathString(path);
        const auto stamped = PosesFromArray(poses, "poses");
        py::gil_scoped_release release;
        WriteTumTrajectory(p, stamped);
      },
      py::arg("path"), py::arg("poses"),
      "Writes N x 8 TUM rows as `voom run` writes a trajectory (atomically; 6 decimals for the time, 9 "
      "significant digits for the pose).");
  m.def(
      "ate",
      [](const py::object& groundtruth, const py::object& estimate, const std::string& align, double max_dt,
         double offset) {
        if (!(max_dt > 0)) throw InputError("max_dt must be positive");
        const AlignmentMode mode = ParseAlignmentMode(align);  // "unknown alignment 'X' (expected se3 or sim3)"
        auto [gt, est] = EvalInputs(groundtruth, estimate);
        AteOptions options;
        options.max_dt = max_dt;
        options.offset = offset;
        options.align = mode;
        AteResult result;
        {
          py::gil_scoped_release release;
          result = ComputeAte(gt, est, options);
        }
        return AteDict(result);
      },
      py::arg("groundtruth"), py::arg("estimate"), py::kw_only(), py::arg("align") = "se3", py::arg("max_dt") = 0.02,
      py::arg("offset") = 0.0,
      R"doc(Absolute trajectory error, as `voom eval` (and the TUM benchmark's evaluate_ate.py).

groundtruth, estimate: TUM trajectory file paths or N x 8 arrays [t tx ty tz qx qy qz qw].
align: "se3" (Horn) or "sim3" (Umeyama, with scale). Returns a dict with the keys of
`voom eval --json`'s "ate" (pairs, rmse, mean, median, std, min, max, scale, rotation [qx qy qz
qw], translation) plus gt_from_est (4 x 4), errors, gt_times and est_times (one per pair).)doc");
  m.def(
      "rpe",
      [](const py::object& groundtruth, const py::object& estimate, const std::string& delta, double offset,
         double scale) {
        RpeOptions options;
        try {
          options = ParseRpeDelta(delta);
        } catch (const InputError& e) {  // "--rpe-delta 'X': why", told as the keyword
          std::string what = e.what();
          if (what.rfind("--rpe-delta ", 0) == 0) what = "delta " + what.substr(12);
          throw InputError(what);
        }
        options.offset = offset;
        options.scale = scale;
        auto [gt, est] = EvalInputs(groundtruth, estimate);
        RpeResult result;
        {
          py::gil_scoped_release release;
          result = ComputeRpe(gt, est, options);
        }
        return RpeDict(result);
      },
      py::arg("groundtruth"), py::arg("estimate"), py::kw_only(), py::arg("delta") = "1s", py::arg("offset") = 0.0,
      py::arg("scale") = 1.0,
      R"doc(Relative pose error over a fixed delta, as `voom eval` (evaluate_rpe.py --fixed_delta).

delta: "1s", "10f", "0.5m", "10deg", ... scale: applied to the estimate's relative translations
(`voom eval --align sim3` passes the ATE scale). Returns the keys of `voom eval --json`'s "rpe"
plus trans_errors (m) and rot_errors_rad per pair.)doc");
}

}  // namespace voom::python

PYBIND11_MODULE(_voom, m) {
  m.doc() = "voom: RGB-D object SLAM (the C++ library voom::System with numpy arrays).";
  m.attr("__version__") = VOOM_VERSION;
  voom::python::Bind(m);
}
