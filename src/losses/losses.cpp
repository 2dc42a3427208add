#include "splinerl/losses/losses.h"

#include "splinerl/common/kernels.h"

#include "loss_kernels.h"
#include "../common/nan_scan.h"
#include "../common/probe_numbers.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <cmath>
#include <cstring>

namespace splinerl::losses {

using torch::Tensor;
using torch::autograd::variable_list;

namespace {

// The checks both versions of the quantile Huber loss make; returns taus as [1 or B, N].
Tensor checked_taus(const Tensor& pred, const Tensor& taus, const Tensor& target, double kappa) {
  TORCH_CHECK(pred.dim() == 2, "quantile_huber: pred must be [B, N], got ", pred.sizes());
  TORCH_CHECK(target.dim() == 2 && target.size(0) == pred.size(0),
              "quantile_huber: target must be [B, M] with B = ", pred.size(0), ", got ", target.sizes());
  TORCH_CHECK(kappa > 0, "quantile_huber: kappa must be > 0, got ", kappa);
  Tensor t = taus.detach();
  if (t.dim() == 1) t = t.unsqueeze(0);
  TORCH_CHECK(t.dim() == 2 && t.size(-1) == pred.size(1) && (t.size(0) == 1 || t.size(0) == pred.size(0)),
              "quantile_huber: taus must be [B, N], [1, N] or [N] with N = ", pred.size(1), ", got ",
              taus.sizes());
  return t;
}

}  // namespace

// Whether kernels::aten_order_sum gives ATen's bits here, for every length it claims: held
// once to at::sum and at::mean over the last dimension of [3, n] and to the mean of a [n]
// vector, on fixed numbers with full mantissas over 2^-20..2^20 (an integer hash, so the
// torch RNG is not touched). AVX-512's 16 lanes would differ at n = 32, for one.
bool sum_loop_matches_aten() {
  static const bool matches = [] {
    torch::NoGradGuard ng;
    ProbeNumbers numbers(3266489917u);
    auto same = [](float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; };
    for (int64_t n = 0; n <= 32; ++n) {
      if (!kernels::aten_order_known(n)) continue;
      Tensor t = torch::empty({3, n});
      for (int64_t i = 0; i < 3 * n; ++i) t.data_ptr<float>()[i] = numbers.spread();
      const Tensor sum = t.sum(-1), mean = t.mean(-1), whole = t[1].mean();
      for (int64_t r = 0; r < 3; ++r) {
        const float s = kernels::aten_order_sum(t.data_ptr<float>() + r * n, n);
        if (!same(s, sum[r].item<float>())) return false;
        if (n > 0 && !same(s / static_cast<float>(n), mean[r].item<float>())) return false;
      }
      if (n > 0 && !same(kernels::aten_order_sum(t.data_ptr<float>() + n, n) / static_cast<float>(n),
                         whole.item<float>())) {
        return false;
      }
    }
    return true;
  }();
  return matches;
}

namespace {

// Where two NaNs meet in a sum, which one's sign and payload the result keeps depends on the
// operands' order in the machine code, which the loops do not promise to share with ATen's,
// and the sign shows in episodes.csv ("nan" or "-nan"). So a loop whose result holds a NaN
// is done again by ATen.
bool has_nan(const Tensor& t) { return splinerl::has_nan(t.data_ptr<float>(), t.numel()); }

// Whether the last dimension of t (float32, contiguous, on the CPU) can be summed by the loop.
bool loop_sums(const Tensor& t) {
  return fast_kernels() && t.scalar_type() == torch::kFloat32 && t.device().is_cpu() && t.is_contiguous() && t.dim() >= 1 && t.size(-1) > 0 &&
         kernels::aten_order_known(t.size(-1)) && sum_loop_matches_aten();
}

// The gradient of the mean of a [B] loss, as MeanBackward0 computes it: the incoming
// gradient expanded to the input's shape and divided by its number of elements.
struct BatchMeanBackward : public torch::autograd::Node {
  int64_t n = 0;
  std::string name() const override { return "BatchMeanBackward"; }
  variable_list apply(variable_list&& grads) override {
    const Tensor& g = grads[0];
    if (g.scalar_type() != torch::kFloat32 || !g.device().is_cpu() || g.numel() != 1) return {g.expand({n}) / n};
    // Every element of the expanded gradient is g, so each quotient is g / n, rounded once.
    return {torch::full({n}, g.data_ptr<float>()[0] / static_cast<float>(n), g.options())};
  }
};

}  // namespace

Tensor mean_last_dim(const Tensor& t) {
  if ((torch::GradMode::is_enabled() && t.requires_grad()) || !loop_sums(t)) return t.mean(-1);
  const int64_t n = t.size(-1), rows = t.numel() / n;  // n > 0 (loop_sums)
  std::vector<int64_t> shape(t.sizes().begin(), t.sizes().end() - 1);
  Tensor out = torch::empty(shape, t.options());
  const float* in = t.data_ptr<float>();
  float* o = out.data_ptr<float>();
  for (int64_t r = 0; r < rows; ++r) o[r] = kernels::aten_order_sum(in + r * n, n) / static_cast<float>(n);
  return has_nan(out) ? t.mean(-1) : out;
}

Tensor batch_mean(const Tensor& loss) {
  TORCH_CHECK(loss.dim() == 1, "batch_mean: the loss must be [B], got ", loss.sizes());
  if (!loop_sums(loss) || loss.size(0) == 0) return loss.mean();
  const int64_t n = loss.size(0);
  const float value = kernels::aten_order_sum(loss.data_ptr<float>(), n) / static_cast<float>(n);
  if (std::isnan(value)) return loss.mean();  // ATen's NaN (see has_nan)
  Tensor out = torch::full({}, value, loss.options().requires_grad(false));
  if (torch::autograd::compute_requires_grad(loss)) {
    auto node = std::shared_ptr<BatchMeanBackward>(new BatchMeanBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(loss));
    node->n = n;
    torch::autograd::set_history(out, node);
  }
  return out;
}

Tensor quantile_huber_reference(const Tensor& pred, const Tensor& taus, const Tensor& target, double kappa) {
  const Tensor t = checked_taus(pred, taus, target, kappa);
  // delta_ij = target_j - pred_i : [B, N, M]
  Tensor delta = target.detach().unsqueeze(1) - pred.unsqueeze(2);
  Tensor abs_delta = delta.abs();
  // Eq. 7: 0.5 d^2 inside the threshold, kappa (|d| - 0.5 kappa) outside.
  Tensor huber = torch::where(abs_delta <= kappa, 0.5 * delta * delta, kappa * (abs_delta - 0.5 * kappa));
  Tensor weight = (t.unsqueeze(2) - (delta.detach() < 0).to(pred.scalar_type())).abs();
  return (weight * huber).mean(2).sum(1);
}

namespace {

// The fused loss's one autograd node: from the saved delta and taus, the gradient of pred
// as the reference's graph computes it (its elementwise steps in loss_kernels.cpp; the sum
// over the M targets by ATen's own reduction, the one the reference's broadcast backward
// runs).
struct QuantileHuberBackward : public torch::autograd::Node {
  Tensor delta, taus;
  double kappa = 1.0;
  std::string name() const override { return "QuantileHuberBackward"; }
  void release_variables() override {
    delta.reset();
    taus.reset();
  }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(delta.defined(), "quantile_huber: backward through the graph a second time; use retain_graph=true");
    const Tensor g = grads[0].contiguous();
    const int64_t B = delta.size(0), N = delta.size(1), M = delta.size(2);
    Tensor minus_grad_delta = torch::empty_like(delta);
    AT_DISPATCH_FLOATING_TYPES(delta.scalar_type(), "quantile_huber_backward", [&] {
      kernels::quantile_huber_backward<scalar_t>(delta.data_ptr<scalar_t>(), taus.data_ptr<scalar_t>(),
                                                 g.data_ptr<scalar_t>(), B, N, M, taus.size(0), kappa,
                                                 minus_grad_delta.data_ptr<scalar_t>());
    });
    if (!loop_sums(minus_grad_delta)) return {minus_grad_delta.sum(2)};
    Tensor grad_pred = torch::empty({B, N}, delta.options());  // .sum(2), by the loop
    const float* m = minus_grad_delta.data_ptr<float>();
    float* out = grad_pred.data_ptr<float>();
    for (int64_t r = 0; r < B * N; ++r) out[r] = kernels::aten_order_sum(m + r * M, M);
    if (has_nan(grad_pred)) return {minus_grad_delta.sum(2)};
    return {grad_pred};
  }
};

}  // namespace

