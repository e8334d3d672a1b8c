// DecodePngFast (libdeflate) against OpenCV's decoder (libpng + zlib): the same images for
// every colour type, bit depth and row filter it takes, on PNGs written here by an encoder that
// uses zlib and picks each row's filter, on PNGs written by OpenCV and on the real TUM frames;
// and an empty result (OpenCV's turn) for every file it must not decode itself.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <zlib.h>

#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/io/png_decoder.h"
#include "voom/io/tum_sequence.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

void PutBigEndian32(Bytes* out, std::uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<std::uint8_t>(v >> shift));
}

void PutChunk(Bytes* out, const char* type, const Bytes& body) {
  PutBigEndian32(out, static_cast<std::uint32_t>(body.size()));
  const size_t type_at = out->size();
  out->insert(out->end(), type, type + 4);
  out->insert(out->end(), body.begin(), body.end());
  const uLong crc = crc32(0, out->data() + type_at, static_cast<uInt>(body.size() + 4));
  PutBigEndian32(out, static_cast<std::uint32_t>(crc));
}

struct EncodeOptions {
  int filter = -1;            // 0..4 for every row, -1: row r gets filter r % 5
  int idat_chunks = 1;        // the zlib stream split over this many IDATs (an empty one between)
  bool interlace_flag = false;
  std::vector<std::pair<std::string, Bytes>> extra_chunks;  // after IHDR
  int colour_type = -1;       // override IHDR's colour type (-1: from the image)
  Bytes trailing_stream;      // bytes appended to the zlib stream
};

// A PNG of `image` (8/16-bit, 1/3/4 channels, BGR(A) order as OpenCV holds it) with the chosen
// row filters, compressed by zlib. The reference encoder of these tests, independent of the
// decoder under test (libdeflate) and of libpng.
Bytes EncodePng(const cv::Mat& image, const EncodeOptions& options = {}) {
  const int channels = image.channels();
  const int bytes_per_sample = image.depth() == CV_16U ? 2 : 1;
  const size_t bpp = static_cast<size_t>(channels * bytes_per_sample);
  const size_t stride = image.cols * bpp;
  // PNG order: RGB(A), big-endian samples.
  std::vector<std::uint8_t> rows(image.rows * stride);
  for (int r = 0; r < image.rows; ++r) {
    for (int x = 0; x < image.cols; ++x) {
      for (int c = 0; c < channels; ++c) {
        const int source_channel = (channels >= 3 && c < 3) ? 2 - c : c;
        const std::uint32_t v = bytes_per_sample == 1
                                    ? image.ptr<std::uint8_t>(r)[x * channels + source_channel]
                                    : image.ptr<std::uint16_t>(r)[x * channels + source_channel];
        std::uint8_t* out = &rows[r * stride + (x * channels + c) * bytes_per_sample];
        if (bytes_per_sample == 1) {
          out[0] = static_cast<std::uint8_t>(v);
        } else {
          out[0] = static_cast<std::uint8_t>(v >> 8);
          out[1] = static_cast<std::uint8_t>(v);
        }
      }
    }
  }
  Bytes filtered;
  for (int r = 0; r < image.rows; ++r) {
    const std::uint8_t* cur = &rows[r * stride];
    const std::uint8_t* up = r > 0 ? &rows[(r - 1) * stride] : nullptr;
    const int filter = options.filter >= 0 ? options.filter : r % 5;
    filtered.push_back(static_cast<std::uint8_t>(filter));
    for (size_t i = 0; i < stride; ++i) {
      const int a = i >= bpp ? cur[i - bpp] : 0;
      const int b = up ? up[i] : 0;
      const int c = (up && i >= bpp) ? up[i - bpp] : 0;
      int predictor = 0;
      if (filter == 1) predictor = a;
      if (filter == 2) predictor = b;
      if (filter == 3) predictor = (a + b) / 2;
      if (filter == 4) {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        predictor = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
      }
      filtered.push_back(static_cast<std::uint8_t>(cur[i] - predictor));
    }
  }
  uLongf compressed_size = compressBound(static_cast<uLong>(filtered.size()));
  Bytes stream(compressed_size);
  EXPECT_EQ(compress2(stream.data(), &compressed_size, filtered.data(), static_cast<uLong>(filtered.size()), 6), Z_OK);
  stream.resize(compressed_size);
  stream.insert(stream.end(), options.trailing_stream.begin(), options.trailing_stream.end());

  Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  Bytes header;
  PutBigEndian32(&header, static_cast<std::uint32_t>(image.cols));
  PutBigEndian32(&header, static_cast<std::uint32_t>(image.rows));
  header.push_back(static_cast<std::uint8_t>(8 * bytes_per_sample));
  const int colour_type = channels == 1 ? 0 : (channels == 3 ? 2 : 6);
  header.push_back(static_cast<std::uint8_t>(options.colour_type >= 0 ? options.colour_type : colour_type));
  header.push_back(0);
  header.push_back(0);
  header.push_back(options.interlace_flag ? 1 : 0);
  PutChunk(&png, "IHDR", header);
  for (const auto& [type, body] : options.extra_chunks) PutChunk(&png, type.c_str(), body);
  const size_t pieces = static_cast<size_t>(std::max(1, options.idat_chunks));
  const size_t piece = (stream.size() + pieces - 1) / pieces;
  for (size_t k = 0; k < pieces; ++k) {
    const size_t begin = std::min(stream.size(), k * piece), end = std::min(stream.size(), begin + piece);
    PutChunk(&png, "IDAT", Bytes(stream.begin() + begin, stream.begin() + end));
    if (k + 1 < pieces && k == 0) PutChunk(&png, "IDAT", {});
  }
  PutChunk(&png, "IEND", {});
  return png;
}

