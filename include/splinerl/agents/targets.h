// The Bellman targets every agent's critic learns from, as pure functions of rewards,
// discounts and next-state samples (in the manner of rlax's value_learning): the agents
// compute the next-state quantities and call these; nothing here keeps state.
#pragma once

#include <torch/torch.h>

namespace splinerl::agents {

// The distributional Bellman target (Eq. 3 with the greedy a*, Appendix B), DQN's and
// DDPG's (with one action, a* is it):
//   target[b] = rewards[b] + gamma (1 - terminated[b]) next_values[b, a*_b, :],
//   a*_b = argmax_a chooser[b, a]   (ties: the lowest index; a NaN: the first NaN).
// rewards, terminated [B]; next_values [B, A, M]; chooser [B, A] -> [B, M]. Without
// gradients, on float CPU tensors, by one loop with the bits of bellman_target_reference.
torch::Tensor bellman_target(const torch::Tensor& rewards, const torch::Tensor& terminated, double gamma,
                             const torch::Tensor& next_values, const torch::Tensor& chooser);
// The same with tensor operations (the reference of the loop, and what any input that
// needs a gradient takes).
torch::Tensor bellman_target_reference(const torch::Tensor& rewards, const torch::Tensor& terminated, double gamma,
                                       const torch::Tensor& next_values, const torch::Tensor& chooser);

// SAC's soft state value target (Algorithm 4 line 10): min_q - alpha log_prob, with min_q
// [B] the smaller of the critics' means at (s, a) and log_prob [B] = log pi(a|s), a ~ pi(s).
torch::Tensor soft_value_target(const torch::Tensor& min_q, const torch::Tensor& log_prob, double alpha);

// The critics' target of SAC as the paper writes it (Algorithm 4): one sample per row,
// rewards + gamma (1 - terminated) V'(s') -> [B, 1], from the target value network's
// next_value [B].
torch::Tensor value_bootstrap_target(const torch::Tensor& rewards, const torch::Tensor& terminated, double gamma,
                                     const torch::Tensor& next_value);

// The twin-critic soft target (Haarnoja et al. 2018b, distributional): rewards + gamma (1 -
// terminated) (next_samples - alpha log pi(a'|s')) -> [B, M], with next_samples [B, M] the
// target critic's samples at (s', a'), a' ~ pi(s'), and next_log_prob [B] its log pi.
torch::Tensor soft_bellman_target(const torch::Tensor& rewards, const torch::Tensor& terminated, double gamma,
                                  const torch::Tensor& next_samples, const torch::Tensor& next_log_prob, double alpha);

}  // namespace splinerl::agents
