#include "voom/viewer/ply_reader.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <fstream>
#include <sstream>
#include <vector>

#include "voom/core/error.h"

namespace voom::viewer {

namespace {

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseType(const std::string& name, Type& type) {
  static const std::pair<const char*, Type> kTypes[] = {
      {"char", Type::kInt8},     {"int8", Type::kInt8},     {"uchar", Type::kUint8},   {"uint8", Type::kUint8},
      {"short", Type::kInt16},   {"int16", Type::kInt16},   {"ushort", Type::kUint16}, {"uint16", Type::kUint16},
      {"int", Type::kInt32},     {"int32", Type::kInt32},   {"uint", Type::kUint32},   {"uint32", Type::kUint32},
      {"float", Type::kFloat32}, {"float32", Type::kFloat32}, {"double", Type::kFloat64}, {"float64", Type::kFloat64}};
  for (const auto& [n, t] : kTypes) {
    if (name == n) {
      type = t;
      return true;
    }
  }
  return false;
}

size_t TypeSize(Type type) {
  switch (type) {
    case Type::kInt8: case Type::kUint8: return 1;
    case Type::kInt16: case Type::kUint16: return 2;
    case Type::kInt32: case Type::kUint32: case Type::kFloat32: return 4;
    case Type::kFloat64: return 8;
  }
  return 0;
}

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  bool is_list = false;
  Type count_type = Type::kUint8;
};

struct Element {
  std::string name;
  size_t count = 0;
  std::vector<Property> properties;
};

// The body, read value by value in either encoding.
class BodyReader {
 public:
  BodyReader(std::istream& in, bool binary, const std::string& path, int first_line)
      : in_(in), binary_(binary), path_(path), line_(first_line) {}

  double Read(Type type) {
    return binary_ ? ReadBinary(type) : ReadAscii();
  }
  // Ascii elements are one per line; keeps the line count right for messages.
  void EndElement() {
    if (binary_) return;
    tokens_.clear();
    token_index_ = 0;
    need_line_ = true;
  }
  std::string Where() const {
    return binary_ ? path_ : path_ + ":" + std::to_string(line_);
  }

 private:
  double ReadBinary(Type type) {
    unsigned char buf[8];
    const size_t n = TypeSize(type);
    if (!in_.read(reinterpret_cast<char*>(buf), static_cast<std::streamsize>(n))) {
      throw InputError(path_ + ": PLY body is truncated");
    }
    // Little-endian host assumed (x86-64 / arm64), as the file is little-endian.
    switch (type) {
      case Type::kInt8: { int8_t v; std::memcpy(&v, buf, 1); return v; }
      case Type::kUint8: return buf[0];
      case Type::kInt16: { int16_t v; std::memcpy(&v, buf, 2); return v; }
      case Type::kUint16: { uint16_t v; std::memcpy(&v, buf, 2); return v; }
      case Type::kInt32: { int32_t v; std::memcpy(&v, buf, 4); return v; }
      case Type::kUint32: { uint32_t v; std::memcpy(&v, buf, 4); return v; }
      case Type::kFloat32: { float v; std::memcpy(&v, buf, 4); return v; }
      case Type::kFloat64: { double v; std::memcpy(&v, buf, 8); return v; }
    }
    return 0;
  }

  double ReadAscii() {
    while (need_line_ || token_index_ >= tokens_.size()) {
      std::string line;
      if (!std::getline(in_, line)) throw InputError(path_ + ":" + std::to_string(line_) + ": PLY body is truncated");
      ++line_;
      std::istringstream words(line);
      tokens_.clear();
      token_index_ = 0;
      for (std::string t; words >> t;) tokens_.push_back(t);
      need_line_ = false;
    }
    const std::string& token = tokens_[token_index_++];
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') {
      throw InputError(path_ + ":" + std::to_string(line_) + ": '" + token + "' is not a number");
    }
    return value;
  }

  std::istream& in_;
  bool binary_;
  const std::string& path_;
  int line_;
  std::vector<std::string> tokens_;
  size_t token_index_ = 0;
  bool need_line_ = true;
};

// A double as float; finite values beyond float's range become +-inf (a plain cast is
// undefined behaviour there).
float ToFloat(double v) {
  if (std::isfinite(v) && std::abs(v) > double(std::numeric_limits<float>::max()))
    return v > 0 ? std::numeric_limits<float>::infinity() : -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);
}

// Fewest bytes one entry of the element takes in the body: binary, the sizes of its
// values (a list at least its count); ascii, one character per value.
size_t MinEntryBytes(const Element& element, bool binary) {
  size_t bytes = 0;
  for (const Property& p : element.properties) bytes += binary ? TypeSize(p.is_list ? p.count_type : p.type) : 1;
  return bytes;
}

}  // namespace