cv::Mat RandomImage(int rows, int cols, int type, unsigned seed, bool smooth) {
  cv::Mat image(rows, cols, type);
  cv::theRNG().state = seed;
  const int max = CV_MAT_DEPTH(type) == CV_16U ? 65535 : 255;
  if (smooth) {
    // Gradients plus a little noise: the regime in which filters matter (and real images live).
    cv::Mat noise(rows, cols, type);
    cv::randu(noise, 0, max / 16 + 1);
    for (int r = 0; r < rows; ++r) {
      for (int x = 0; x < cols * image.channels(); ++x) {
        const double v = (max * 0.5) * (1 + std::sin(0.05 * r + 0.03 * x + seed));
        if (CV_MAT_DEPTH(type) == CV_16U) {
          image.ptr<std::uint16_t>(r)[x] =
              cv::saturate_cast<std::uint16_t>(v + noise.ptr<std::uint16_t>(r)[x]);
        } else {
          image.ptr<std::uint8_t>(r)[x] = cv::saturate_cast<std::uint8_t>(v + noise.ptr<std::uint8_t>(r)[x]);
        }
      }
    }
  } else {
    cv::randu(image, 0, max + 1);
  }
  return image;
}

void ExpectSameImage(const cv::Mat& fast, const cv::Mat& reference, const std::string& what) {
  ASSERT_FALSE(reference.empty()) << what;
  ASSERT_FALSE(fast.empty()) << what << ": declined";
  ASSERT_EQ(fast.type(), reference.type()) << what;
  ASSERT_EQ(fast.size(), reference.size()) << what;
  EXPECT_EQ(cv::norm(fast, reference, cv::NORM_INF), 0.0) << what;
}

cv::Mat OpenCvDecode(const Bytes& png) { return cv::imdecode(png, cv::IMREAD_UNCHANGED); }
cv::Mat FastDecode(const Bytes& png) { return DecodePngFast(png.data(), png.size()); }

const int kTypes[] = {CV_8UC1, CV_16UC1, CV_8UC3, CV_16UC3, CV_8UC4, CV_16UC4};

