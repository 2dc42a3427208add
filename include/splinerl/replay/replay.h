// Uniform replay buffer of (s, a, r, s', terminated) transitions. Actions are stored as
// float vectors so discrete (one index) and continuous agents share it. Its contents,
// write position and sampling RNG are saved in checkpoints.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <random>
#include <vector>

namespace splinerl::replay {

struct Batch {
  torch::Tensor obs;         // [B, obs_dim] float32
  torch::Tensor actions;     // [B, action_dim] float32
  torch::Tensor rewards;     // [B]
  torch::Tensor next_obs;    // [B, obs_dim]
  torch::Tensor terminated;  // [B] 1 where s' is terminal (no bootstrap), else 0
};

class ReplayBuffer {
 public:
  ReplayBuffer(int64_t capacity, int64_t obs_dim, int64_t action_dim, uint64_t seed);
  void add(const std::vector<double>& obs, const std::vector<double>& action, double reward,
           const std::vector<double>& next_obs, bool terminated);
  Batch sample(int64_t batch_size);
  // min(n, size()) stored transitions taken evenly over the buffer's slots, without
  // drawing from its RNG (for studies of a trained run's states).
  Batch evenly(int64_t n) const;
  int64_t size() const { return size_; }
  int64_t capacity() const { return capacity_; }
  int64_t position() const { return pos_; }

  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);  // raises on a size mismatch

 private:
  int64_t capacity_, obs_dim_, action_dim_;
  int64_t pos_ = 0, size_ = 0;
  torch::Tensor obs_, actions_, rewards_, next_obs_, terminated_;
  std::mt19937_64 rng_;
};

}  // namespace splinerl::replay
