// libFuzzer target: voom's own PLY reader (viewer::ReadPly, for `voom render --dense`).
// `voom compare` reads PLY through PCL and Open3D, which are not voom code.
#include "fuzz_input.h"
#include "voom/core/error.h"
#include "voom/viewer/ply_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = voom::fuzz::WriteInput("input.ply", data, size);
  try {
    voom::viewer::ReadPly(path);
  } catch (const voom::Error&) {
  }
  return 0;
}
