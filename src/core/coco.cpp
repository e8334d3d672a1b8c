#include "voom/core/coco.h"

#include <array>

namespace voom {

namespace {
const std::array<std::string, kNumCocoCategories>& Names() {
  static const std::array<std::string, kNumCocoCategories> names = {
      "person",        "bicycle",      "car",           "motorcycle",    "airplane",     "bus",
      "train",         "truck",        "boat",          "traffic light", "fire hydrant", "stop sign",
      "parking meter", "bench",        "bird",          "cat",           "dog",          "horse",
      "sheep",         "cow",          "elephant",      "bear",          "zebra",        "giraffe",
      "backpack",      "umbrella",     "handbag",       "tie",           "suitcase",     "frisbee",
      "skis",          "snowboard",    "sports ball",   "kite",          "baseball bat", "baseball glove",
      "skateboard",    "surfboard",    "tennis racket", "bottle",        "wine glass",   "cup",
      "fork",          "knife",        "spoon",         "bowl",          "banana",       "apple",
      "sandwich",      "orange",       "broccoli",      "carrot",        "hot dog",      "pizza",
      "donut",         "cake",         "chair",         "couch",         "potted plant", "bed",
      "dining table",  "toilet",       "tv",            "laptop",        "mouse",        "remote",
      "keyboard",      "cell phone",   "microwave",     "oven",          "toaster",      "sink",
      "refrigerator",  "book",         "clock",         "vase",          "scissors",     "teddy bear",
      "hair drier",    "toothbrush"};
  return names;
}
}  // namespace

const std::string& CocoName(int category_id) {
  static const std::string unknown = "unknown";
  if (category_id < 0 || category_id >= kNumCocoCategories) return unknown;
  return Names()[category_id];
}

int CocoIndex(const std::string& name) {
  for (int i = 0; i < kNumCocoCategories; ++i) {
    if (Names()[i] == name) return i;
  }
  return -1;
}

}  // namespace voom
