#pragma once
// Little-endian binary output (PLY binary_little_endian bodies).
#include <cstring>
#include <ostream>

namespace voom {

template <typename T>
void PutLittleEndian(std::ostream& out, T value) {
  // x86 and ARM Linux are little endian; PLY binary_little_endian matches memory order.
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.write(bytes, sizeof(T));
}

}  // namespace voom
