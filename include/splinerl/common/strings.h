// Small string helpers shared by error messages and reports.
#pragma once

#include <string>

namespace splinerl {

// The items of `items` (anything iterable whose elements convert to std::string) with
// `sep` between them: join({"a", "b"}, ", ") == "a, b".
template <typename Items>
std::string join(const Items& items, const std::string& sep = ", ") {
  std::string out;
  bool first = true;
  for (const auto& item : items) {
    if (!first) out += sep;
    out += item;
    first = false;
  }
  return out;
}

// The first line of `text` that is not blank, without surrounding spaces: a one-line
// message from a library's multi-line one (TorchScript's errors start with a newline).
inline std::string first_line(const std::string& text) {
  size_t begin = 0;
  while (begin < text.size()) {
    size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    size_t a = text.find_first_not_of(" \t\r", begin), b = end;
    while (b > begin && (text[b - 1] == ' ' || text[b - 1] == '\t' || text[b - 1] == '\r')) --b;
    if (a < b) return text.substr(a, b - a);
    begin = end + 1;
  }
  return std::string();
}

}  // namespace splinerl
