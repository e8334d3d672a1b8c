#pragma once
// Small fixed scenes and image helpers shared by the viewer tests.
#include <string>

#include <opencv2/core/mat.hpp>

#include "voom/map/map_data.h"
#include "voom/viewer/renderer.h"

namespace voom::test {

// A few coloured points, two ellipsoids of different categories and a short keyframe
// path (three frustums), in a map frame whose up is -y (camera convention).
MapData SmallFixedMap();

// Pixels whose colour differs from `background` by more than `threshold` in any channel.
cv::Mat ForegroundMask(const cv::Mat& image_bgr, const viewer::Rgb& background, int threshold = 40);

}  // namespace voom::test
