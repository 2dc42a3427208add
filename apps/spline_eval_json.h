// `splinerl spline-eval`'s reader and evaluator (spline_eval_json.cpp describes the input
// and the output).
#pragma once

#include <istream>
#include <ostream>

namespace splinerl::cli {

// Reads one JSON object from `in`, evaluates the spline it describes and writes the result
// as one JSON object to `out` (pretty-printed with `indent` spaces; -1: one line). Returns
// 0; 1 when `out` fails; 2 on bad input, after one line on `err`
// ("splinerl spline-eval: error: field 'tau': ...").
int spline_eval(std::istream& in, std::ostream& out, std::ostream& err, int indent);

}  // namespace splinerl::cli
