#pragma once
// Typed errors. Libraries throw these; the CLI turns them into one message and a
// non-zero exit code. Never exit() inside a library.
#include <stdexcept>
#include <string>

namespace voom {

// Base of every error voom reports to the user.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Bad user input: a missing, unreadable or malformed file. The message names the file.
class InputError : public Error {
 public:
  using Error::Error;
};

// A configuration key is missing or invalid. The message names the file and the key.
class ConfigError : public Error {
 public:
  using Error::Error;
};

// Writing an output failed (disk, permissions).
class OutputError : public Error {
 public:
  using Error::Error;
};

// A library call out of order, e.g. voom::System::Track() after Shutdown().
class UsageError : public Error {
 public:
  using Error::Error;
};

// Something went wrong inside voom that is none of the above (a bug, not the user's input):
// an exception of another type caught at a thread's boundary. what() names the thread and
// carries the original message.
class InternalError : public Error {
 public:
  using Error::Error;
};

}  // namespace voom
