#include "voom/io/text_lines.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "voom/core/error.h"

namespace voom {

void ForEachDataLine(const std::string& path,
                     const std::function<void(const std::vector<std::string>&, size_t)>& fn) {
  // A directory opens as a stream on Linux and reads as empty: say what it is instead.
  if (std::filesystem::is_directory(path)) throw InputError(path + ": is a directory, not a text file");
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open file");
  std::string line;
  size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    for (char& c : line) {
      if (c == ',' || c == '\t' || c == '\r') c = ' ';
    }
    const size_t start = line.find_first_not_of(' ');
    if (start == std::string::npos || line[start] == '#') continue;
    std::istringstream fields_in(line);
    std::vector<std::string> fields;
    std::string field;
    while (fields_in >> field) fields.push_back(field);
    fn(fields, number);
  }
  if (in.bad()) throw InputError(path + ":" + std::to_string(number + 1) + ": read error");
}

double ParseDouble(const std::string& text, const std::string& path, size_t line) {
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size() && std::isfinite(v)) return v;
  } catch (const std::logic_error&) {
  }
  throw InputError(path + ":" + std::to_string(line) + ": '" + text + "' is not a finite number");
}

}  // namespace voom
