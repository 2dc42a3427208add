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

}  // namespace splinerl