Tensor quantile_huber(const Tensor& pred, const Tensor& taus, const Tensor& target, double kappa) {
  const Tensor t0 = checked_taus(pred, taus, target, kappa);
  const auto type = pred.scalar_type();
  // Mixed dtypes promote in the reference (a float64 tau makes the loss float64): those, and
  // anything but CPU floating point, take it.
  if (!fast_kernels() || (type != torch::kFloat32 && type != torch::kFloat64) || !pred.device().is_cpu() ||
      t0.scalar_type() != type || target.scalar_type() != type) {
    return quantile_huber_reference(pred, taus, target, kappa);
  }
  const Tensor p = pred.detach().contiguous();
  const Tensor t = t0.contiguous();
  const Tensor z = target.detach().contiguous();
  const int64_t B = p.size(0), N = p.size(1), M = z.size(1);
  Tensor delta = torch::empty({B, N, M}, p.options());
  Tensor weighted = torch::empty({B, N, M}, p.options());
  AT_DISPATCH_FLOATING_TYPES(type, "quantile_huber", [&] {
    kernels::quantile_huber_forward<scalar_t>(p.data_ptr<scalar_t>(), t.data_ptr<scalar_t>(), z.data_ptr<scalar_t>(),
                                              B, N, M, t.size(0), kappa, delta.data_ptr<scalar_t>(),
                                              weighted.data_ptr<scalar_t>());
  });
  // The reference's own reductions on the same numbers, mean(2).sum(1): by ATen, or by the
  // loop in ATen's order where it is known (issue 19: two operations fewer).
  Tensor loss;
  if (loop_sums(weighted) && kernels::aten_order_known(N)) {
    loss = torch::empty({B}, p.options());
    const float* w = weighted.data_ptr<float>();
    float* out = loss.data_ptr<float>();
    std::vector<float> row(static_cast<size_t>(N));
    for (int64_t b = 0; b < B; ++b) {
      for (int64_t i = 0; i < N; ++i) row[i] = kernels::aten_order_sum(w + (b * N + i) * M, M) / static_cast<float>(M);
      out[b] = kernels::aten_order_sum(row.data(), N);
    }
    if (has_nan(loss)) loss = weighted.mean(2).sum(1);
  } else {
    loss = weighted.mean(2).sum(1);
  }
  if (torch::autograd::compute_requires_grad(pred)) {
    auto node = std::shared_ptr<QuantileHuberBackward>(new QuantileHuberBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(pred));
    node->delta = std::move(delta);
    node->taus = t;
    node->kappa = kappa;
    torch::autograd::set_history(loss, node);
  }
  return loss;
}

