// Fixed numbers for the run-time probes that check a loop against the ATen kernel it
// follows (issue 19: nets/optim.cpp, nets/mlp.cpp, losses/losses.cpp). An xorshift over 32
// bits, so that a probe never draws from the torch RNG that training uses.
#pragma once

#include <cstdint>
#include <cstring>

namespace splinerl {

class ProbeNumbers {
 public:
  explicit ProbeNumbers(uint32_t seed) : h_(seed) {}
  // A float with a random mantissa and the given sign and exponent bits.
  float with_exponent(uint32_t exponent_bits) { return from_bits(exponent_bits | (next() & 0x7fffffu)); }
  // A float with a random sign, exponent in 2^-20 .. 2^20 and mantissa.
  float spread() {
    const uint32_t h = next();
    return from_bits((h & 0x80000000u) | ((107u + (h >> 8) % 41u) << 23) | (h & 0x7fffffu));
  }

 private:
  uint32_t next() {
    h_ ^= h_ << 13;
    h_ ^= h_ >> 17;
    h_ ^= h_ << 5;
    return h_;
  }
  static float from_bits(uint32_t bits) {
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
  }
  uint32_t h_;
};

}  // namespace splinerl
