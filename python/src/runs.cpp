// A trained run for Python: train::load_run (the code behind `splinerl eval`, `quantiles`
// and `values`) gives the run's resolved config and its saved policy; this binds the agent's
// act, quantile_function and values. splinerl/runs.py adds the logs as NumPy arrays.
#include <torch/extension.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bindings.h"
#include "splinerl/agents/agent.h"
#include "splinerl/config/config.h"
#include "splinerl/train/trainer.h"

namespace py = pybind11;

namespace splinerl::python {
namespace {

using train::LoadedRun;

void check_obs(const LoadedRun& r, const torch::Tensor& obs) {
  if (obs.dim() != 2 || obs.size(1) != r.agent->obs_dim()) {
    throw py::value_error("obs must have shape [batch, " + std::to_string(r.agent->obs_dim()) +
                          "] (the run's env " + r.config.run.env + " has " +
                          std::to_string(r.agent->obs_dim()) + "-value observations), got " +
                          c10::str(obs.sizes()));
  }
}

// A Python-side tensor as the agents take it: float64 on the CPU, detached.
torch::Tensor as_input(const torch::Tensor& t) {
  return t.defined() ? t.detach().to(torch::kFloat64).contiguous() : t;
}

}  // namespace

void bind_runs(py::module_& m) {
  py::class_<LoadedRun>(m, "LoadedRun", "A run directory's config and saved policy (splinerl.load_run)")
      .def_property_readonly("config_toml", [](const LoadedRun& r) { return config::to_toml(r.config); })
      .def_property_readonly("episode", [](const LoadedRun& r) { return r.episode; })
      .def_property_readonly("env_name", [](const LoadedRun& r) { return r.config.run.env; })
      .def_property_readonly("env_options", [](const LoadedRun& r) { return r.config.env; })
      .def_property_readonly("agent_name", [](const LoadedRun& r) { return r.agent->name(); })
      .def_property_readonly("obs_dim", [](const LoadedRun& r) { return r.agent->obs_dim(); })
      .def_property_readonly("discrete", [](const LoadedRun& r) { return r.agent->action_space().discrete(); })
      .def_property_readonly("num_actions", [](const LoadedRun& r) { return r.agent->action_space().n; })
      .def_property_readonly("discount", [](const LoadedRun& r) { return config::discount(r.config); })
      .def(
          "act",
          [](LoadedRun& r, const std::vector<double>& obs, bool explore) {
            if (static_cast<int64_t>(obs.size()) != r.agent->obs_dim()) {
              throw py::value_error("obs must have " + std::to_string(r.agent->obs_dim()) +
                                    " values (the run's env " + r.config.run.env + "), got " +
                                    std::to_string(obs.size()));
            }
            torch::NoGradGuard no_grad;
            return r.agent->act(obs, explore ? agents::ActMode::Explore : agents::ActMode::Evaluate);
          },
          py::arg("obs"), py::arg("explore") = false)
      .def(
          "quantile_function",
          [](LoadedRun& r, const torch::Tensor& obs, const std::optional<torch::Tensor>& actions,
             const torch::Tensor& taus) {
            check_obs(r, obs);
            torch::NoGradGuard no_grad;
            return r.agent->quantile_function(as_input(obs), actions ? as_input(*actions) : torch::Tensor(),
                                              as_input(taus));
          },
          py::arg("obs"), py::arg("actions"), py::arg("taus"))
      .def(
          "values",
          [](LoadedRun& r, const torch::Tensor& obs, const std::optional<torch::Tensor>& actions) {
            check_obs(r, obs);
            torch::NoGradGuard no_grad;
            return r.agent->values(as_input(obs), actions ? as_input(*actions) : torch::Tensor());
          },
          py::arg("obs"), py::arg("actions"));

  m.def(
      "load_run",
      [](const std::string& dir, const std::string& checkpoint, const std::string& risk) {
        return train::load_run(dir, checkpoint, risk);
      },
      py::arg("dir"), py::arg("checkpoint") = "latest", py::arg("risk") = "");
}

}  // namespace splinerl::python
