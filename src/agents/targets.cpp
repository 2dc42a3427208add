// The Bellman targets: see include/splinerl/agents/targets.h.
#include "splinerl/agents/targets.h"
#include "splinerl/common/kernels.h"

#include <cmath>

namespace splinerl::agents {

using torch::Tensor;

Tensor bellman_target_reference(const Tensor& rewards, const Tensor& terminated, double gamma, const Tensor& next_values,
                      const Tensor& chooser) {
  TORCH_CHECK(next_values.dim() == 3, "bellman_target: next_values must be [B, A, M], got ", next_values.sizes());
  const int64_t B = next_values.size(0), A = next_values.size(1), M = next_values.size(2);
  TORCH_CHECK(chooser.dim() == 2 && chooser.size(0) == B && chooser.size(1) == A,
              "bellman_target: chooser must be [B, A] = [", B, ", ", A, "], got ", chooser.sizes());
  TORCH_CHECK(rewards.dim() == 1 && rewards.size(0) == B && terminated.dim() == 1 && terminated.size(0) == B,
              "bellman_target: rewards and terminated must be [B] = [", B, "], got ", rewards.sizes(), " and ",
              terminated.sizes());
  Tensor best = chooser.argmax(1).view({B, 1, 1}).expand({B, 1, M});
  Tensor z = next_values.gather(1, best).squeeze(1);
  return rewards.unsqueeze(1) + gamma * (1.0 - terminated).unsqueeze(1) * z;
}

namespace {

// torch::argmax's choice along a row: the first largest value, or the first NaN.
template <typename T>
int64_t argmax_like_aten(const T* row, int64_t n) {
  int64_t best = 0;
  for (int64_t a = 1; a < n; ++a) {
    if (std::isnan(row[best])) break;
    if (std::isnan(row[a]) || row[a] > row[best]) best = a;
  }
  return best;
}

}  // namespace

// One loop instead of about a dozen tensor operations (issue 19), rounding as
// bellman_target_reference's operations do: gamma (1 - t) once per row (float), times z,
// plus r; a* as argmax picks it. test_update_path holds the two together bit for bit.
Tensor bellman_target(const Tensor& rewards, const Tensor& terminated, double gamma, const Tensor& next_values,
                      const Tensor& chooser) {
  const auto type = next_values.scalar_type();
  const bool plain = fast_kernels() && next_values.dim() == 3 && chooser.dim() == 2 && rewards.dim() == 1 && terminated.dim() == 1 &&
                     (type == torch::kFloat32 || type == torch::kFloat64) && chooser.scalar_type() == type &&
                     rewards.scalar_type() == type && terminated.scalar_type() == type &&
                     next_values.device().is_cpu() &&
                     !(torch::autograd::GradMode::is_enabled() &&
                       (next_values.requires_grad() || rewards.requires_grad() || chooser.requires_grad()));
  if (!plain) return bellman_target_reference(rewards, terminated, gamma, next_values, chooser);
  const int64_t B = next_values.size(0), A = next_values.size(1), M = next_values.size(2);
  TORCH_CHECK(chooser.size(0) == B && chooser.size(1) == A, "bellman_target: chooser must be [B, A] = [", B, ", ",
              A, "], got ", chooser.sizes());
  TORCH_CHECK(rewards.size(0) == B && terminated.size(0) == B, "bellman_target: rewards and terminated must be [B] = [",
              B, "], got ", rewards.sizes(), " and ", terminated.sizes());
  const Tensor z = next_values.contiguous(), c = chooser.contiguous(), r = rewards.contiguous(),
               t = terminated.contiguous();
  Tensor out = torch::empty({B, M}, z.options());
  AT_DISPATCH_FLOATING_TYPES(type, "bellman_target", [&] {
    using T = scalar_t;
    const T g = static_cast<T>(gamma);
    const T* zp = z.data_ptr<T>();
    const T* cp = c.data_ptr<T>();
    const T* rp = r.data_ptr<T>();
    const T* tp = t.data_ptr<T>();
    T* op = out.data_ptr<T>();
    for (int64_t b = 0; b < B; ++b) {
      const int64_t best = argmax_like_aten(cp + b * A, A);
      const volatile T keep = T(1) - tp[b];  // 1.0 - terminated
      const volatile T scale = g * keep;     // gamma * (...)
      const T* row = zp + (b * A + best) * M;
      for (int64_t j = 0; j < M; ++j) {
        const volatile T bootstrap = scale * row[j];  // (...) * z, rounded before the add
        op[b * M + j] = rp[b] + bootstrap;             // rewards.unsqueeze(1) + (...)
      }
    }
  });
  return out;
}

Tensor soft_value_target(const Tensor& min_q, const Tensor& log_prob, double alpha) {
  TORCH_CHECK(min_q.dim() == 1 && log_prob.sizes() == min_q.sizes(), "soft_value_target: min_q and log_prob must be [B], got ",
              min_q.sizes(), " and ", log_prob.sizes());
  return min_q - alpha * log_prob;  // Algorithm 4 line 10
}

Tensor value_bootstrap_target(const Tensor& rewards, const Tensor& terminated, double gamma, const Tensor& next_value) {
  TORCH_CHECK(rewards.dim() == 1 && terminated.sizes() == rewards.sizes() && next_value.sizes() == rewards.sizes(),
              "value_bootstrap_target: rewards, terminated and next_value must be [B], got ", rewards.sizes(), ", ",
              terminated.sizes(), " and ", next_value.sizes());
  const Tensor notdone = (1.0 - terminated).unsqueeze(1);
  return rewards.unsqueeze(1) + gamma * notdone * next_value.unsqueeze(1);
}

Tensor soft_bellman_target(const Tensor& rewards, const Tensor& terminated, double gamma, const Tensor& next_samples,
                           const Tensor& next_log_prob, double alpha) {
  TORCH_CHECK(rewards.dim() == 1 && terminated.sizes() == rewards.sizes() && next_log_prob.sizes() == rewards.sizes(),
              "soft_bellman_target: rewards, terminated and next_log_prob must be [B], got ", rewards.sizes(), ", ",
              terminated.sizes(), " and ", next_log_prob.sizes());
  TORCH_CHECK(next_samples.dim() == 2 && next_samples.size(0) == rewards.size(0),
              "soft_bellman_target: next_samples must be [B, M] with B = ", rewards.size(0), ", got ", next_samples.sizes());
  const Tensor notdone = (1.0 - terminated).unsqueeze(1);
  return rewards.unsqueeze(1) + gamma * notdone * (next_samples - alpha * next_log_prob.unsqueeze(1));
}

}  // namespace splinerl::agents