TriangleMesh ReadPly(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the PLY file");
  std::string line;
  int line_number = 0;
  auto next_line = [&]() {
    if (!std::getline(in, line)) throw InputError(path + ": PLY header ends early (no end_header)");
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
  };
  next_line();
  if (line != "ply") throw InputError(path + ": not a PLY file (first line is not 'ply')");
  bool binary = false;
  bool have_format = false;
  std::vector<Element> elements;
  for (;;) {
    next_line();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    const std::string where = path + ":" + std::to_string(line_number) + ": ";
    if (keyword == "end_header") break;
    if (keyword == "comment" || keyword == "obj_info" || keyword.empty()) continue;
    if (keyword == "format") {
      std::string format, version;
      words >> format >> version;
      if (format == "ascii") {
        binary = false;
      } else if (format == "binary_little_endian") {
        binary = true;
      } else {
        throw InputError(where + "PLY format '" + format + "' is not supported (ascii, binary_little_endian)");
      }
      have_format = true;
    } else if (keyword == "element") {
      Element e;
      long long count = -1;
      words >> e.name >> count;
      if (!words || count < 0) throw InputError(where + "bad element line '" + line + "'");
      e.count = static_cast<size_t>(count);
      elements.push_back(e);
    } else if (keyword == "property") {
      if (elements.empty()) throw InputError(where + "property before any element");
      Property p;
      std::string type;
      words >> type;
      if (type == "list") {
        std::string count_type, item_type;
        words >> count_type >> item_type >> p.name;
        p.is_list = true;
        if (!ParseType(count_type, p.count_type) || !ParseType(item_type, p.type)) {
          throw InputError(where + "unknown list types in '" + line + "'");
        }
      } else {
        words >> p.name;
        if (!ParseType(type, p.type)) throw InputError(where + "unknown property type '" + type + "'");
      }
      if (p.name.empty()) throw InputError(where + "property without a name");
      elements.back().properties.push_back(p);
    } else {
      throw InputError(where + "unknown PLY header keyword '" + keyword + "'");
    }
  }
  if (!have_format) throw InputError(path + ": PLY header has no format line");
  // Every count is checked against the bytes after the header before anything is
  // reserved or looped over: a header claiming 10^18 vertices is refused at once.
  const std::streampos body_start = in.tellg();
  in.seekg(0, std::ios::end);
  const uint64_t body_bytes = uint64_t(in.tellg() - body_start);
  in.seekg(body_start);
  for (const Element& element : elements) {
    if (element.count == 0) continue;
    const size_t min_bytes = MinEntryBytes(element, binary);
    if (min_bytes == 0) throw InputError(path + ": PLY element '" + element.name + "' has entries but no properties");
    if (element.count > body_bytes / min_bytes)
      throw InputError(path + ": PLY element '" + element.name + "' claims " + std::to_string(element.count) +
                       " entries but the body has only " + std::to_string(body_bytes) + " bytes (truncated file?)");
  }

  TriangleMesh mesh;
  BodyReader body(in, binary, path, line_number);
  for (const Element& element : elements) {
    const bool is_vertex = element.name == "vertex";
    const bool is_face = element.name == "face";
    int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, ifaces = -1;
    for (size_t i = 0; i < element.properties.size(); ++i) {
      const std::string& n = element.properties[i].name;
      const int k = static_cast<int>(i);
      if (n == "x") ix = k;
      if (n == "y") iy = k;
      if (n == "z") iz = k;
      if (n == "red" || n == "r") ir = k;
      if (n == "green" || n == "g") ig = k;
      if (n == "blue" || n == "b") ib = k;
      if ((n == "vertex_indices" || n == "vertex_index") && element.properties[i].is_list) ifaces = k;
    }
    if (is_vertex && (ix < 0 || iy < 0 || iz < 0)) throw InputError(path + ": PLY vertex has no x, y, z");
    const bool has_color = is_vertex && ir >= 0 && ig >= 0 && ib >= 0;
    if (is_vertex) {
      mesh.vertices.reserve(element.count);
      if (has_color) mesh.colors.reserve(element.count);
    }
    std::vector<double> values(element.properties.size());
    std::vector<uint32_t> polygon;
    for (size_t item = 0; item < element.count; ++item) {
      for (size_t i = 0; i < element.properties.size(); ++i) {
        const Property& p = element.properties[i];
        if (!p.is_list) {
          values[i] = body.Read(p.type);
          continue;
        }
        const double count = body.Read(p.count_type);
        if (count < 0 || count > 1e6) throw InputError(body.Where() + ": bad PLY list length");
        const bool keep = is_face && static_cast<int>(i) == ifaces;
        if (keep) polygon.clear();
        for (int j = 0; j < static_cast<int>(count); ++j) {
          const double v = body.Read(p.type);
          if (keep) {
            if (!(v >= 0 && v < static_cast<double>(mesh.vertices.size()))) {  // NaN too
              std::ostringstream index;
              index << v;
              throw InputError(body.Where() + ": PLY face refers to vertex " + index.str() + " of " +
                               std::to_string(mesh.vertices.size()));
            }
            polygon.push_back(static_cast<uint32_t>(v));
          }
        }
        if (keep) {
          for (size_t j = 2; j < polygon.size(); ++j) mesh.triangles.push_back({polygon[0], polygon[j - 1], polygon[j]});
        }
      }
      body.EndElement();
      if (is_vertex) {
        mesh.vertices.emplace_back(ToFloat(values[ix]), ToFloat(values[iy]), ToFloat(values[iz]));
        if (has_color) {
          auto channel = [&](int k) {
            const Type t = element.properties[k].type;
            double v = values[k];
            if (t == Type::kFloat32 || t == Type::kFloat64) v *= 255.0;
            else if (t == Type::kUint16) v /= 257.0;
            return static_cast<uint8_t>(std::min(255.0, std::max(0.0, v + 0.5)));
          };
          mesh.colors.push_back({channel(ir), channel(ig), channel(ib)});
        }
      }
    }
  }
  return mesh;
}

}  // namespace voom::viewer
