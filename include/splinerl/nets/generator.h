// Each agent draws its random numbers (initial weights, IQN's and NDQFN's fractions, SAC's
// policy samples) from a torch generator of its own, seeded from the run's seed, instead of
// LibTorch's process-wide one: two agents in one process (a population, a test) never
// share a stream, and nothing else in the process moves an agent's stream.
#pragma once

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <cstdint>

namespace splinerl::nets {

// A CPU generator seeded with `seed` (the stream torch::manual_seed(seed) starts).
inline at::Generator make_generator(uint64_t seed) { return at::make_generator<at::CPUGeneratorImpl>(seed); }

// For the scope's life, LibTorch's global generator runs on `gen`'s stream: modules built in
// the scope (whose constructors draw their initial weights from the global generator) draw
// from `gen`. At the end `gen` takes the state the draws left and the global generator gets
// its own state back.
class DrawFrom {
 public:
  explicit DrawFrom(at::Generator& gen) : gen_(gen), global_(at::detail::getDefaultCPUGenerator()) {
    std::lock_guard<std::mutex> lock(global_.mutex());
    saved_ = global_.get_state();
    global_.set_state(gen_.get_state());
  }
  ~DrawFrom() {
    std::lock_guard<std::mutex> lock(global_.mutex());
    gen_.set_state(global_.get_state());
    global_.set_state(saved_);
  }
  DrawFrom(const DrawFrom&) = delete;
  DrawFrom& operator=(const DrawFrom&) = delete;

 private:
  at::Generator& gen_;
  at::Generator global_;
  torch::Tensor saved_;
};

}  // namespace splinerl::nets
