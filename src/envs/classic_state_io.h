// Internal helpers of the classic tasks (CartPole, Windy Gridworld): portable uniform
// draws and the text format of save_state/load_state.
#pragma once

#include <cstdint>
#include <cstring>
#include <random>
#include <sstream>
#include <string>

#include "splinerl/envs/env.h"

namespace splinerl::envs::detail {

// A uniform double in [0, 1) from the top 53 bits of one engine output. Written out
// rather than std::uniform_real_distribution so that the same seed gives the same
// trajectory with every standard library.
inline double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// A uniform double in [lo, hi).
inline double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * uniform01(rng);
}

// A uniform integer in [0, n) by rejection (no modulo bias), n >= 1.
inline int uniform_int(std::mt19937_64& rng, int n) {
  const std::uint64_t un = static_cast<std::uint64_t>(n);
  const std::uint64_t limit = UINT64_MAX - UINT64_MAX % un;
  std::uint64_t x = rng();
  while (x >= limit) x = rng();
  return static_cast<int>(x % un);
}

// Doubles are stored as the hex of their bit pattern: exact, and NaN-safe.
inline std::uint64_t double_bits(double v) {
  std::uint64_t b = 0;
  std::memcpy(&b, &v, sizeof b);
  return b;
}
inline double bits_double(std::uint64_t b) {
  double v = 0;
  std::memcpy(&v, &b, sizeof v);
  return v;
}

// Writes "<tag> " then fields with put_*; the engine state goes last.
class StateWriter {
 public:
  explicit StateWriter(const std::string& tag) { out_ << tag; }
  void put_double(double v) { out_ << ' ' << std::hex << double_bits(v) << std::dec; }
  void put_int(long long v) { out_ << ' ' << v; }
  void put_rng(const std::mt19937_64& rng) { out_ << ' ' << rng; }
  std::string str() const { return out_.str(); }

 private:
  std::ostringstream out_;
};

// Reads what StateWriter wrote; every failure raises EnvError naming the task.
class StateReader {
 public:
  StateReader(const std::string& task, const std::string& tag, const std::string& state)
      : task_(task), in_(state) {
    std::string t;
    in_ >> t;
    if (!in_ || t != tag) fail("expected a state starting with '" + tag + "'");
  }
  double get_double(const char* field) {
    std::uint64_t b = 0;
    in_ >> std::hex >> b >> std::dec;
    if (!in_) fail(std::string("bad field '") + field + "'");
    return bits_double(b);
  }
  long long get_int(const char* field) {
    long long v = 0;
    in_ >> v;
    if (!in_) fail(std::string("bad field '") + field + "'");
    return v;
  }
  void get_rng(std::mt19937_64& rng) {
    std::mt19937_64 r;
    in_ >> r;
    if (!in_) fail("bad random number generator state");
    std::string rest;
    if (in_ >> rest) fail("trailing characters after the generator state");
    rng = r;
  }

 private:
  [[noreturn]] void fail(const std::string& what) {
    throw EnvError(task_ + ": load_state: malformed state (" + what + ")");
  }
  std::string task_;
  std::istringstream in_;
};

}  // namespace splinerl::envs::detail
