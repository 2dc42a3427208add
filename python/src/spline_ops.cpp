// The fused spline kernel (distributions/spline.h) as PyTorch operations. The tensors are
// the caller's own (torch's pybind11 casters wrap the same at::Tensor, no copy), and the
// outputs carry our autograd node (SplineFunctionBackward), so torch.autograd calls our
// analytic backward kernel. splinerl/_spline.py gives these the public names
// (spline_quantiles, spline_mean, spline_cvar, spline_evaluate).
#include <torch/extension.h>

#include <optional>
#include <string>

#include "bindings.h"
#include "splinerl/distributions/spline.h"

namespace py = pybind11;

namespace splinerl::python {
namespace {

namespace dist = splinerl::distributions;

dist::SplineOptions make_options(double min_bin_width, double min_bin_height, double min_derivative,
                                 double boundary_derivative, int quadrature_order,
                                 const std::string& scale_map, const std::string& derivative_scale) {
  dist::SplineOptions o;
  o.min_bin_width = min_bin_width;
  o.min_bin_height = min_bin_height;
  o.min_derivative = min_derivative;
  o.boundary_derivative = boundary_derivative;
  o.quadrature_order = quadrature_order;
  if (scale_map == "exp") {
    o.scale_map = dist::ScaleMap::Exp;
  } else if (scale_map == "softplus") {
    o.scale_map = dist::ScaleMap::Softplus;
  } else {
    throw py::value_error("spline: scale_map must be 'exp' or 'softplus', got '" + scale_map + "'");
  }
  if (derivative_scale == "range") {
    o.derivative_scale = dist::DerivativeScale::Range;
  } else if (derivative_scale == "absolute") {
    o.derivative_scale = dist::DerivativeScale::Absolute;
  } else {
    throw py::value_error("spline: derivative_scale must be 'range' or 'absolute', got '" +
                          derivative_scale + "'");
  }
  return o;
}

dist::SplineQuery make_query(bool mean, std::optional<double> cvar_alpha, bool slopes, bool knots) {
  dist::SplineQuery q;
  q.mean = mean;
  q.cvar_alpha = cvar_alpha;
  q.slopes = slopes;
  q.knots = knots;
  return q;
}

// (quantiles, slopes, mean, cvar, x, y, d); an output not asked for is None.
py::tuple to_tuple(dist::SplineQuantiles&& r) {
  auto wrap = [](torch::Tensor& t) -> py::object {
    if (!t.defined()) return py::none();
    return py::cast(std::move(t));
  };
  return py::make_tuple(wrap(r.quantiles), wrap(r.slopes), wrap(r.mean), wrap(r.cvar), wrap(r.x),
                        wrap(r.y), wrap(r.d));
}

// Our checks raise c10::Error for a bad argument ("spline: tau must lie in [0, 1], ...");
// in Python that is a ValueError with the same message (without LibTorch's backtrace).
template <typename F>
dist::SplineQuantiles checked(F&& f) {
  try {
    py::gil_scoped_release no_gil;
    return f();
  } catch (const c10::Error& e) {
    throw py::value_error(e.what_without_backtrace());
  }
}

}  // namespace

void bind_spline(py::module_& m) {
  m.def(
      "spline_default_options",
      [] {
        const dist::SplineOptions o;
        py::dict d;
        d["min_bin_width"] = o.min_bin_width;
        d["min_bin_height"] = o.min_bin_height;
        d["min_derivative"] = o.min_derivative;
        d["boundary_derivative"] = o.boundary_derivative;
        d["quadrature_order"] = o.quadrature_order;
        d["scale_map"] = o.scale_map == dist::ScaleMap::Exp ? "exp" : "softplus";
        d["derivative_scale"] = o.derivative_scale == dist::DerivativeScale::Range ? "range" : "absolute";
        return d;
      },
      "distributions::SplineOptions's defaults");
  m.def(
      "spline_forward",
      [](const torch::Tensor& params, const torch::Tensor& tau, bool mean,
         std::optional<double> cvar_alpha, bool slopes, bool knots, double min_bin_width,
         double min_bin_height, double min_derivative, double boundary_derivative,
         int quadrature_order, const std::string& scale_map, const std::string& derivative_scale) {
        const auto options = make_options(min_bin_width, min_bin_height, min_derivative,
                                          boundary_derivative, quadrature_order, scale_map,
                                          derivative_scale);
        const auto query = make_query(mean, cvar_alpha, slopes, knots);
        return to_tuple(
            checked([&] { return dist::spline_quantiles_packed(params, tau, options, query); }));
      },
      py::arg("params"), py::arg("tau"), py::kw_only(), py::arg("mean"), py::arg("cvar_alpha"),
      py::arg("slopes"), py::arg("knots"), py::arg("min_bin_width"), py::arg("min_bin_height"),
      py::arg("min_derivative"), py::arg("boundary_derivative"), py::arg("quadrature_order"),
      py::arg("scale_map"), py::arg("derivative_scale"),
      "distributions::spline_quantiles_packed; returns (quantiles, slopes, mean, cvar, x, y, d)");
  m.def(
      "spline_forward_unpacked",
      [](const torch::Tensor& width_logits, const torch::Tensor& height_logits,
         const torch::Tensor& derivative_logits, const torch::Tensor& log_scale,
         const torch::Tensor& shift, const torch::Tensor& tau, bool mean,
         std::optional<double> cvar_alpha, bool slopes, bool knots, double min_bin_width,
         double min_bin_height, double min_derivative, double boundary_derivative,
         int quadrature_order, const std::string& scale_map, const std::string& derivative_scale) {
        const auto options = make_options(min_bin_width, min_bin_height, min_derivative,
                                          boundary_derivative, quadrature_order, scale_map,
                                          derivative_scale);
        const auto query = make_query(mean, cvar_alpha, slopes, knots);
        return to_tuple(checked([&] {
          return dist::spline_quantiles(width_logits, height_logits, derivative_logits, log_scale,
                                        shift, tau, options, query);
        }));
      },
      py::arg("width_logits"), py::arg("height_logits"), py::arg("derivative_logits"),
      py::arg("log_scale"), py::arg("shift"), py::arg("tau"), py::kw_only(), py::arg("mean"),
      py::arg("cvar_alpha"), py::arg("slopes"), py::arg("knots"), py::arg("min_bin_width"),
      py::arg("min_bin_height"), py::arg("min_derivative"), py::arg("boundary_derivative"),
      py::arg("quadrature_order"), py::arg("scale_map"), py::arg("derivative_scale"),
      "distributions::spline_quantiles (six tensors); returns (quantiles, slopes, mean, cvar, x, "
      "y, d)");
}

}  // namespace splinerl::python
