#pragma once
// A fast path for the PNG files RGB-D sequences ship (TUM: 8-bit RGB colour, 16-bit grey
// depth). libpng inflates through zlib, which was over half of a run's image decoding; here
// the zlib stream is inflated by libdeflate (about 2.4x faster) and the rows are unfiltered
// directly, giving exactly what cv::imread(path, cv::IMREAD_UNCHANGED) gives: same type, BGR /
// BGRA channel order, 16-bit samples in host order, same values.
//
// Only the plain case is handled: a well-formed file (every chunk's CRC right, IHDR first,
// consecutive IDATs, IEND), grey, RGB or RGBA at 8 or 16 bits, not interlaced, no tRNS and no
// PLTE, at most 16384 pixels a side. Anything else (other colour types and depths, damaged or
// truncated files, extra or missing image data) returns an empty Mat: the caller then decodes
// with OpenCV, which reads it or names the error as before, so what is decoded, or refused,
// never depends on this path.
#include <cstddef>
#include <cstdint>

#include <opencv2/core/mat.hpp>

namespace voom {

// The decoded image (see above), or an empty Mat when the file is not one this path decodes.
cv::Mat DecodePngFast(const std::uint8_t* data, std::size_t size);

}  // namespace voom
