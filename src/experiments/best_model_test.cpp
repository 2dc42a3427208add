// The paper's test of a sweep's best models: see include/splinerl/experiments/best_model_test.h.
#include "splinerl/experiments/best_model_test.h"

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <fcntl.h>

#include <chrono>
#include <cstring>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>

#include "splinerl/common/files.h"
#include "splinerl/config/config.h"
#include "splinerl/experiments/sweep.h"

extern char** environ;

namespace splinerl::experiments {
namespace {

namespace fs = std::filesystem;

nlohmann::json json_or_null(const fs::path& file) {
  if (!fs::exists(file)) return nullptr;
  try {
    return nlohmann::json::parse(read_text_file(file));
  } catch (const std::exception&) {
    return nullptr;
  }
}

pid_t start(const std::string& binary, const std::vector<std::string>& args, const fs::path& log) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(binary.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, binary.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("cannot start " + binary + ": " + std::strerror(rc));
  return pid;
}

}  // namespace

std::optional<double> test_score(const fs::path& run_dir, const std::string& agent, const BestModelTestOptions& p) {
  const nlohmann::json t = json_or_null(run_dir / "test.json"), s = json_or_null(run_dir / "summary.json");
  if (!t.is_object() || !s.is_object() || !t.contains("mean_return")) return std::nullopt;
  if (t.value("checkpoint", std::string()) != "best") return std::nullopt;
  if (t.value("checkpoint_episode", int64_t{-1}) != s.value("best_eval_episode", int64_t{-2})) return std::nullopt;
  if (agent == "ddpg" && t.value("steps_asked", int64_t{0}) != p.ddpg_steps) return std::nullopt;
  if (agent == "sac" && (t.value("steps_asked", int64_t{-1}) != 0 || t.value("episodes", int64_t{0}) != p.sac_episodes)) {
    return std::nullopt;
  }
  if (agent != "ddpg" && agent != "sac") return std::nullopt;
  return t.at("mean_return").get<double>();
}

BestModelTestOutcome test_best_models(const BestModelTestOptions& o) {
  if (o.jobs < 1) throw std::runtime_error("sweep --test: --jobs must be >= 1");
  if (o.ddpg_steps < 1 || o.sac_episodes < 1) throw std::runtime_error("sweep --test: the test budgets must be >= 1");
  const SweepFile sweep = read_sweep_index(o.dir);
  const auto say = [&](const std::string& m) {
    if (!o.quiet) std::cout << "[test] " << m << std::endl;
  };
  BestModelTestOutcome out;
  struct Todo {
    std::string name;
    fs::path dir;
    std::vector<std::string> args;
  };
  std::vector<Todo> todo;
  for (const auto& r : sweep.runs) {
    const fs::path rd = o.dir / "runs" / r.name;
    if (!fs::exists(rd / "config.toml")) {
      continue;  // never started: waiting only if it is a DDPG or SAC run, which the index does not say
    }
    const std::string agent = config::load_config((rd / "config.toml").string()).run.agent;
    if (agent != "ddpg" && agent != "sac") continue;
    const RunStatus st = run_status(r, o.dir / "runs");
    if ((st.state != RunState::finished && st.state != RunState::diverged) ||
        !fs::exists(rd / "checkpoints" / "best.pt")) {
      ++out.waiting;
      continue;
    }
    if (test_score(rd, agent, o)) {
      ++out.current;
      continue;
    }
    std::vector<std::string> args = {"--threads", "1", "eval", "--run", rd.string(), "--checkpoint", "best",
                                     "--json", (rd / "test.json").string()};
    if (agent == "ddpg") {
      args.insert(args.end(), {"--steps", std::to_string(o.ddpg_steps)});
    } else {
      args.insert(args.end(), {"--episodes", std::to_string(o.sac_episodes)});
    }
    todo.push_back({r.name, rd, args});
  }
  say(std::to_string(out.current) + " test(s) current, " + std::to_string(todo.size()) + " to run, " +
      std::to_string(out.waiting) + " run(s) not ready; " + std::to_string(o.jobs) + " at a time");
  std::map<pid_t, const Todo*> active;
  size_t next = 0;
  bool signalled = false;
  const auto t0 = std::chrono::steady_clock::now();
  while (true) {
    const bool stop = o.stop && o.stop->load() != 0;
    if (stop && !signalled) {
      for (const auto& [pid, t] : active) ::kill(pid, SIGTERM);
      signalled = true;
      out.stopped = true;
    }
    while (!stop && active.size() < static_cast<size_t>(o.jobs) && next < todo.size()) {
      const Todo& t = todo[next++];
      fs::remove(t.dir / "test.json");  // a stale result must not survive a failed retest
      active.emplace(start(o.binary, t.args, t.dir.string() + ".test.log"), &t);
    }
    if (active.empty()) break;
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, WNOHANG);
    if (pid <= 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      continue;
    }
    const auto it = active.find(pid);
    if (it == active.end()) continue;
    const Todo& t = *it->second;
    active.erase(it);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::exists(t.dir / "test.json")) {
      ++out.tested;
      say("tested " + t.name + " (" + std::to_string(out.tested) + " of " + std::to_string(todo.size()) + ", " +
          std::to_string(static_cast<int64_t>(secs)) + " s)");
    } else if (!out.stopped) {
      out.failed.push_back(t.name + " (" +
                           (WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                              : "signal " + std::to_string(WTERMSIG(status))) +
                           "; log: " + t.dir.string() + ".test.log)");
    }
  }
  return out;
}

}  // namespace splinerl::experiments
