#pragma once
// Small helpers shared by the io tests.
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "voom/core/error.h"

namespace voom::test {

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

inline bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// The message of the InputError `fn` throws; a test failure when it throws something else
// or nothing.
template <class F>
std::string InputErrorOf(F&& fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return {};
}

}  // namespace voom::test
