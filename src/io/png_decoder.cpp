#include "voom/io/png_decoder.h"

#include <algorithm>
#include <cstring>
#include <memory>
#include <vector>

#include <libdeflate.h>

namespace voom {
namespace {

constexpr std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
constexpr std::uint32_t kMaxSide = 16384;
constexpr std::uint64_t kMaxPixels = std::uint64_t(1) << 26;

std::uint32_t BigEndian32(const std::uint8_t* p) {
  return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3];
}

bool IsLetter(std::uint8_t c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'); }

struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

libdeflate_decompressor* ThreadDecompressor() {
  thread_local std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> decompressor(
      libdeflate_alloc_decompressor());
  return decompressor.get();
}

// PNG's Paeth predictor (spec 9.4): the neighbour closest to a + b - c, ties a, b, c.
inline std::uint8_t Paeth(int a, int b, int c) {
  const int pa = std::abs(b - c), pb = std::abs(a - c), pc = std::abs(a + b - 2 * c);
  if (pa <= pb && pa <= pc) return static_cast<std::uint8_t>(a);
  return static_cast<std::uint8_t>(pb <= pc ? b : c);
}

// Sub filter, `kBpp` bytes per pixel: each byte adds the one a pixel to its left.
template <std::size_t kBpp>
void SubFilter(std::uint8_t* row, std::size_t length) {
  std::uint8_t left[kBpp];
  for (std::size_t k = 0; k < kBpp; ++k) left[k] = row[k];
  for (std::size_t i = kBpp; i + kBpp <= length; i += kBpp) {
    for (std::size_t k = 0; k < kBpp; ++k) {
      left[k] = static_cast<std::uint8_t>(left[k] + row[i + k]);
      row[i + k] = left[k];
    }
  }
}

// Undoes one row's filter in place; `prior` is the unfiltered row above (zeros for the first).
bool Unfilter(std::uint8_t filter, std::uint8_t* row, const std::uint8_t* prior, std::size_t length, std::size_t bpp) {
  switch (filter) {
    case 0:
      return true;
    case 1:
      switch (bpp) {  // the left neighbours in registers: a load after a store to it stalls
        case 1: SubFilter<1>(row, length); return true;
        case 2: SubFilter<2>(row, length); return true;
        case 3: SubFilter<3>(row, length); return true;
        case 4: SubFilter<4>(row, length); return true;
        case 6: SubFilter<6>(row, length); return true;
        case 8: SubFilter<8>(row, length); return true;
        default: break;
      }
      for (std::size_t i = bpp; i < length; ++i) row[i] = static_cast<std::uint8_t>(row[i] + row[i - bpp]);
      return true;
    case 2:
      for (std::size_t i = 0; i < length; ++i) row[i] = static_cast<std::uint8_t>(row[i] + prior[i]);
      return true;
    case 3:
      for (std::size_t i = 0; i < bpp; ++i) row[i] = static_cast<std::uint8_t>(row[i] + (prior[i] >> 1));
      for (std::size_t i = bpp; i < length; ++i) {
        row[i] = static_cast<std::uint8_t>(row[i] + ((row[i - bpp] + prior[i]) >> 1));
      }
      return true;
    case 4:
      for (std::size_t i = 0; i < bpp; ++i) row[i] = static_cast<std::uint8_t>(row[i] + prior[i]);
      for (std::size_t i = bpp; i < length; ++i) {
        row[i] = static_cast<std::uint8_t>(row[i] + Paeth(row[i - bpp], prior[i], prior[i - bpp]));
      }
      return true;
    default:
      return false;  // libpng refuses an unknown filter type
  }
}

}  // namespace

cv::Mat DecodePngFast(const std::uint8_t* data, std::size_t size) {
  if (data == nullptr || size < sizeof(kSignature) || std::memcmp(data, kSignature, sizeof(kSignature)) != 0) {
    return {};
  }
  std::uint32_t width = 0, height = 0;
  int bit_depth = 0, colour_type = -1;
  bool seen_header = false, seen_end = false, idat_done = false;
  // The IDAT payloads: one pointer when the stream is in a single chunk, else concatenated.
  const std::uint8_t* single_idat = nullptr;
  std::size_t single_idat_size = 0;
  int idat_chunks = 0;
  thread_local std::vector<std::uint8_t> joined;
  joined.clear();

  std::size_t pos = sizeof(kSignature);
  while (!seen_end) {
    if (size - pos < 12) return {};  // truncated: no room for a chunk's length, type and CRC
    const std::uint32_t length = BigEndian32(data + pos);
    if (length > 0x7fffffffu || length > size - pos - 12) return {};
    const std::uint8_t* type = data + pos + 4;
    const std::uint8_t* body = type + 4;
    if (!IsLetter(type[0]) || !IsLetter(type[1]) || !IsLetter(type[2]) || !IsLetter(type[3])) return {};
    const std::uint32_t crc = BigEndian32(body + length);
    if (static_cast<std::uint32_t>(libdeflate_crc32(0, type, length + 4)) != crc) return {};
    const bool is_idat = std::memcmp(type, "IDAT", 4) == 0;
    if (!seen_header) {
      if (std::memcmp(type, "IHDR", 4) != 0 || length != 13) return {};
      width = BigEndian32(body);
      height = BigEndian32(body + 4);
      bit_depth = body[8];
      colour_type = body[9];
      const int compression = body[10], filter_method = body[11], interlace = body[12];
      if (width == 0 || height == 0 || width > kMaxSide || height > kMaxSide ||
          std::uint64_t(width) * height > kMaxPixels) {
        return {};
      }
      if (!(bit_depth == 8 || bit_depth == 16) || !(colour_type == 0 || colour_type == 2 || colour_type == 6)) {
        return {};
      }
      if (compression != 0 || filter_method != 0 || interlace != 0) return {};
      seen_header = true;
    } else if (is_idat) {
      if (idat_done) return {};  // IDATs must be consecutive
      if (idat_chunks == 0) {
        single_idat = body;
        single_idat_size = length;
      } else {
        if (idat_chunks == 1) joined.assign(single_idat, single_idat + single_idat_size);
        joined.insert(joined.end(), body, body + length);
      }
      ++idat_chunks;
    } else {
      if (idat_chunks > 0) idat_done = true;
      if (std::memcmp(type, "IEND", 4) == 0) {
        if (length != 0 || idat_chunks == 0) return {};
        seen_end = true;
      } else if (!(type[0] & 0x20)) {
        return {};  // a second IHDR, PLTE or an unknown critical chunk: OpenCV's business
      } else if (std::memcmp(type, "tRNS", 4) == 0) {
        return {};  // transparency changes the type OpenCV decodes to
      }
      // Other ancillary chunks (text, gamma, ICC profile, ...): OpenCV does not apply them.
    }
    pos += std::size_t(length) + 12;
  }

  const int channels = colour_type == 0 ? 1 : (colour_type == 2 ? 3 : 4);
  const std::size_t bytes_per_sample = bit_depth / 8;
  const std::size_t bpp = channels * bytes_per_sample;
  const std::size_t stride = std::size_t(width) * bpp;
  const std::size_t expected = std::size_t(height) * (stride + 1);

  const std::uint8_t* stream = idat_chunks > 1 ? joined.data() : single_idat;
  const std::size_t stream_size = idat_chunks > 1 ? joined.size() : single_idat_size;
  // Deflate expands at most 1032:1; a header claiming more than the stream can hold is declined
  // before anything that size is allocated.
  if (expected / 1032 > stream_size + 64) return {};
  // Frame-sized buffers are kept per thread; a larger image gets its own.
  thread_local std::vector<std::uint8_t> frame_buffer;
  std::vector<std::uint8_t> large_buffer;
  std::vector<std::uint8_t>& raw = expected <= (std::size_t(1) << 24) ? frame_buffer : large_buffer;
  raw.resize(expected);
  std::size_t in_used = 0, out_size = 0;
  const libdeflate_result status = libdeflate_zlib_decompress_ex(ThreadDecompressor(), stream, stream_size,
                                                                 raw.data(), raw.size(), &in_used, &out_size);
  // Exactly the image's bytes from exactly the IDAT data: anything else goes to libpng.
  if (status != LIBDEFLATE_SUCCESS || out_size != expected || in_used != stream_size) return {};

  thread_local std::vector<std::uint8_t> zeros;
  zeros.assign(stride, 0);
  for (std::uint32_t r = 0; r < height; ++r) {
    std::uint8_t* row = raw.data() + std::size_t(r) * (stride + 1);
    const std::uint8_t* prior = r == 0 ? zeros.data() : row - stride;
    if (!Unfilter(row[0], row + 1, prior, stride, bpp)) return {};
  }

  // OpenCV's order: BGR / BGRA (png_set_bgr), 16-bit samples in host order (png_set_swap).
  cv::Mat image(static_cast<int>(height), static_cast<int>(width), CV_MAKETYPE(bit_depth == 8 ? CV_8U : CV_16U, channels));
  for (std::uint32_t r = 0; r < height; ++r) {
    const std::uint8_t* src = raw.data() + std::size_t(r) * (stride + 1) + 1;
    if (bit_depth == 8) {
      std::uint8_t* dst = image.ptr<std::uint8_t>(static_cast<int>(r));
      if (channels == 1) {
        std::memcpy(dst, src, stride);
      } else {
        for (std::uint32_t x = 0; x < width; ++x, src += channels, dst += channels) {
          dst[0] = src[2];
          dst[1] = src[1];
          dst[2] = src[0];
          if (channels == 4) dst[3] = src[3];
        }
      }
    } else {
      std::uint16_t* dst = image.ptr<std::uint16_t>(static_cast<int>(r));
      auto sample = [](const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); };
      if (channels == 1) {
        for (std::uint32_t x = 0; x < width; ++x) dst[x] = sample(src + 2 * x);
      } else {
        for (std::uint32_t x = 0; x < width; ++x, src += 2 * channels, dst += channels) {
          dst[0] = sample(src + 4);
          dst[1] = sample(src + 2);
          dst[2] = sample(src);
          if (channels == 4) dst[3] = sample(src + 6);
        }
      }
    }
  }
  return image;
}

}  // namespace voom
