#pragma once
// Line-oriented text files (TUM lists and trajectories): '#' comments, blank lines
// skipped, fields split on whitespace or commas. Errors name the file and line.
#include <functional>
#include <string>
#include <vector>

namespace voom {

void ForEachDataLine(const std::string& path,
                     const std::function<void(const std::vector<std::string>& fields, size_t line)>& fn);
// Parses a finite number; throws InputError "path:line: ..." otherwise.
double ParseDouble(const std::string& text, const std::string& path, size_t line);

}  // namespace voom