TEST(PngDecoder, EveryFilterColourTypeAndDepthDecodesAsOpenCv) {
  unsigned seed = 1;
  for (int type : kTypes) {
    for (bool smooth : {false, true}) {
      for (int filter = -1; filter <= 4; ++filter) {
        // Odd sizes, a one-pixel-wide and a one-row image.
        for (const cv::Size size : {cv::Size(37, 23), cv::Size(1, 9), cv::Size(17, 1)}) {
          const cv::Mat image = RandomImage(size.height, size.width, type, seed++, smooth);
          EncodeOptions options;
          options.filter = filter;
          const Bytes png = EncodePng(image, options);
          const std::string what = "type " + std::to_string(type) + " filter " + std::to_string(filter) +
                                   " size " + std::to_string(size.width) + "x" + std::to_string(size.height);
          const cv::Mat reference = OpenCvDecode(png);
          ExpectSameImage(FastDecode(png), reference, what);
          EXPECT_EQ(cv::norm(reference, image, cv::NORM_INF), 0.0) << what << ": the test encoder is wrong";
        }
      }
    }
  }
}

TEST(PngDecoder, StreamSplitOverSeveralIdatChunksAndAncillaryChunks) {
  const cv::Mat image = RandomImage(40, 50, CV_8UC3, 7, true);
  EncodeOptions options;
  options.idat_chunks = 5;  // includes an empty IDAT
  options.extra_chunks = {{"tEXt", Bytes{'a', 0, 'b'}}, {"gAMA", Bytes{0, 0, 0xb1, 0x8f}}};
  const Bytes png = EncodePng(image, options);
  ExpectSameImage(FastDecode(png), OpenCvDecode(png), "split stream");
  EXPECT_EQ(cv::norm(FastDecode(png), image, cv::NORM_INF), 0.0);
}

TEST(PngDecoder, PngsWrittenByOpenCvDecodeAsOpenCv) {
  for (int type : kTypes) {
    for (int level : {0, 1, 9}) {
      for (int strategy : {cv::IMWRITE_PNG_STRATEGY_DEFAULT, cv::IMWRITE_PNG_STRATEGY_FILTERED,
                           cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv::IMWRITE_PNG_STRATEGY_RLE,
                           cv::IMWRITE_PNG_STRATEGY_FIXED}) {
        const cv::Mat image = RandomImage(31, 45, type, 100 + level, true);
        std::vector<std::uint8_t> png;
        ASSERT_TRUE(cv::imencode(".png", image, png,
                                 {cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY, strategy}));
        const std::string what = "type " + std::to_string(type) + " level " + std::to_string(level) +
                                 " strategy " + std::to_string(strategy);
        ExpectSameImage(FastDecode(png), OpenCvDecode(png), what);
      }
    }
  }
}

TEST(PngDecoder, RealTumFramesDecodeAsOpenCv) {
  const std::string sequence = test::DataPath("tum_fr1_rpy_0_150");
  if (sequence.empty()) GTEST_SKIP() << "no real data";
  int checked = 0;
  for (const char* folder : {"rgb", "depth"}) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(fs::path(sequence) / folder)) files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    for (size_t i = 0; i < files.size(); i += 25) {
      std::ifstream in(files[i], std::ios::binary);
      const Bytes png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      ExpectSameImage(FastDecode(png), cv::imread(files[i].string(), cv::IMREAD_UNCHANGED), files[i].string());
      ++checked;
    }
  }
  EXPECT_GE(checked, 10);
}

