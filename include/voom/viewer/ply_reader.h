#pragma once
// Minimal PLY reader for what dense clouds and TSDF meshes carry: vertex x, y, z with
// optional red, green, blue (uchar 0..255 or float 0..1), and faces as vertex-index
// lists (polygons are fanned into triangles). ascii and binary_little_endian; every other
// element and property is skipped by its declared type.
#include <string>

#include "voom/viewer/renderer.h"

namespace voom::viewer {

// Throws InputError naming the file (and the line for ascii bodies) when the file is
// missing, not PLY, uses an unsupported format, is truncated or has out-of-range faces.
TriangleMesh ReadPly(const std::string& path);

}  // namespace voom::viewer
