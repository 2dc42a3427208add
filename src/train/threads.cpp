#include <torch/torch.h>

#include "splinerl/common/runtime.h"

namespace splinerl {

void set_threads(int n) {
  torch::set_num_threads(n < 1 ? 1 : n);
}

}  // namespace splinerl
