#pragma once
#include <string>

namespace voom {

constexpr int kNumCocoCategories = 80;

// COCO class name of a contiguous category index 0..79 ("unknown" outside).
const std::string& CocoName(int category_id);
// Index of a COCO class name, or -1.
int CocoIndex(const std::string& name);

}  // namespace voom
