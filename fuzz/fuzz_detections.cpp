// libFuzzer target: the detection JSON reader (DetectionFile::Read).
#include "fuzz_input.h"
#include "voom/core/error.h"
#include "voom/io/detections.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = voom::fuzz::WriteInput("detections.json", data, size);
  try {
    voom::DetectionFile::Read(path);
  } catch (const voom::Error&) {
  }
  return 0;
}
