#include "splinerl/losses/losses.h"

namespace splinerl::losses {

using torch::Tensor;

Tensor quantile_huber(const Tensor& pred, const Tensor& taus, const Tensor& target, double kappa) {
  TORCH_CHECK(pred.dim() == 2, "quantile_huber: pred must be [B, N], got ", pred.sizes());
  TORCH_CHECK(target.dim() == 2 && target.size(0) == pred.size(0),
              "quantile_huber: target must be [B, M] with B = ", pred.size(0), ", got ", target.sizes());
  TORCH_CHECK(kappa > 0, "quantile_huber: kappa must be > 0, got ", kappa);
  Tensor t = taus.detach();
  if (t.dim() == 1) t = t.unsqueeze(0);
  TORCH_CHECK(t.dim() == 2 && t.size(-1) == pred.size(1) && (t.size(0) == 1 || t.size(0) == pred.size(0)),
              "quantile_huber: taus must be [B, N], [1, N] or [N] with N = ", pred.size(1), ", got ",
              taus.sizes());
  // delta_ij = target_j - pred_i : [B, N, M]
  Tensor delta = target.detach().unsqueeze(1) - pred.unsqueeze(2);
  Tensor abs_delta = delta.abs();
  // Eq. 7: 0.5 d^2 inside the threshold, kappa (|d| - 0.5 kappa) outside.
  Tensor huber = torch::where(abs_delta <= kappa, 0.5 * delta * delta, kappa * (abs_delta - 0.5 * kappa));
  Tensor weight = (t.unsqueeze(2) - (delta.detach() < 0).to(pred.scalar_type())).abs();
  return (weight * huber).mean(2).sum(1);
}

Tensor mmd_unrectified(const Tensor& pred, const Tensor& target) {
  TORCH_CHECK(pred.dim() == 2, "mmd_unrectified: pred must be [B, N], got ", pred.sizes());
  TORCH_CHECK(target.dim() == 2 && target.size(0) == pred.size(0),
              "mmd_unrectified: target must be [B, M] with B = ", pred.size(0), ", got ", target.sizes());
  Tensor t = target.detach();
  auto kernel_mean = [](const Tensor& a, const Tensor& b) {
    return -(a.unsqueeze(2) - b.unsqueeze(1)).abs().mean({1, 2});
  };
  return kernel_mean(pred, pred) + kernel_mean(t, t) - 2.0 * kernel_mean(pred, t);
}

Tensor huber(const Tensor& pred, const Tensor& target, double kappa) {
  TORCH_CHECK(pred.sizes() == target.sizes(), "huber: pred ", pred.sizes(), " and target ",
              target.sizes(), " differ in shape");
  Tensor d = (target.detach() - pred).reshape({pred.size(0), -1});
  Tensor a = d.abs();
  return torch::where(a <= kappa, 0.5 * d * d, kappa * (a - 0.5 * kappa)).sum(1);
}

Tensor fqf_fraction(const Tensor& fractions, const Tensor& values_at_hats, const Tensor& values_at_inner) {
  const int64_t N = values_at_hats.size(1);
  TORCH_CHECK(fractions.dim() == 2 && fractions.size(1) == N + 1,
              "fqf_fraction: fractions must be [B, N+1] with N = ", N, ", got ", fractions.sizes());
  TORCH_CHECK(values_at_inner.dim() == 2 && values_at_inner.size(1) == N - 1,
              "fqf_fraction: values_at_inner must be [B, N-1], got ", values_at_inner.sizes());
  Tensor hats = values_at_hats.detach(), inner = values_at_inner.detach();
  Tensor grad = 2 * inner - hats.narrow(1, 1, N - 1) - hats.narrow(1, 0, N - 1);
  return (grad * fractions.narrow(1, 1, N - 1)).sum(1);
}

}  // namespace splinerl::losses