Tensor mmd_unrectified_reference(const Tensor& pred, const Tensor& target) {
  TORCH_CHECK(pred.dim() == 2, "mmd_unrectified: pred must be [B, N], got ", pred.sizes());
  TORCH_CHECK(target.dim() == 2 && target.size(0) == pred.size(0),
              "mmd_unrectified: target must be [B, M] with B = ", pred.size(0), ", got ", target.sizes());
  Tensor t = target.detach();
  auto kernel_mean = [](const Tensor& a, const Tensor& b) {
    return -(a.unsqueeze(2) - b.unsqueeze(1)).abs().mean({1, 2});
  };
  return kernel_mean(pred, pred) + kernel_mean(t, t) - 2.0 * kernel_mean(pred, t);
}

namespace {

struct MmdBackward : public torch::autograd::Node {
  Tensor pred, target;  // [B, N], [B, M], detached
  std::string name() const override { return "MmdBackward"; }
  void release_variables() override {
    pred.reset();
    target.reset();
  }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(pred.defined(), "mmd_unrectified: backward through the graph a second time; use retain_graph=true");
    const Tensor g = grads[0].contiguous();
    const int64_t B = pred.size(0), N = pred.size(1), M = target.size(1);
    // The reference's graph: the loss's gradient g reaches k(pred, pred) as g and
    // 2 k(pred, target) as -g (so the mean of |pred - target| gets 2g, and that of
    // |pred - pred| gets -g); each pairwise term gives the first argument the sum over j of
    // its pieces and the second minus the sum over i; autograd adds the three
    // contributions to pred in the order (pp first argument + pp second) + pt first (found
    // by the test, which tries the reference's graph as g++ builds it: the operands'
    // evaluation order decides it, so another compiler may need another order here).
    Tensor gpp = -g, gpt = -((-g) * 2.0);
    Tensor spp = torch::empty({B, N, N}, pred.options()), spt = torch::empty({B, N, M}, pred.options());
    AT_DISPATCH_FLOATING_TYPES(pred.scalar_type(), "mmd_backward", [&] {
      const scalar_t* p = pred.data_ptr<scalar_t>();
      kernels::scaled_signs<scalar_t>(p, p, gpp.data_ptr<scalar_t>(), B, N, N, spp.data_ptr<scalar_t>());
      kernels::scaled_signs<scalar_t>(p, target.data_ptr<scalar_t>(), gpt.data_ptr<scalar_t>(), B, N, M,
                                      spt.data_ptr<scalar_t>());
    });
    const Tensor pp_first = spp.sum(2), pp_second = -spp.sum(1), pt_first = spt.sum(2);
    return {(pp_first + pp_second) + pt_first};
  }
};

}  // namespace

