// Monotonic rational-quadratic spline quantile functions (paper Section 3.1-3.2).
//
// A quantile function F^{-1}: [0, 1] -> R is parameterized, for every element of a batch
// of any shape [...], by unconstrained logits:
//   width_logits      [..., K]    -> bin widths    w = m_w + (1 - K m_w) softmax(.)  (Eq. 12)
//   height_logits     [..., K]    -> bin heights   h = m_h + (1 - K m_h) softmax(.)
//   derivative_logits [..., K-1]  -> inner-knot derivatives d_k = m_d + softplus(.)
//   log_scale (alpha) [...]       -> total height exp(alpha)                         (Eq. 13)
//                                    (or softplus(alpha): SplineOptions::scale_map)
//   shift (beta)      [...]       -> q_0 = beta
// Knots: tau_0 = 0, tau_k = sum_{i<=k} w_i, tau_K = 1 exactly; q_k = exp(alpha) *
// sum_{i<=k} h_i + beta, q_0 = beta, q_K = exp(alpha) + beta exactly. Inside bin k the
// quantile function is Gregory & Delbourgo's rational quadratic (Eq. 11).
//
// Derivatives are parameterized in the normalized unit square, as in neural spline flows:
// the spline is built on [0,1]x[0,1] from (w, h, d) and then mapped affinely,
// q(tau) = exp(alpha) f(tau) + beta, so the knot derivatives reported in `d` (and the
// slopes) are exp(alpha) times the normalized ones. This keeps the shape of the
// function independent of its scale.
//
// The endpoint derivatives d_0 = d_K are fixed (Section 3.1: "a small fixed positive
// value"); see SplineOptions::boundary_derivative.
//
// Evaluation is fused: one forward kernel and one analytic backward kernel over the whole
// batch (parallel over rows with at::parallel_for), attached to the autograd graph as one
// node with one gradient per input, so the cost is a few tensor allocations rather than
// dozens of small ops. Float32 and float64 are supported; the arithmetic is carried out in
// double inside the kernel. A network head should use spline_quantiles_packed (one input
// tensor, e.g. a linear layer's output, and only the outputs it asks for).
#pragma once

#include <torch/torch.h>

#include <optional>

namespace splinerl::distributions {

// How alpha becomes the total height (the range q(1) - q(0)).
enum class ScaleMap {
  Exp,       // exp(alpha), Eq. 13 (the paper's)
  Softplus,  // log(1 + exp(alpha)): linear for large alpha, so a fixed step in alpha moves
             // the range by a fixed amount rather than a fixed factor (splinerl's option;
             // docs/results/gridworld-divergence)
  Bounded,   // R / (1 + (R - 1) exp(-alpha)) = R sigmoid(alpha - log(R - 1)), R =
             // SplineOptions::max_range: 1 at alpha = 0 and close to exp(alpha) while the
             // range is small against R (the same start and the same early growth as Eq.
             // 13), but never above R, and its gain d range / d alpha = range (1 - range / R)
             // falls to 0 as the range nears R (splinerl's option; docs/results/spl-stability)
};

// What the derivative logits (and the fixed end slopes) are derivatives of.
enum class DerivativeScale {
  Range,     // the unit square's df/dtau, so that dq/dtau = range * (m_d + softplus(v)):
             // the shape is independent of the range (as in neural spline flows; splinerl's
             // default until it was found to matter, docs/results/cartpole-spl-divergence)
  Absolute,  // dq/dtau itself: d_k = m_d + softplus(v), d_0 = d_K = boundary_derivative, in
             // units of the return (the paper's Section 3.1-3.2 read literally)
};

struct SplineOptions {
  // Smallest normalized bin width; widths are m_w + (1 - K m_w) softmax. Must satisfy
  // 0 < m_w and K m_w < 1. Keeps every bin non-degenerate so Eq. 11 never divides by 0.
  double min_bin_width = 1e-3;
  // Smallest normalized bin height; 0 < m_h and K m_h < 1. Keeps the function strictly
  // increasing.
  double min_bin_height = 1e-3;
  // Added to softplus(derivative logit) for the K-1 inner knots; >= 0.
  double min_derivative = 1e-3;
  // Fixed normalized derivative d_0 = d_K at tau = 0 and tau = 1; > 0. The paper fixes
  // these to "a small fixed positive value" (Section 3.1). A small end slope lets the
  // quantile function flatten at its extremes, which is what bounded returns (CartPole's
  // at most ~100, the gridworld's at most minus the shortest path) look like; a slope of
  // 1 (the average slope) would instead extrapolate the tails linearly.
  double boundary_derivative = 1e-3;
  // The mean and CVaR integrate every whole bin in closed form (Eq. 11 is a rational
  // function whose integral is elementary: an atanh or atan term; see spline.cpp). The
  // one bin that the CVaR level cuts is integrated by Gauss-Legendre with this many
  // nodes: 32 nodes reach ~1e-7 of the scale on the steepest bins random logits give,
  // and double rounding on ordinary ones (tests/core/test_spline.cpp). 1..64.
  int quadrature_order = 32;
  // The map from alpha to the range; Exp is the paper's.
  ScaleMap scale_map = ScaleMap::Exp;
  // ScaleMap::Bounded's R, the largest range q(1) - q(0) the spline can take, in units of
  // the return; must be finite and > 1 with Bounded (unused otherwise).
  double max_range = 0.0;
  // What min_derivative, softplus(v) and boundary_derivative are derivatives of.
  DerivativeScale derivative_scale = DerivativeScale::Range;

