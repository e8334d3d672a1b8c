// libFuzzer target: the camera / system YAML reader (SystemConfig::Load, which checks
// every key it reads).
#include "fuzz_input.h"
#include "voom/core/config.h"
#include "voom/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = voom::fuzz::WriteInput("camera.yaml", data, size);
  try {
    voom::SystemConfig::Load(path);
  } catch (const voom::Error&) {
  }
  return 0;
}