Tensor mmd_unrectified(const Tensor& pred, const Tensor& target) {
  TORCH_CHECK(pred.dim() == 2, "mmd_unrectified: pred must be [B, N], got ", pred.sizes());
  TORCH_CHECK(target.dim() == 2 && target.size(0) == pred.size(0),
              "mmd_unrectified: target must be [B, M] with B = ", pred.size(0), ", got ", target.sizes());
  const auto type = pred.scalar_type();
  if (!fast_kernels() || (type != torch::kFloat32 && type != torch::kFloat64) || !pred.device().is_cpu() ||
      target.scalar_type() != type) {
    return mmd_unrectified_reference(pred, target);
  }
  const Tensor p = pred.detach().contiguous(), t = target.detach().contiguous();
  const int64_t B = p.size(0), N = p.size(1), M = t.size(1);
  Tensor dpp = torch::empty({B, N, N}, p.options()), dtt = torch::empty({B, M, M}, p.options()),
         dpt = torch::empty({B, N, M}, p.options());
  AT_DISPATCH_FLOATING_TYPES(type, "mmd", [&] {
    const scalar_t *pp = p.data_ptr<scalar_t>(), *tp = t.data_ptr<scalar_t>();
    kernels::pairwise_distance<scalar_t>(pp, pp, B, N, N, dpp.data_ptr<scalar_t>());
    kernels::pairwise_distance<scalar_t>(tp, tp, B, M, M, dtt.data_ptr<scalar_t>());
    kernels::pairwise_distance<scalar_t>(pp, tp, B, N, M, dpt.data_ptr<scalar_t>());
  });
  // The reference's reductions and combination, on the same numbers (no graph).
  Tensor loss;
  {
    torch::NoGradGuard ng;
    loss = -dpp.mean({1, 2}) + -dtt.mean({1, 2}) - 2.0 * -dpt.mean({1, 2});
  }
  if (torch::autograd::compute_requires_grad(pred)) {
    auto node = std::shared_ptr<MmdBackward>(new MmdBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(pred));
    node->pred = p;
    node->target = t;
    torch::autograd::set_history(loss, node);
  }
  return loss;
}

Tensor huber_reference(const Tensor& pred, const Tensor& target, double kappa) {
  TORCH_CHECK(pred.sizes() == target.sizes(), "huber: pred ", pred.sizes(), " and target ",
              target.sizes(), " differ in shape");
  Tensor d = (target.detach() - pred).reshape({pred.size(0), -1});
  Tensor a = d.abs();
  return torch::where(a <= kappa, 0.5 * d * d, kappa * (a - 0.5 * kappa)).sum(1);
}

namespace {

struct HuberBackward : public torch::autograd::Node {
  Tensor delta;  // [rows, cols]
  std::vector<int64_t> pred_sizes;
  double kappa = 1.0;
  std::string name() const override { return "HuberBackward"; }
  void release_variables() override { delta.reset(); }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(delta.defined(), "huber: backward through the graph a second time; use retain_graph=true");
    const Tensor g = grads[0].contiguous();
    Tensor out = torch::empty_like(delta);
    AT_DISPATCH_FLOATING_TYPES(delta.scalar_type(), "huber_backward", [&] {
      kernels::huber_backward<scalar_t>(delta.data_ptr<scalar_t>(), g.data_ptr<scalar_t>(), delta.size(0),
                                        delta.size(1), kappa, out.data_ptr<scalar_t>());
    });
    return {out.view(pred_sizes)};
  }
};

}  // namespace

Tensor huber(const Tensor& pred, const Tensor& target, double kappa) {
  TORCH_CHECK(pred.sizes() == target.sizes(), "huber: pred ", pred.sizes(), " and target ",
              target.sizes(), " differ in shape");
  const auto type = pred.scalar_type();
  if (!fast_kernels() || (type != torch::kFloat32 && type != torch::kFloat64) || !pred.device().is_cpu() ||
      target.scalar_type() != type || pred.dim() < 1) {
    return huber_reference(pred, target, kappa);
  }
  const Tensor p = pred.detach().contiguous(), z = target.detach().contiguous();
  const int64_t rows = pred.size(0), cols = rows > 0 ? pred.numel() / rows : 0;
  Tensor delta = torch::empty({rows, cols}, p.options()), value = torch::empty({rows, cols}, p.options());
  AT_DISPATCH_FLOATING_TYPES(type, "huber", [&] {
    kernels::huber_forward<scalar_t>(p.data_ptr<scalar_t>(), z.data_ptr<scalar_t>(), p.numel(), kappa,
                                     delta.data_ptr<scalar_t>(), value.data_ptr<scalar_t>());
  });
  Tensor loss = value.sum(1);  // the reference's reduction, on the same numbers
  if (torch::autograd::compute_requires_grad(pred)) {
    auto node = std::shared_ptr<HuberBackward>(new HuberBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(pred));
    node->delta = std::move(delta);
    node->pred_sizes = pred.sizes().vec();
    node->kappa = kappa;
    torch::autograd::set_history(loss, node);
  }
  return loss;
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
