#include "splinerl/replay/replay.h"

#include <algorithm>
#include <sstream>
#include <stdexcept>

namespace splinerl::replay {

ReplayBuffer::ReplayBuffer(int64_t capacity, int64_t obs_dim, int64_t action_dim, uint64_t seed)
    : capacity_(capacity), obs_dim_(obs_dim), action_dim_(action_dim), rng_(seed) {
  if (capacity < 1) throw std::invalid_argument("agent.replay_capacity must be >= 1");
  auto f = torch::TensorOptions().dtype(torch::kFloat32);
  obs_ = torch::zeros({capacity, obs_dim}, f);
  next_obs_ = torch::zeros({capacity, obs_dim}, f);
  actions_ = torch::zeros({capacity, action_dim}, f);
  rewards_ = torch::zeros({capacity}, f);
  terminated_ = torch::zeros({capacity}, f);
}

void ReplayBuffer::add(const std::vector<double>& obs, const std::vector<double>& action, double reward,
                       const std::vector<double>& next_obs, bool terminated) {
  TORCH_CHECK(static_cast<int64_t>(obs.size()) == obs_dim_ && static_cast<int64_t>(next_obs.size()) == obs_dim_,
              "replay: observation size ", obs.size(), " != ", obs_dim_);
  TORCH_CHECK(static_cast<int64_t>(action.size()) == action_dim_, "replay: action size ", action.size(),
              " != ", action_dim_);
  float* o = obs_.data_ptr<float>() + pos_ * obs_dim_;
  float* n = next_obs_.data_ptr<float>() + pos_ * obs_dim_;
  for (int64_t i = 0; i < obs_dim_; ++i) {
    o[i] = static_cast<float>(obs[i]);
    n[i] = static_cast<float>(next_obs[i]);
  }
  float* a = actions_.data_ptr<float>() + pos_ * action_dim_;
  for (int64_t i = 0; i < action_dim_; ++i) a[i] = static_cast<float>(action[i]);
  rewards_.data_ptr<float>()[pos_] = static_cast<float>(reward);
  terminated_.data_ptr<float>()[pos_] = terminated ? 1.0f : 0.0f;
  pos_ = (pos_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
}

Batch ReplayBuffer::sample(int64_t batch_size) {
  TORCH_CHECK(size_ > 0, "replay: cannot sample from an empty buffer");
  TORCH_CHECK(batch_size >= 1, "replay: batch size must be >= 1, got ", batch_size);
  // The rows are copied straight into the batch's tensors (five index_select calls cost
  // more than the copying here, issue 19); the same indices, from the same draws.
  auto f = torch::TensorOptions().dtype(torch::kFloat32);
  Batch b{torch::empty({batch_size, obs_dim_}, f), torch::empty({batch_size, action_dim_}, f),
          torch::empty({batch_size}, f), torch::empty({batch_size, obs_dim_}, f), torch::empty({batch_size}, f)};
  const float *obs = obs_.data_ptr<float>(), *next = next_obs_.data_ptr<float>(), *act = actions_.data_ptr<float>();
  const float *rew = rewards_.data_ptr<float>(), *term = terminated_.data_ptr<float>();
  float *bo = b.obs.data_ptr<float>(), *bn = b.next_obs.data_ptr<float>(), *ba = b.actions.data_ptr<float>();
  float *br = b.rewards.data_ptr<float>(), *bt = b.terminated.data_ptr<float>();
  std::uniform_int_distribution<int64_t> pick(0, size_ - 1);
  for (int64_t i = 0; i < batch_size; ++i) {
    const int64_t k = pick(rng_);
    std::copy_n(obs + k * obs_dim_, obs_dim_, bo + i * obs_dim_);
    std::copy_n(next + k * obs_dim_, obs_dim_, bn + i * obs_dim_);
    std::copy_n(act + k * action_dim_, action_dim_, ba + i * action_dim_);
    br[i] = rew[k];
    bt[i] = term[k];
  }
  return b;
}

void ReplayBuffer::save(torch::serialize::OutputArchive& ar) const {
  // Only the filled part is written.
  const int64_t n = size_;
  ar.write("obs", obs_.narrow(0, 0, n).clone());
  ar.write("next_obs", next_obs_.narrow(0, 0, n).clone());
  ar.write("actions", actions_.narrow(0, 0, n).clone());
  ar.write("rewards", rewards_.narrow(0, 0, n).clone());
  ar.write("terminated", terminated_.narrow(0, 0, n).clone());
  ar.write("meta", torch::tensor({capacity_, obs_dim_, action_dim_, pos_, size_}, torch::kLong));
  std::ostringstream rng;
  rng << rng_;
  ar.write("rng", c10::IValue(rng.str()));
}

void ReplayBuffer::load(torch::serialize::InputArchive& ar) {
  torch::Tensor meta;
  ar.read("meta", meta);
  auto m = meta.accessor<int64_t, 1>();
  if (m[0] != capacity_ || m[1] != obs_dim_ || m[2] != action_dim_) {
    std::ostringstream msg;
    msg << "checkpoint replay buffer has capacity/obs/action sizes " << m[0] << "/" << m[1] << "/" << m[2]
        << " but this run expects " << capacity_ << "/" << obs_dim_ << "/" << action_dim_;
    throw std::runtime_error(msg.str());
  }
  pos_ = m[3];
  size_ = m[4];
  torch::Tensor t;
  auto restore = [&](const char* key, torch::Tensor& dst) {
    ar.read(key, t);
    TORCH_CHECK(t.size(0) == size_, "checkpoint replay field ", key, " has ", t.size(0), " rows, expected ", size_);
    dst.narrow(0, 0, size_).copy_(t);
  };
  restore("obs", obs_);
  restore("next_obs", next_obs_);
  restore("actions", actions_);
  restore("rewards", rewards_);
  restore("terminated", terminated_);
  c10::IValue rng;
  ar.read("rng", rng);
  std::istringstream in(rng.toStringRef());
  in >> rng_;
  if (!in) throw std::runtime_error("checkpoint replay RNG state is malformed");
}

}  // namespace splinerl::replay

namespace splinerl::replay {

Batch ReplayBuffer::evenly(int64_t n) const {
  TORCH_CHECK(size_ > 0, "replay: the buffer is empty");
  TORCH_CHECK(n >= 1, "replay: evenly needs n >= 1, got ", n);
  const int64_t k = std::min(n, size_);
  const torch::Tensor idx = torch::linspace(0, static_cast<double>(size_ - 1), k, torch::kDouble).round().to(torch::kLong);
  return {obs_.index_select(0, idx), actions_.index_select(0, idx), rewards_.index_select(0, idx),
          next_obs_.index_select(0, idx), terminated_.index_select(0, idx)};
}

}  // namespace splinerl::replay
