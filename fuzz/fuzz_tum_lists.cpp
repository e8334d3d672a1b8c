// libFuzzer target: the TUM text readers. The first byte picks the reader: a file list
// (rgb.txt / depth.txt), a trajectory (groundtruth / estimate), a sequence folder with
// associations.txt, or one with rgb.txt and depth.txt (the rest split at the first NUL
// byte, else in half) to be associated by time.
#include <algorithm>
#include <filesystem>

#include "fuzz_input.h"
#include "voom/core/error.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const int mode = data[0] % 4;
  ++data;
  --size;
  namespace fs = std::filesystem;
  const std::string dir = voom::fuzz::WorkDir() + "/sequence";
  try {
    switch (mode) {
      case 0:
        voom::ReadFileList(voom::fuzz::WriteInput("rgb.txt", data, size));
        break;
      case 1:
        voom::ReadTumTrajectory(voom::fuzz::WriteInput("groundtruth.txt", data, size));
        break;
      case 2:
        fs::remove_all(dir);
        fs::create_directories(dir);
        voom::fuzz::WriteInput("sequence/associations.txt", data, size);
        voom::TumSequence::Open(dir);
        break;
      default: {
        fs::remove_all(dir);
        fs::create_directories(dir);
        const uint8_t* nul = std::find(data, data + size, uint8_t(0));
        const size_t split = nul != data + size ? size_t(nul - data) : size / 2;
        voom::fuzz::WriteInput("sequence/rgb.txt", data, split);
        const size_t rest = std::min(size, split + (nul != data + size ? 1 : 0));
        voom::fuzz::WriteInput("sequence/depth.txt", data + rest, size - rest);
        voom::TumSequence::Open(dir);
        break;
      }
    }
  } catch (const voom::Error&) {
  }
  return 0;
}
