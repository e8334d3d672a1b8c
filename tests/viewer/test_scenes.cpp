#include "test_scenes.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace voom::test {

MapData SmallFixedMap() {
  MapData map;
  map.camera.fx = map.camera.fy = 525;
  map.camera.cx = 319.5;
  map.camera.cy = 239.5;
  map.camera.width = 640;
  map.camera.height = 480;
  // Points on a 7 x 5 grid on the floor (y = +0.5 is down) and a few on a wall.
  int id = 0;
  for (int i = 0; i < 7; ++i) {
    for (int j = 0; j < 5; ++j) {
      MapPointData p;
      p.id = id++;
      p.position = Eigen::Vector3d(-0.9 + 0.3 * i, 0.5, 1.2 + 0.3 * j);
      p.color = {static_cast<uint8_t>(40 * i), static_cast<uint8_t>(50 * j), 180};
      map.points.push_back(p);
    }
  }
  for (int i = 0; i < 6; ++i) {
    MapPointData p;
    p.id = id++;
    p.position = Eigen::Vector3d(-0.75 + 0.3 * i, -0.2 + 0.1 * (i % 3), 2.6);
    p.color = {200, 40, 40};
    map.points.push_back(p);
  }
  ObjectData cup;
  cup.id = 1;
  cup.category = 41;  // cup
  cup.center = Eigen::Vector3d(-0.3, 0.35, 1.8);
  cup.axes = Eigen::Vector3d(0.12, 0.15, 0.12);
  map.objects.push_back(cup);
  ObjectData chair;
  chair.id = 2;
  chair.category = 56;  // chair
  chair.center = Eigen::Vector3d(0.45, 0.15, 2.1);
  chair.axes = Eigen::Vector3d(0.3, 0.35, 0.2);
  chair.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitY()));
  map.objects.push_back(chair);
  for (int k = 0; k < 3; ++k) {
    KeyframeData kf;
    kf.id = k;
    kf.timestamp = 1.0 + k;
    const Eigen::Matrix3d r = Eigen::AngleAxisd(-0.15 * (k - 1), Eigen::Vector3d::UnitY()).toRotationMatrix();
    kf.world_from_cam = Rigid3(r, Eigen::Vector3d(-0.4 + 0.4 * k, 0.0, 0.0));
    map.keyframes.push_back(kf);
  }
  return map;
}

cv::Mat ForegroundMask(const cv::Mat& image, const viewer::Rgb& background, int threshold) {
  cv::Mat mask(image.rows, image.cols, CV_8U, cv::Scalar(0));
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b c = image.at<cv::Vec3b>(y, x);
      const int d = std::max({std::abs(c[0] - background[2]), std::abs(c[1] - background[1]),
                              std::abs(c[2] - background[0])});
      if (d > threshold) mask.at<uint8_t>(y, x) = 255;
    }
  }
  return mask;
}

}  // namespace voom::test
