#include "splinerl/nets/grouped.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <cstring>
#include <functional>

extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
                       const float* alpha, const float* a, const int* lda, const float* b, const int* ldb,
                       const float* beta, float* c, const int* ldc);

namespace splinerl::nets {

using torch::Tensor;

namespace {

// Column-major C (m x n) = op(A) op(B) + beta C, as ATen's cpublas::gemm passes it to BLAS.
void gemm(char ta, char tb, int64_t m, int64_t n, int64_t k, const float* a, int64_t lda, const float* b,
          int64_t ldb, float beta, float* c, int64_t ldc) {
  const int M = static_cast<int>(m), N = static_cast<int>(n), K = static_cast<int>(k);
  const int LDA = static_cast<int>(lda), LDB = static_cast<int>(ldb), LDC = static_cast<int>(ldc);
  const float one = 1.0f;
  sgemm_(&ta, &tb, &M, &N, &K, &one, a, &LDA, b, &LDB, &beta, c, &LDC);
}

// The row-major products one network's Linear makes, on `rows` rows, with the operands and
// leading dimensions ATen 1.13's addmm_impl_cpu_ derives for them (checked bit for bit in
// tests/core/test_population.cpp):
//   y [rows, out] = bias + x [rows, in] W^T     at::addmm(b, x, W.t())
//   dW [out, in] += g^T x                       g.t().mm(x), accumulated
//   dx [rows, in] = g W                         g.mm(W)
void linear_forward(const float* x, const float* w, const float* bias, float* y, int64_t rows, int64_t in,
                    int64_t out) {
  for (int64_t r = 0; r < rows; ++r) std::memcpy(y + r * out, bias, sizeof(float) * out);
  gemm('T', 'N', out, rows, in, w, in, x, in, 1.0f, y, out);
}
void weight_gradient(const float* g, const float* x, float* dw, int64_t rows, int64_t in, int64_t out) {
  gemm('N', 'T', in, out, rows, x, in, g, out, 1.0f, dw, in);
}
void input_gradient(const float* g, const float* w, float* dx, int64_t rows, int64_t in, int64_t out) {
  gemm('N', 'N', in, rows, out, w, in, g, out, 0.0f, dx, in);
}

// Element loops with their bounds in locals, so that they vectorize.
void relu_in_place(float* __restrict y, int64_t n) {
  for (int64_t i = 0; i < n; ++i) y[i] = y[i] < 0.0f ? 0.0f : y[i];  // relu_ (clamp_min 0): NaN stays
}
void relu_mask(float* __restrict g, const float* __restrict y, int64_t n) {
  for (int64_t i = 0; i < n; ++i) g[i] = y[i] <= 0.0f ? 0.0f : g[i];  // threshold_backward(g, y, 0)
}
// leaky_relu(y, s) and leaky_relu_backward(g, x, s) as ATen computes them: y * (y > 0 ? 1 : s)
// and g * (x > 0 ? 1 : s). The backward tests the layer's output, whose sign is its input's.
void leaky_in_place(float* __restrict y, int64_t n, float slope) {
  for (int64_t i = 0; i < n; ++i) y[i] = y[i] > 0.0f ? y[i] : y[i] * slope;
}
void leaky_mask(float* __restrict g, const float* __restrict y, int64_t n, float slope) {
  for (int64_t i = 0; i < n; ++i) g[i] = y[i] > 0.0f ? g[i] : g[i] * slope;
}
void activate(Activation a, float* y, int64_t n) {
  if (a == Activation::Relu) {
    relu_in_place(y, n);
  } else {
    leaky_in_place(y, n, static_cast<float>(kLeakySlope));
  }
}
void activation_backward(Activation a, float* g, const float* y, int64_t n) {
  if (a == Activation::Relu) {
    relu_mask(g, y, n);
  } else {
    leaky_mask(g, y, n, static_cast<float>(kLeakySlope));
  }
}
void add_in_place(float* __restrict a, const float* __restrict b, int64_t n) {
  for (int64_t i = 0; i < n; ++i) a[i] += b[i];
}

float* grad_data(const Tensor& p) {
  const Tensor& g = p.grad();
  TORCH_CHECK(g.defined() && g.is_contiguous() && g.scalar_type() == torch::kFloat32,
              "grouped_forward: a parameter's .grad() must be a defined, contiguous float32 tensor");
  return g.data_ptr<float>();
}

// The bias gradients of all members at once: g [S R, out] summed over each member's rows
// (g.view({S, R, out}).sum(1) has the bits of each member's g.sum(0)), added to each
// member's bias .grad().
void add_bias_gradients(const Tensor& g, int64_t S, const std::vector<const torch::nn::Linear*>& layers) {
  const int64_t out = g.size(1);
  const Tensor sums = g.view({S, g.size(0) / S, out}).sum(1).contiguous();
  const float* sp = sums.data_ptr<float>();
  for (int64_t s = 0; s < S; ++s) {
    float* d = grad_data((*layers[s])->bias);
    for (int64_t j = 0; j < out; ++j) d[j] += sp[s * out + j];
  }
}

struct GroupedBackward : public torch::autograd::Node {
  std::vector<GroupedMember> members;
  std::vector<Tensor> activations;  // activations[l]: the input of hidden layer l (0: x), then the last hidden output
  std::string name() const override { return "GroupedBackward"; }
  void release_variables() override {
    members.clear();
    activations.clear();
  }
  torch::autograd::variable_list apply(torch::autograd::variable_list&& grads) override {
    TORCH_CHECK(!members.empty(), "grouped_forward: backward through the graph a second time");
    const int64_t S = static_cast<int64_t>(members.size());
    const size_t L = members[0].hidden.size();
    const Tensor& top = activations[L];  // [S R, F]
    const int64_t rows = top.size(0) / S, F = top.size(1);
    // The gradient of the last hidden output: the output layers' g_j W_j, added in their
    // order (two terms: the sum is the same in either order).
    Tensor g;
    for (size_t j = 0; j < grads.size(); ++j) {
      if (!grads[j].defined()) continue;
      const Tensor gj = grads[j].contiguous();
      const int64_t out = gj.size(1);
      std::vector<const torch::nn::Linear*> layers;
      for (const auto& m : members) layers.push_back(&m.outputs[j]);
      add_bias_gradients(gj, S, layers);
      Tensor part = torch::empty({S * rows, F}, top.options());
      for (int64_t s = 0; s < S; ++s) {
        const torch::nn::Linear& lin = members[s].outputs[j];
        const float* gs = gj.data_ptr<float>() + s * rows * out;
        weight_gradient(gs, top.data_ptr<float>() + s * rows * F, grad_data(lin->weight), rows, F, out);
        input_gradient(gs, lin->weight.data_ptr<float>(), part.data_ptr<float>() + s * rows * F, rows, F, out);
      }
      if (!g.defined()) {
        g = part;
      } else {
        add_in_place(g.data_ptr<float>(), part.data_ptr<float>(), g.numel());
      }
    }
    if (!g.defined()) return {};
    for (size_t l = L; l-- > 0;) {
      const Tensor& y = activations[l + 1];
      const Tensor& x = activations[l];
      const int64_t out = y.size(1), in = x.size(1);
      // threshold_backward(g, y, 0): the gradient where the layer's output is > 0.
      activation_backward(members[0].activation, g.data_ptr<float>(), y.data_ptr<float>(), g.numel());
      std::vector<const torch::nn::Linear*> layers;
      for (const auto& m : members) layers.push_back(&m.hidden[l]);
      add_bias_gradients(g, S, layers);
      Tensor below = l > 0 ? torch::empty({S * rows, in}, g.options()) : Tensor();
      for (int64_t s = 0; s < S; ++s) {
        const torch::nn::Linear& lin = members[s].hidden[l];
        const float* gs = g.data_ptr<float>() + s * rows * out;
        weight_gradient(gs, x.data_ptr<float>() + s * rows * in, grad_data(lin->weight), rows, in, out);
        if (l > 0) input_gradient(gs, lin->weight.data_ptr<float>(), below.data_ptr<float>() + s * rows * in, rows, in, out);
      }
      g = below;
    }
    return {};
  }
};

}  // namespace

std::vector<Tensor> grouped_forward(const Tensor& x, const std::vector<GroupedMember>& members, bool grad) {
  TORCH_CHECK(!members.empty(), "grouped_forward: no members");
  TORCH_CHECK(x.dim() == 2 && x.scalar_type() == torch::kFloat32 && x.device().is_cpu() && x.is_contiguous(),
              "grouped_forward: the input must be a contiguous 2-D float32 CPU tensor, got ", x.sizes());
  const int64_t S = static_cast<int64_t>(members.size());
  TORCH_CHECK(x.size(0) % S == 0, "grouped_forward: ", x.size(0), " rows do not split into ", S, " members");
  const int64_t rows = x.size(0) / S;
  const auto& first = members[0];
  for (const auto& m : members) {
    TORCH_CHECK(m.hidden.size() == first.hidden.size() && m.outputs.size() == first.outputs.size() &&
                    m.activation == first.activation,
                "grouped_forward: the members' networks differ in their layers or activation");
    TORCH_CHECK(grouped_activation(m.activation), "grouped_forward: only relu and leaky_relu extractors");
    for (size_t l = 0; l < m.hidden.size(); ++l) {
      TORCH_CHECK(m.hidden[l]->weight.sizes() == first.hidden[l]->weight.sizes() && m.hidden[l]->bias.defined(),
                  "grouped_forward: the members' hidden layer ", l, " differ in shape (or lack a bias)");
    }
    for (size_t j = 0; j < m.outputs.size(); ++j) {
      TORCH_CHECK(m.outputs[j]->weight.sizes() == first.outputs[j]->weight.sizes() && m.outputs[j]->bias.defined(),
                  "grouped_forward: the members' output layer ", j, " differ in shape (or lack a bias)");
    }
  }
  // One layer of every member: member s's rows of h through member s's layer_of(s).
  const auto grouped_linear = [&](const Tensor& h, const char* what, size_t index,
                                  const std::function<const torch::nn::Linear&(int64_t)>& layer_of) {
    const int64_t in = h.size(1), out = layer_of(0)->weight.size(0);
    TORCH_CHECK(layer_of(0)->weight.size(1) == in, "grouped_forward: ", what, " ", index, " takes ",
                layer_of(0)->weight.size(1), " inputs, got ", in);
    Tensor y = torch::empty({S * rows, out}, x.options());
    for (int64_t s = 0; s < S; ++s) {
      const torch::nn::Linear& lin = layer_of(s);
      linear_forward(h.data_ptr<float>() + s * rows * in, lin->weight.data_ptr<float>(), lin->bias.data_ptr<float>(),
                     y.data_ptr<float>() + s * rows * out, rows, in, out);
    }
    return y;
  };
  std::vector<Tensor> activations{x.detach()};
  Tensor h = x.detach();
  for (size_t l = 0; l < first.hidden.size(); ++l) {
    Tensor y = grouped_linear(h, "layer", l, [&](int64_t s) -> const torch::nn::Linear& { return members[s].hidden[l]; });
    activate(first.activation, y.data_ptr<float>(), y.numel());
    activations.push_back(y);
    h = y;
  }
  std::vector<Tensor> outs;
  for (size_t j = 0; j < first.outputs.size(); ++j) {
    Tensor y =
        grouped_linear(h, "output layer", j, [&](int64_t s) -> const torch::nn::Linear& { return members[s].outputs[j]; });
    outs.push_back(y);
  }
  if (!(grad && torch::autograd::GradMode::is_enabled())) return outs;
  auto node = std::shared_ptr<GroupedBackward>(new GroupedBackward(), torch::autograd::deleteNode);
  node->members = members;
  node->activations = std::move(activations);
  for (auto& y : outs) torch::autograd::set_history(y, node);
  return outs;
}

}  // namespace splinerl::nets
