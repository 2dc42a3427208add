// `splinerl spline-eval`: one spline quantile function (or a batch) given as JSON on stdin,
// evaluated in float64, printed as JSON; the input and output are described in
// spline_eval_json.cpp.
#include <iostream>
#include <memory>

#include "command.h"
#include "spline_eval_json.h"

namespace splinerl::cli {
namespace {

const RegisterCommand kSplineEval{Command{
    "spline-eval",
    "Evaluate a spline quantile function given as JSON on stdin (float64); print JSON",
    [](CLI::App& sub) -> std::function<int()> {
      auto indent = std::make_shared<int>(-1);
      sub.add_option("--indent", *indent, "Pretty-print the output with this indent (-1: one line)")
          ->check(CLI::Range(-1, 16))
          ->capture_default_str();
      sub.footer(
          "Input fields: width_logits [..., K], height_logits [..., K], derivative_logits "
          "[..., K-1], log_scale and shift (numbers or arrays of the batch shape), tau [N] or "
          "[..., N]; optional cvar_alpha, min_bin_width, min_bin_height, min_derivative, "
          "boundary_derivative, quadrature_order.\n"
          "Example: echo '{\"width_logits\":[0,0],\"height_logits\":[0,1],"
          "\"derivative_logits\":[0],\"log_scale\":0,\"shift\":0,\"tau\":[0,0.5,1]}' | "
          "splinerl spline-eval");
      return [indent] { return spline_eval(std::cin, std::cout, std::cerr, *indent); };
    }}};

}  // namespace
}  // namespace splinerl::cli