TEST(PngDecoder, DeclinesWhatItDoesNotHandle) {
  const cv::Mat image = RandomImage(12, 10, CV_8UC3, 3, true);
  const Bytes good = EncodePng(image);
  ASSERT_FALSE(FastDecode(good).empty());

  EncodeOptions transparency;
  transparency.extra_chunks = {{"tRNS", Bytes{0, 1, 0, 2, 0, 3}}};
  const Bytes with_trns = EncodePng(image, transparency);
  EXPECT_TRUE(FastDecode(with_trns).empty()) << "tRNS makes OpenCV decode to 4 channels";
  EXPECT_EQ(OpenCvDecode(with_trns).channels(), 4);

  EncodeOptions interlaced;
  interlaced.interlace_flag = true;
  EXPECT_TRUE(FastDecode(EncodePng(image, interlaced)).empty());

  EncodeOptions palette;
  palette.extra_chunks = {{"PLTE", Bytes(9, 0)}};
  EXPECT_TRUE(FastDecode(EncodePng(image, palette)).empty());

  EncodeOptions grey_alpha;  // colour type 4 with the bytes of an RGB image: not taken
  grey_alpha.colour_type = 4;
  EXPECT_TRUE(FastDecode(EncodePng(image, grey_alpha)).empty());

  EncodeOptions unknown_critical;
  unknown_critical.extra_chunks = {{"ZZZZ", Bytes{1, 2}}};
  EXPECT_TRUE(FastDecode(EncodePng(image, unknown_critical)).empty());

  EncodeOptions extra_data;
  extra_data.trailing_stream = Bytes{1, 2, 3};
  EXPECT_TRUE(FastDecode(EncodePng(image, extra_data)).empty());

  EncodeOptions bad_filter;  // filter type 5 does not exist
  bad_filter.filter = 5;
  EXPECT_TRUE(FastDecode(EncodePng(image, bad_filter)).empty());

  // Damaged: every single-byte change of a chunk (length, type, data or CRC) and every
  // truncation is declined, never decoded to something else.
  for (size_t i = 8; i < good.size(); ++i) {
    Bytes damaged = good;
    damaged[i] ^= 0x10;
    const cv::Mat fast = FastDecode(damaged);
    EXPECT_TRUE(fast.empty()) << "byte " << i << " changed";
  }
  for (size_t length = 0; length < good.size(); ++length) {
    const Bytes truncated(good.begin(), good.begin() + length);
    EXPECT_TRUE(FastDecode(truncated).empty()) << "truncated to " << length;
  }
  EXPECT_TRUE(DecodePngFast(nullptr, 0).empty());
  // Larger than the fast path's 16384-pixel side: OpenCV's (and its size limit's) business.
  Bytes wide = good;
  wide[16] = 0;
  wide[17] = 1;
  wide[18] = 0;
  wide[19] = 0;  // width 65536; the CRC is now wrong as well, either way declined
  EXPECT_TRUE(FastDecode(wide).empty());
  // A header claiming far more pixels than its few compressed bytes can hold (16384 x 4096 RGB):
  // declined (before allocating 200 MB), whatever OpenCV then makes of it.
  Bytes claims_large;
  {
    Bytes header;
    PutBigEndian32(&header, 16384);
    PutBigEndian32(&header, 4096);
    for (std::uint8_t b : {8, 2, 0, 0, 0}) header.push_back(b);
    claims_large = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    PutChunk(&claims_large, "IHDR", header);
    PutChunk(&claims_large, "IDAT", Bytes{0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01});
    PutChunk(&claims_large, "IEND", {});
  }
  EXPECT_TRUE(FastDecode(claims_large).empty());
}

TEST(PngDecoder, ReadImagesUseItAndKeepOpenCvsErrors) {
  const std::string dir = test::TempDir("png_decoder_read");
  const cv::Mat colour = RandomImage(20, 30, CV_8UC3, 11, true);
  const Bytes png = EncodePng(colour);
  const std::string colour_path = dir + "/colour.png";
  std::ofstream(colour_path, std::ios::binary).write(reinterpret_cast<const char*>(png.data()), png.size());
  EXPECT_EQ(cv::norm(ReadColorImage(colour_path), colour, cv::NORM_INF), 0.0);

  cv::Mat depth_raw(20, 30, CV_16UC1);
  cv::randu(depth_raw, 0, 60000);
  const std::string depth_path = dir + "/depth.png";
  ASSERT_TRUE(cv::imwrite(depth_path, depth_raw));
  cv::Mat expected;
  depth_raw.convertTo(expected, CV_32F, 1.0 / 5000.0);
  EXPECT_EQ(cv::norm(ReadDepthImage(depth_path, 5000.0), expected, cv::NORM_INF), 0.0);

  // A damaged PNG is left to OpenCV, whose refusal is still an InputError naming the file.
  Bytes damaged = png;
  damaged[damaged.size() / 2] ^= 0xff;
  const std::string damaged_path = dir + "/damaged.png";
  std::ofstream(damaged_path, std::ios::binary).write(reinterpret_cast<const char*>(damaged.data()), damaged.size());
  try {
    const cv::Mat decoded = ReadColorImage(damaged_path);
    // libpng may accept a damaged ancillary part; then it is OpenCV's image.
    EXPECT_EQ(cv::norm(decoded, cv::imread(damaged_path, cv::IMREAD_UNCHANGED), cv::NORM_INF), 0.0);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(damaged_path), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace voom
