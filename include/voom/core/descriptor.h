#pragma once
// The ORB descriptor, shared by the features (extraction, matching), the map (keyframes,
// points) and the map file.
#include <array>
#include <cstdint>

namespace voom {

using Descriptor = std::array<uint8_t, 32>;  // 256-bit rotated BRIEF

}  // namespace voom
