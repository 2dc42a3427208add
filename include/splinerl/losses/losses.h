// Distributional losses as pure functions (paper Section 2.1-2.2, Appendix B).
// Each returns a per-sample loss [B]; callers average over the batch.
#pragma once

#include <torch/torch.h>

namespace splinerl::losses {

// Quantile Huber loss, Eq. 6-7:  sum_i (1/M) sum_j |tau_i - 1{delta_ij < 0}| L_kappa(delta_ij),
// delta_ij = target_j - pred_i.
//   pred   [B, N]  quantile values at fractions `taus`
//   taus   [B, N] or [1, N] or [N]  fractions in [0, 1] (no gradient flows into them)
//   target [B, M]  target samples (treated as constants)
//   kappa  > 0: the Huber threshold eta of Eq. 7.
// Fused (issue 19): one loop forward and one autograd node backward instead of about 25
// tensor operations, with the bits of quantile_huber_reference, its value and its gradient
// (tests/core/test_losses.cpp holds them together).
torch::Tensor quantile_huber(const torch::Tensor& pred, const torch::Tensor& taus,
                             const torch::Tensor& target, double kappa = 1.0);
// The same loss written with tensor operations and autograd: the reference.
torch::Tensor quantile_huber_reference(const torch::Tensor& pred, const torch::Tensor& taus,
                                       const torch::Tensor& target, double kappa = 1.0);

// Squared MMD of Eq. 9 with the unrectified kernel k(x, y) = -|x - y| (Section 4):
//   (1/N^2) sum k(p_i, p_j) + (1/M^2) sum k(t_i, t_j) - (2/NM) sum k(p_i, t_j).
//   pred [B, N], target [B, M] (constants).
// t.mean(-1) and loss.mean() (loss [B], with its gradient), with their bits, computed by a
// loop instead of ATen's reduction (issue 19) where the loop's order is known to be ATen's
// (float32, contiguous, lengths 1-4, 8, 16, 24, 32; losses.cpp probes it), else by ATen.
// mean_last_dim is for values without a gradient: a tensor that needs one goes to ATen.
torch::Tensor mean_last_dim(const torch::Tensor& t);
torch::Tensor batch_mean(const torch::Tensor& loss);
// Whether those loops serve here: ATen runs the sum kernel they follow (probed once).
bool sum_loop_matches_aten();

// Fused like quantile_huber, with the bits of mmd_unrectified_reference.
torch::Tensor mmd_unrectified(const torch::Tensor& pred, const torch::Tensor& target);
torch::Tensor mmd_unrectified_reference(const torch::Tensor& pred, const torch::Tensor& target);

// Huber loss on scalar values (plain DQN): pred [B, 1] or [B], target same.
// Fused like quantile_huber, with the bits of huber_reference.
torch::Tensor huber(const torch::Tensor& pred, const torch::Tensor& target, double kappa = 1.0);
torch::Tensor huber_reference(const torch::Tensor& pred, const torch::Tensor& target, double kappa = 1.0);

// FQF fraction loss (Yang et al. 2019; paper Algorithm 2 line 14). `fractions` [B, N+1]
// (tau_0 = 0 ... tau_N = 1, with gradient into the proposal network), `values_at_hats`
// [B, N] = Z(tau_hat_i), `values_at_inner` [B, N-1] = Z(tau_i) for i = 1..N-1, both
// constants. Returns sum_i dW1/dtau_i * tau_i, whose gradient is the W1 gradient
//   dW1/dtau_i = 2 Z(tau_i) - Z(tau_hat_i) - Z(tau_hat_{i-1}).
torch::Tensor fqf_fraction(const torch::Tensor& fractions, const torch::Tensor& values_at_hats,
                           const torch::Tensor& values_at_inner);

}  // namespace splinerl::losses
