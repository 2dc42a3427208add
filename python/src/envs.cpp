// The task registry (envs/env.h) for Python: splinerl._C.Env is one task, stepped with
// NumPy arrays of doubles, exactly as the C++ loop steps it (the observations are the same
// doubles). splinerl/envs.py wraps it with Gymnasium's conventions. No torch here.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <time.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "bindings.h"
#include "splinerl/envs/env.h"

namespace py = pybind11;

namespace splinerl::python {
namespace {

using envs::Env;

// A task and what every step needs to know of it (asked of the env once).
struct Task {
  std::unique_ptr<Env> env;
  bool discrete = true;
};

py::array_t<double> to_array(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

py::dict space_dict(const envs::ActionSpace& s) {
  py::dict d;
  d["kind"] = s.discrete() ? "discrete" : "box";
  d["n"] = s.n;
  d["low"] = to_array(s.low);
  d["high"] = to_array(s.high);
  return d;
}

// An action as the env takes it: a Python int (or a 0-d or 1-element integer-valued
// array) for a discrete task, a sequence of numbers for a box. The env itself checks
// sizes, ranges and finiteness and names what is wrong.
envs::Action to_action(const Env& env, bool discrete, const py::handle& a) {
  if (discrete && (py::isinstance<py::int_>(a) || py::isinstance<py::float_>(a))) {
    return {a.cast<double>()};
  }
  if (py::isinstance<py::str>(a) || py::isinstance<py::bytes>(a)) {
    throw py::type_error(env.name() + ": action must be a number or an array of numbers, got a string");
  }
  py::array_t<double, py::array::c_style | py::array::forcecast> arr;
  try {
    arr = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  } catch (const py::error_already_set&) {
    arr = {};
  }
  if (!arr) {
    throw py::type_error(env.name() + ": action must be a number or an array of numbers, got " +
                         std::string(py::str(py::type::of(a).attr("__name__"))));
  }
  return envs::Action(arr.data(), arr.data() + arr.size());
}

double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

void bind_envs(py::module_& m) {
  // EnvError is both a ValueError (a bad action or option) and a RuntimeError (step()
  // before reset(), a simulator failure), so that either `except` catches it.
  static PyObject* env_error = [] {
    py::tuple bases = py::make_tuple(py::handle(PyExc_ValueError), py::handle(PyExc_RuntimeError));
    return PyErr_NewException("splinerl.EnvError", bases.ptr(), nullptr);
  }();
  m.add_object("EnvError", py::handle(env_error));
  py::register_local_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const envs::EnvError& e) {
      PyErr_SetString(env_error, e.what());
    }
  });

  py::class_<Task>(m, "Env", "One task of the registry (use splinerl.make_env)")
      .def_property_readonly("name", [](const Task& t) { return t.env->name(); })
      .def_property_readonly("observation_size", [](const Task& t) { return t.env->observation_size(); })
      .def_property_readonly("action_space", [](const Task& t) { return space_dict(t.env->action_space()); })
      .def_property_readonly("reward_range",
                             [](const Task& t) -> py::object {
                               const auto r = t.env->reward_range();
                               if (!r) return py::none();
                               return py::make_tuple(r->first, r->second);
                             })
      .def("seed", [](Task& t, std::uint64_t seed) { t.env->seed(seed); }, py::arg("seed"))
      .def("reset", [](Task& t) { return to_array(t.env->reset()); })
      .def(
          "step",
          [](Task& t, const py::handle& action) {
            const envs::Action a = to_action(*t.env, t.discrete, action);
            const envs::StepResult r = t.env->step(a);
            return py::make_tuple(to_array(r.observation), r.reward, r.terminated, r.truncated);
          },
          py::arg("action"), "Returns (observation, reward, terminated, truncated)")
      .def("save_state", [](const Task& t) { return py::bytes(t.env->save_state()); })
      .def("load_state", [](Task& t, const py::bytes& s) { t.env->load_state(std::string(s)); });

  m.def(
      "make_env",
      [](const std::string& name, const envs::EnvOptions& options) {
        Task t;
        t.env = envs::make_env(name, options);
        t.discrete = t.env->action_space().discrete();
        return t;
      },
      py::arg("name"), py::arg("options") = envs::EnvOptions{});
  // The C++ side of bench/python/bench_envs.py: the same steps as a Python loop makes
  // (the given actions in turn, a reset after every ended episode), timed in C++.
  m.def(
      "_time_steps",
      [](Task& t, const std::vector<std::vector<double>>& actions, std::uint64_t seed) {
        t.env->seed(seed);
        t.env->reset();
        const double start = thread_cpu_seconds();
        for (const auto& a : actions) {
          if (t.env->step(a).done()) t.env->reset();
        }
        return thread_cpu_seconds() - start;
      },
      py::arg("env"), py::arg("actions"), py::arg("seed"),
      "CPU seconds (this thread's) the C++ loop takes for these actions (benchmark baseline)");
  m.def("list_envs", [] {
    py::list out;
    for (const auto& info : envs::list_envs()) {
      py::dict d;
      d["name"] = info.name;
      d["observation_size"] = info.observation_size;
      d["action_space"] = space_dict(info.action_space);
      d["summary"] = info.summary;
      d["default_options"] = info.default_options;
      out.append(d);
    }
    return out;
  });
}

}  // namespace splinerl::python
