#pragma once
// 4x4 transform files, as `voom eval --transform` and `voom compare --transform` read them.
#include <string>

#include <Eigen/Core>

#include "voom/eval/trajectory_eval.h"

namespace voom {

// A 4x4 rigid or similarity transform, 16 numbers row by row (whitespace or commas,
// brackets and semicolons ignored, '#' starts a comment line); the last row must be 0 0 0 1. The scale is the cube
// root of the 3x3 block's determinant; the rotation is that block divided by it,
// re-orthonormalised. Throws InputError naming the file: missing, another count of
// numbers, a non-finite number, a block that is not a rotation times a positive scale.
Sim3Alignment ReadTransformFile(const std::string& path);

// Writes [s R | t; 0 0 0 1] as four rows of four numbers (17 significant digits), atomically,
// with a leading '#' comment line; ReadTransformFile reads it back.
void WriteTransformFile(const std::string& path, const Sim3Alignment& alignment, const std::string& comment);

// [s R | t; 0 0 0 1].
Eigen::Matrix4d TransformMatrix(const Sim3Alignment& alignment);

}  // namespace voom
