// libFuzzer target: the configuration parser on arbitrary TOML text and on arbitrary
// `--set` overrides (issue 20). Input: TOML text, then optionally a 0 byte and overrides
// separated by newlines. Everything bad must be refused with config::ConfigError (or a
// std::exception naming it), never crash or hang; a configuration it accepts must print
// as TOML and parse back to the same text.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/config/config.h"

namespace sc = splinerl::config;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const size_t zero = input.find('\0');
  const std::string toml = input.substr(0, zero);
  std::vector<std::string> overrides;
  if (zero != std::string::npos) {
    std::istringstream lines(input.substr(zero + 1));
    for (std::string line; std::getline(lines, line);) overrides.push_back(line);
  }
  sc::RunConfig c;
  try {
    c = sc::parse_config(toml, overrides, "fuzz");
  } catch (const std::exception&) {
    return 0;
  }
  // Accepted: its TOML is a fixed point of the parser.
  const std::string text = sc::to_toml(c);
  std::string again;
  try {
    again = sc::to_toml(sc::parse_config(text, {}, "fuzz round trip"));
  } catch (const std::exception& e) {
    std::abort();  // the parser refused its own output
  }
  if (again != text) std::abort();
  return 0;
}