  // Raises c10::Error naming the field when an option is out of range for K bins.
  void validate(int64_t num_bins) const;
};

// Which outputs to compute besides the quantiles. Every output costs time (the mean a
// transcendental per bin); a training pass asks for the quantiles alone.
struct SplineQuery {
  bool mean = true;                  // the exact mean (skip it in training passes)
  std::optional<double> cvar_alpha;  // lower-tail CVaR at this level in (0, 1]
  bool slopes = true;                // SplineQuantiles::slopes
  bool knots = true;                 // SplineQuantiles::x, y, d
};

struct SplineQuantiles {
  torch::Tensor quantiles;  // [..., N] F^{-1}(tau) (Eq. 11), differentiable
  torch::Tensor slopes;     // [..., N] dF^{-1}/dtau at tau; not differentiable; undefined
                            //          unless SplineQuery::slopes
  torch::Tensor mean;       // [...]    integral of F^{-1} over [0, 1] (exact), differentiable;
                            //          undefined when SplineQuery::mean is false
  torch::Tensor cvar;       // [...]    (1/a) integral over [0, a]; undefined unless asked
  torch::Tensor x;          // [..., K+1] knot fractions tau_k, differentiable
  torch::Tensor y;          // [..., K+1] knot values q_k, differentiable
  torch::Tensor d;          // [..., K+1] knot derivatives dq/dtau, differentiable
                            //          (x, y, d undefined unless SplineQuery::knots)
};

// Evaluates the spline quantile function.
//   tau: query fractions in [0, 1], broadcastable to [..., N] (e.g. [N] shared by the
//        whole batch, or [..., N]); may be empty (N = 0) when only the mean is needed.
//   query: whether to compute the mean, and the CVaR level (lower tail, a in (0, 1]).
// Every tensor must be a CPU float32 or float64 tensor of one dtype. Bad ranks, shapes,
// dtypes, K < 1, tau outside [0, 1] and NaN or infinite logits raise c10::Error naming
// the argument.
SplineQuantiles spline_quantiles(const torch::Tensor& width_logits,
                                 const torch::Tensor& height_logits,
                                 const torch::Tensor& derivative_logits,
                                 const torch::Tensor& log_scale, const torch::Tensor& shift,
                                 const torch::Tensor& tau, const SplineOptions& options = {},
                                 const SplineQuery& query = {});

// The same on packed parameters: params [..., 3K+1] holds, along its last dimension, the
// K width logits, the K height logits, the K-1 derivative logits, log_scale and shift, in
// that order (a linear layer's output viewed as [batch..., actions, 3K+1], say). One
// input, one gradient: no slicing nodes in the graph. K = (size(-1) - 1) / 3 >= 1. tau,
// options and query as above; the outputs have params' batch shape [...]. Non-finite
// entries raise c10::Error naming `params` and which logit of which row is bad.
SplineQuantiles spline_quantiles_packed(const torch::Tensor& params, const torch::Tensor& tau,
                                        const SplineOptions& options = {},
                                        const SplineQuery& query = {});

// Gauss-Legendre nodes and weights on [0, 1] (weights sum to 1), order 1..64.
void gauss_legendre_unit(int order, std::vector<double>& nodes, std::vector<double>& weights);

namespace detail {
// The forward kernel evaluates rows in groups of four where it can (no slopes, CVaR or
// knots asked for, K <= 48, at least four rows), with the bits of one row at a time;
// tests/core/test_spline.cpp holds the two together. Off: every row alone, the reference.
// Process-wide; for tests and benchmarks.
void set_spline_lanes(bool on);
}  // namespace detail

}  // namespace splinerl::distributions
