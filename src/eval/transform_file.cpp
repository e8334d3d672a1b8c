// 4x4 transform files (see include/voom/eval/transform_file.h).
#include "voom/eval/transform_file.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <sstream>
#include <vector>

#include <Eigen/SVD>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"

namespace voom {

Sim3Alignment ReadTransformFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open the transform file");
  std::string text, line;
  while (std::getline(in, line)) {
    const size_t hash = line.find('#');
    text += (hash == std::string::npos ? line : line.substr(0, hash)) + "\n";
  }
  for (char& c : text)
    if (c == ',' || c == '[' || c == ']' || c == ';') c = ' ';
  std::istringstream numbers(text);
  std::vector<double> values;
  std::string word;
  while (numbers >> word) {
    char* end = nullptr;
    const double v = std::strtod(word.c_str(), &end);
    if (end == word.c_str() || *end != '\0' || !std::isfinite(v))
      throw InputError(path + ": '" + word + "' is not a finite number (expected a 4x4 matrix)");
    values.push_back(v);
  }
  if (values.size() != 16)
    throw InputError(path + ": expected 16 numbers (a 4x4 matrix), got " + std::to_string(values.size()));
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = values[size_t(4 * r + c)];
  if (m.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) throw InputError(path + ": the last row must be 0 0 0 1");
  const Eigen::Matrix3d block = m.topLeftCorner<3, 3>();
  const double det = block.determinant();
  if (!(det > 1e-12)) throw InputError(path + ": the 3x3 block is not a rotation times a positive scale");
  Sim3Alignment a;
  a.scale = std::cbrt(det);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(block / a.scale, Eigen::ComputeFullU | Eigen::ComputeFullV);
  a.rotation = svd.matrixU() * svd.matrixV().transpose();
  if ((a.rotation - block / a.scale).norm() > 1e-3)
    throw InputError(path + ": the 3x3 block is not a rotation times a scale");
  a.translation = m.topRightCorner<3, 1>();
  return a;
}

void WriteTransformFile(const std::string& path, const Sim3Alignment& alignment, const std::string& comment) {
  const Eigen::Matrix4d m = TransformMatrix(alignment);
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << "# " << comment << "\n";
    char number[40];
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        std::snprintf(number, sizeof(number), "%.17g", m(r, c));
        out << number << (c < 3 ? " " : "\n");
      }
    }
  });
}

Eigen::Matrix4d TransformMatrix(const Sim3Alignment& alignment) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = alignment.scale * alignment.rotation;
  m.topRightCorner<3, 1>() = alignment.translation;
  return m;
}

}  // namespace voom
