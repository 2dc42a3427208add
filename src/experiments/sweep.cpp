// The sweep engine: see include/splinerl/experiments/sweep.h.
#include "splinerl/experiments/sweep.h"

#include "splinerl/agents/agent.h"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <toml++/toml.h>

#include "splinerl/common/files.h"
#include "splinerl/common/strings.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/env.h"

extern char** environ;

namespace splinerl::experiments {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------
// The sweep file.

// A TOML value as `--set` takes it (TOML syntax), and as a run's name shows it (strings
// without their quotes, no spaces).
std::string toml_text(const toml::node& n) {
  std::ostringstream s;
  if (const auto* v = n.as_string()) {
    s << *v;  // quoted, escaped
  } else if (const auto* a = n.as_array()) {
    s << *a;
  } else if (const auto* i = n.as_integer()) {
    s << i->get();
  } else if (const auto* f = n.as_floating_point()) {
    // The shortest decimal that reads back as the same double (0.1, not toml++'s
    // 0.10000000000000001), written as a TOML float.
    const double v = f->get();
    if (!std::isfinite(v)) {
      s << *f;
    } else {
      std::string text;
      for (int digits = 1; digits <= 17; ++digits) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.*g", digits, v);
        text = buf;
        if (std::strtod(buf, nullptr) == v) break;
      }
      if (text.find_first_of(".eE") == std::string::npos) text += ".0";
      s << text;
    }
  } else if (const auto* b = n.as_boolean()) {
    s << (b->get() ? "true" : "false");
  } else {
    throw std::runtime_error("a value that is not a string, number, boolean or array");
  }
  return s.str();
}

std::string display_text(const toml::node& n) {
  if (const auto* v = n.as_string()) return v->get();
  std::string out;
  for (char c : toml_text(n)) {
    if (c != ' ') out += c;
  }
  return out;
}

// A name part: no path separators or blanks.
std::string name_part(std::string s) {
  for (char& c : s) {
    if (c == '/' || c == ' ' || c == '\t' || c == '"' || c == '\'') c = '_';
  }
  return s;
}

// "section.key" -> value, from a table whose keys are dotted ("run.episodes" = 5) or
// nested ([set.run] episodes = 5).
void flatten(const toml::table& t, const std::string& prefix, std::vector<std::pair<std::string, const toml::node*>>& out) {
  for (const auto& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = v.as_table()) {
      flatten(*sub, key, out);
    } else {
      out.emplace_back(key, &v);
    }
  }
}

struct Block {
  std::vector<std::string> presets, tasks;
  std::vector<uint64_t> seeds;
  bool has_presets = false, has_tasks = false, has_seeds = false;
  std::vector<std::pair<std::string, std::string>> sets;  // key, TOML text
  // One axis per key: its values as (TOML text, display text).
  std::vector<std::pair<std::string, std::vector<std::pair<std::string, std::string>>>> vary;
};

class SweepReader {
 public:
  SweepReader(const fs::path& file, const fs::path& root) : file_(file), root_(root) {}

  SweepFile read() {
    toml::table t;
    if (!fs::is_regular_file(file_)) fail(fs::exists(file_) ? "not a regular file" : "no such file");
    try {
      t = toml::parse_file(file_.string());
    } catch (const toml::parse_error& e) {
      std::ostringstream s;
      s << e.description() << " (line " << e.source().begin.line << ")";
      fail(s.str());
    } catch (const std::exception& e) {
      fail(e.what());
    }
    SweepFile out;
    out.file = file_;
    static const std::set<std::string> top_keys = {"description", "presets", "tasks", "seeds",
                                                   "set",         "vary",    "group", "figure"};
    for (const auto& [k, v] : t) {
      if (!top_keys.count(std::string(k.str()))) {
        fail("unknown key '" + std::string(k.str()) +
             "' (known: description, presets, tasks, seeds, set, vary, group, figure)");
      }
    }
    if (const auto* d = t.get("description")) {
      if (!d->is_string()) fail("description must be a string");
      out.description = d->as_string()->get();
    }
    Block top;
    read_block(t, "", top, nullptr);
    std::vector<Block> blocks;
    if (const auto* g = t.get("group")) {
      const auto* arr = g->as_array();
      if (!arr || arr->empty()) fail("group must be an array of tables ([[group]])");
      for (size_t i = 0; i < arr->size(); ++i) {
        const auto* gt = arr->get(i)->as_table();
        if (!gt) fail("group " + std::to_string(i + 1) + " is not a table ([[group]])");
        static const std::set<std::string> keys = {"presets", "tasks", "seeds", "set", "vary"};
        for (const auto& [k, v] : *gt) {
          if (!keys.count(std::string(k.str()))) {
            fail("group " + std::to_string(i + 1) + ": unknown key '" + std::string(k.str()) +
                 "' (known: presets, tasks, seeds, set, vary)");
          }
        }
        Block b;
        read_block(*gt, "group " + std::to_string(i + 1) + ": ", b, &top);
        blocks.push_back(b);
      }
    } else {
      blocks.push_back(top);
    }
    for (size_t i = 0; i < blocks.size(); ++i) {
      const std::string where = blocks.size() > 1 ? "group " + std::to_string(i + 1) + ": " : "";
      if (blocks[i].presets.empty()) fail(where + "no presets (presets = [\"cartpole/spl\", ...])");
      if (blocks[i].seeds.empty()) fail(where + "no seeds (seeds = 5, or seeds = [0, 1])");
      expand(blocks[i], where, out.runs);
    }
    // Seed by seed, so that a sweep stopped part way has every method for its first seeds.
    std::vector<size_t> order(out.runs.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return seed_rank_[a] < seed_rank_[b]; });
    std::vector<SweepRun> sorted;
    for (size_t i : order) sorted.push_back(std::move(out.runs[i]));
    out.runs = std::move(sorted);
    std::set<std::string> names;
    for (const auto& r : out.runs) {
      if (!names.insert(r.name).second) fail("two runs are both named '" + r.name + "'");
    }
    check_tasks();
    read_figures(t, out);
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error("sweep file " + file_.string() + ": " + what);
  }

  // [[figure]] name = "...", title = "...", methods = [...]: methods must be the sweep's.
  void read_figures(const toml::table& t, SweepFile& out) const {
    const auto* f = t.get("figure");
    if (!f) return;
    const auto* arr = f->as_array();
    if (!arr || arr->empty()) fail("figure must be an array of tables ([[figure]])");
    std::set<std::string> methods, names;
    for (const auto& r : out.runs) {
      const std::string prefix = r.group.rfind(name_part(r.task) + "/", 0) == 0 ? name_part(r.task) + "/" : "";
      methods.insert(r.group.substr(prefix.size()));
    }
    for (size_t i = 0; i < arr->size(); ++i) {
      const std::string where = "figure " + std::to_string(i + 1) + ": ";
      const auto* ft = arr->get(i)->as_table();
      if (!ft) fail(where + "not a table ([[figure]])");
      for (const auto& [k, v] : *ft) {
        const std::string key(k.str());
        if (key != "name" && key != "title" && key != "methods") {
          fail(where + "unknown key '" + key + "' (known: name, title, methods)");
        }
      }
      SweepFigure fig;
      const auto* name = ft->get("name");
      if (!name || !name->is_string() || name->as_string()->get().empty()) fail(where + "needs name = \"...\"");
      fig.name = name->as_string()->get();
      if (fig.name.find_first_of("/ \t") != std::string::npos) fail(where + "name '" + fig.name + "' has a / or a blank");
      if (!names.insert(fig.name).second) fail(where + "a second figure named '" + fig.name + "'");
      if (const auto* title = ft->get("title")) {
        if (!title->is_string()) fail(where + "title must be a string");
        fig.title = title->as_string()->get();
      }
      const auto* ms = ft->get("methods");
      if (!ms) fail(where + "needs methods = [...]");
      fig.methods = strings(*ms, where + "methods");
      for (const auto& m : fig.methods) {
        if (!methods.count(m)) fail(where + "method '" + m + "' is none of the sweep's (" + join(methods) + ")");
      }
      out.figures.push_back(fig);
    }
  }

  std::vector<std::string> strings(const toml::node& n, const std::string& key) const {
    std::vector<std::string> out;
    if (const auto* s = n.as_string()) {
      out.push_back(s->get());
      return out;
    }
    const auto* a = n.as_array();
    if (!a) fail(key + " must be a string or an array of strings");
    for (const auto& e : *a) {
      if (!e.is_string()) fail(key + " must be an array of strings");
      out.push_back(e.as_string()->get());
    }
    return out;
  }

  void read_block(const toml::table& t, const std::string& where, Block& b, const Block* defaults) const {
    if (defaults) b = *defaults;
    if (const auto* n = t.get("presets")) {
      b.presets = strings(*n, where + "presets");
      b.has_presets = true;
    }
    if (const auto* n = t.get("tasks")) {
      b.tasks = strings(*n, where + "tasks");
      b.has_tasks = true;
    }
    if (const auto* n = t.get("seeds")) {
      b.seeds.clear();
      b.has_seeds = true;
      if (const auto* i = n->as_integer()) {
        if (i->get() < 1 || i->get() > 100000) fail(where + "seeds = N must be between 1 and 100000");
        for (int64_t s = 0; s < i->get(); ++s) b.seeds.push_back(static_cast<uint64_t>(s));
      } else if (const auto* a = n->as_array()) {
        for (const auto& e : *a) {
          if (!e.is_integer() || e.as_integer()->get() < 0) fail(where + "seeds must be whole numbers >= 0");
          b.seeds.push_back(static_cast<uint64_t>(e.as_integer()->get()));
        }
        std::set<uint64_t> u(b.seeds.begin(), b.seeds.end());
        if (u.size() != b.seeds.size()) fail(where + "a seed is listed twice in seeds");
      } else {
        fail(where + "seeds must be a count (seeds = 5: 0..4) or an array of seeds");
      }
    }
    if (const auto* n = t.get("set")) {
      const auto* st = n->as_table();
      if (!st) fail(where + "set must be a table of section.key = value");
      std::vector<std::pair<std::string, const toml::node*>> kv;
      flatten(*st, "", kv);
      for (const auto& [k, v] : kv) {
        if (k == "run.seed") fail(where + "set run.seed: the seeds come from seeds = ...");
        std::string text;
        try {
          text = toml_text(*v);
        } catch (const std::exception& e) {
          fail(where + "set " + k + ": " + e.what());
        }
        // A group's value replaces the file's for the same key.
        const std::string& key = k;  // (a structured binding cannot be captured before C++20)
        auto it = std::find_if(b.sets.begin(), b.sets.end(), [&](const auto& p) { return p.first == key; });
        if (it != b.sets.end()) {
          it->second = text;
        } else {
          b.sets.emplace_back(k, text);
        }
      }
    }
    if (const auto* n = t.get("vary")) {
      const auto* vt = n->as_table();
      if (!vt) fail(where + "vary must be a table of section.key = [values]");
      std::vector<std::pair<std::string, const toml::node*>> kv;
      flatten(*vt, "", kv);
      if (defaults) b.vary.clear();  // a group's vary replaces the file's
      for (const auto& [k, v] : kv) {
        if (k == "run.seed") fail(where + "vary run.seed: the seeds come from seeds = ...");
        const auto* a = v->as_array();
        if (!a || a->empty()) fail(where + "vary " + k + " must be a non-empty array of values");
        std::vector<std::pair<std::string, std::string>> vals;
        for (const auto& e : *a) {
          try {
            vals.emplace_back(toml_text(e), display_text(e));
          } catch (const std::exception& ex) {
            fail(where + "vary " + k + ": " + ex.what());
          }
        }
        b.vary.emplace_back(k, vals);
      }
    }
  }

  void expand(const Block& b, const std::string& where, std::vector<SweepRun>& out) {
    // Every combination of the vary axes (the first axis slowest).
    std::vector<std::vector<size_t>> combos = {{}};
    for (const auto& [key, vals] : b.vary) {
      std::vector<std::vector<size_t>> next;
      for (const auto& c : combos) {
        for (size_t i = 0; i < vals.size(); ++i) {
          auto d = c;
          d.push_back(i);
          next.push_back(d);
        }
      }
      combos = next;
    }
    const std::vector<std::string> tasks = b.tasks.empty() ? std::vector<std::string>{""} : b.tasks;
    for (const auto& task : tasks) {
      if (!task.empty()) check_task_name(task, where);
      for (const auto& preset : b.presets) {
        const fs::path pf = root_ / (preset + ".toml");
        if (preset.empty() || preset.find("..") != std::string::npos || !fs::is_regular_file(pf)) {
          fail(where + "unknown preset '" + preset + "' (" + pf.string() + " not found)");
        }
        for (const auto& combo : combos) {
          std::vector<std::string> sets;
          if (!task.empty()) sets.push_back("run.env=\"" + task + "\"");
          for (const auto& [k, v] : b.sets) sets.push_back(k + "=" + v);
          std::vector<std::string> vary_parts;
          for (size_t a = 0; a < combo.size(); ++a) {
            const auto& [key, vals] = b.vary[a];
            sets.push_back(key + "=" + vals[combo[a]].first);
            vary_parts.push_back(name_part(key + "=" + vals[combo[a]].second));
          }
          std::string group = task.empty() ? preset : name_part(task) + "/" + preset;
          if (!vary_parts.empty()) group += "/" + join(vary_parts, ",");
          for (size_t si = 0; si < b.seeds.size(); ++si) {
            SweepRun r;
            r.group = group;
            r.name = group + "/seed" + std::to_string(b.seeds[si]);
            r.preset = preset;
            r.preset_file = fs::absolute(pf).lexically_normal();
            r.seed = b.seeds[si];
            r.sets = sets;
            std::vector<std::string> all = sets;
            all.push_back("run.seed=" + std::to_string(r.seed));
            config::RunConfig c;
            try {
              c = config::load_config(pf.string(), all);
            } catch (const std::exception& e) {
              fail(where + "run " + r.name + ": " + e.what());
            }
            r.task = c.run.env;
            check_task_name(r.task, where + "preset " + preset + ": ");
            r.steps = c.run.steps;
            r.episodes = c.run.steps > 0 ? 0 : c.run.episodes;
            r.config_toml = config::to_toml(c);
            seed_rank_.push_back(si);
            env_checks_[r.task + "\n" + options_key(c.env)] = {r.name, c.run.env, c.env};
            out.push_back(std::move(r));
          }
        }
      }
    }
  }

  static std::string options_key(const std::map<std::string, double>& o) {
    std::ostringstream s;
    s.precision(17);
    for (const auto& [k, v] : o) s << k << '=' << v << ';';
    return s.str();
  }

  void check_task_name(const std::string& task, const std::string& where) {
    if (known_tasks_.empty()) {
      for (const auto& e : envs::list_envs()) known_tasks_.push_back(e.name);
    }
    if (std::find(known_tasks_.begin(), known_tasks_.end(), task) == known_tasks_.end()) {
      fail(where + "unknown task '" + task + "' (splinerl envs lists them: " + join(known_tasks_) + ")");
    }
  }

  // Every distinct task and its options, built once: an option the task does not have, or
  // a value out of its range, fails here rather than when that run starts.
  void check_tasks() {
    for (const auto& [key, check] : env_checks_) {
      try {
        envs::make_env(check.task, check.options);
      } catch (const std::exception& e) {
        fail("run " + check.run + ": task " + check.task + ": " + e.what());
      }
    }
  }

  struct EnvCheck {
    std::string run, task;
    std::map<std::string, double> options;
  };
  fs::path file_, root_;
  std::vector<std::string> known_tasks_;
  std::vector<size_t> seed_rank_;
  std::map<std::string, EnvCheck> env_checks_;
};

// ---------------------------------------------------------------------------------------
// Run directories.

nlohmann::json summary_of(const fs::path& dir) {
  const fs::path s = dir / "summary.json";
  if (!fs::exists(s)) return nullptr;
  try {
    return nlohmann::json::parse(read_text_file(s));
  } catch (const std::exception&) {
    return nullptr;
  }
}

// Where a run stands from its files alone (no claim looked at).
struct DiskState {
  bool finished = false, diverged = false, beyond = false;
  int64_t done = 0;  // episodes (steps for a step budget) so far
  std::string detail;
};

// The last data line's cell `column` (0-based) of episodes.csv, and the number of lines.
std::pair<int64_t, int64_t> log_progress(const fs::path& csv) {
  std::ifstream in(csv);
  if (!in) return {0, 0};
  std::string line, last;
  int64_t lines = 0;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    ++lines;
    last = line;
  }
  int64_t steps = 0;
  std::istringstream ls(last);
  std::string cell;
  for (int i = 0; i <= 5 && std::getline(ls, cell, ','); ++i) {
    if (i == 5) steps = std::atoll(cell.c_str());  // total_steps
  }
  return {lines, steps};
}

DiskState disk_state(const SweepRun& r, const fs::path& dir) {
  DiskState d;
  const auto s = summary_of(dir);
  if (!s.is_null()) {
    if (s.value("stopped", std::string()) == "diverged") {
      d.diverged = true;
      d.detail = s.value("diverged", std::string("diverged"));
      d.done = r.steps > 0 ? s.value("total_steps", int64_t{0}) : s.value("episodes", int64_t{0});
      return d;
    }
    if (r.steps > 0) {
      d.done = s.value("total_steps", int64_t{0});
      d.finished = d.done >= r.steps;
    } else {
      d.done = s.value("episodes", int64_t{0});
      d.finished = d.done == r.episodes;
      d.beyond = d.done > r.episodes;
    }
    if (d.finished || d.beyond) return d;
  }
  const auto [lines, steps] = log_progress(dir / "episodes.csv");
  d.done = r.steps > 0 ? steps : lines;
  return d;
}

// A run directory that exists must hold this run (its seed and budget aside: a resume may
// extend a run); otherwise resuming it would continue another experiment under this name.
void check_run_config(const SweepRun& r, const fs::path& dir, const std::string& label) {
  const fs::path file = dir / "config.toml";
  if (!fs::exists(file)) return;  // cut off before it wrote one: trained afresh
  config::RunConfig have, want;
  try {
    have = config::load_config(file.string());
  } catch (const std::exception& e) {
    throw std::runtime_error(label + ": " + file.string() + " cannot be read: " + e.what());
  }
  want = config::parse_config(r.config_toml, {}, "the sweep's configuration of " + r.name);
  have.run.episodes = want.run.episodes;
  have.run.steps = want.run.steps;
  const auto [differ, expected] = config::differing_lines(have, want);
  if (differ.empty() && expected.empty()) return;
  throw std::runtime_error(label + ": run " + r.name + " in " + dir.string() +
                           " was trained with another configuration than this one's (" + r.preset_file.string() +
                           " and its overrides): it has " + join(differ, "; ") + " where this has " +
                           join(expected, "; ") + ". Use the sweep file or --set it was trained with, or another --out.");
}

// A claim on a run: the exclusive flock of RUNS_DIR/NAME.claim, or none when another
// process holds it. A holder seen only for a moment (a `sweep --status` looking) is
// waited for briefly; a training sweep holds its claims for the whole run.
class Claim {
 public:
  static std::unique_ptr<Claim> take(const fs::path& path) {
    fs::create_directories(path.parent_path());
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) throw std::runtime_error("cannot open " + path.string() + ": " + std::strerror(errno));
    for (int attempt = 0;; ++attempt) {
      if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return std::unique_ptr<Claim>(new Claim(fd));
      const int err = errno;
      if (err == EINTR) continue;
      if (err != EWOULDBLOCK) {
        ::close(fd);
        throw std::runtime_error("cannot lock " + path.string() + ": " + std::strerror(err));
      }
      if (attempt >= 3) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ::close(fd);
    return nullptr;
  }
  // Whether some process holds the claim now (looked at with a shared lock, let go at once).
  static bool held(const fs::path& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    int rc;
    while ((rc = ::flock(fd, LOCK_SH | LOCK_NB)) != 0 && errno == EINTR) {
    }
    const bool busy = rc != 0 && errno == EWOULDBLOCK;
    ::close(fd);
    return busy;
  }
  ~Claim() { ::close(fd_); }
  Claim(const Claim&) = delete;
  Claim& operator=(const Claim&) = delete;

 private:
  explicit Claim(int fd) : fd_(fd) {}
  int fd_;
};

// Starts `binary args...` with stdout and stderr appended to `log`; returns its pid. The
// child stays in the sweep's process group (a Ctrl-C or a kill of the group reaches it),
// and is sent SIGTERM should the sweep process die first (it then checkpoints and ends,
// rather than train on unwatched, holding the run).
pid_t spawn(const std::string& binary, const std::vector<std::string>& args, const fs::path& log) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(binary.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("cannot start " + binary + ": " + std::strerror(errno));
  if (pid == 0) {  // only async-signal-safe calls from here to exec
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd < 0) _exit(127);
    ::dup2(fd, STDOUT_FILENO);
    ::dup2(fd, STDERR_FILENO);
    if (fd > STDERR_FILENO) ::close(fd);
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(128 + SIGTERM);  // the sweep died before prctl
    // The sweep's own stop handlers do not carry over exec; restore default dispositions.
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    ::execve(binary.c_str(), argv.data(), environ);
    _exit(127);
  }
  return pid;
}

std::string tail_of(const fs::path& log, size_t lines) {
  std::ifstream in(log);
  std::vector<std::string> all;
  for (std::string l; std::getline(in, l);) all.push_back(l);
  const size_t from = all.size() > lines ? all.size() - lines : 0;
  std::string out;
  for (size_t i = from; i < all.size(); ++i) out += all[i] + "\n";
  return out;
}

std::string exit_text(int status) {
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return std::string("killed by signal ") + std::to_string(WTERMSIG(status));
  return "ended (status " + std::to_string(status) + ")";
}

std::string now_text() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

}  // namespace

SweepFile load_sweep_file(const fs::path& file, const fs::path& config_root) {
  return SweepReader(file, config_root).read();
}

ParallelPlace parallel_place() {
  const auto num = [](const char* name) -> int {
    const char* v = std::getenv(name);
    if (!v || !*v) return -1;
    char* end = nullptr;
    const long x = std::strtol(v, &end, 10);
    return (end && *end == '\0' && x >= 0 && x < 1000000) ? static_cast<int>(x) : -1;
  };
  ParallelPlace p;
  struct Source {
    const char *rank, *size, *local, *name;
  };
  const Source sources[] = {
      {"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_LOCAL_SIZE", "OpenMPI"},
      {"PMI_RANK", "PMI_SIZE", "MPI_LOCALNRANKS", "PMI"},
      {"SLURM_PROCID", "SLURM_NTASKS", "SLURM_NTASKS_PER_NODE", "Slurm"},
  };
  for (const auto& s : sources) {
    const int rank = num(s.rank), size = num(s.size);
    if (rank < 0 || size < 1 || rank >= size) continue;
    p.rank = rank;
    p.size = size;
    const int local = num(s.local);
    p.local_size = local >= 1 ? local : 1;
    p.source = s.name;
    break;
  }
  return p;
}

SweepOutcome run_sweep(const std::vector<SweepRun>& runs, const SweepOptions& opt) {
  const std::string& label = opt.label;
  if (opt.jobs < 1) throw std::runtime_error(label + ": --jobs must be >= 1, got " + std::to_string(opt.jobs));
  if (opt.run_threads < 1) {
    throw std::runtime_error(label + ": threads per run must be >= 1, got " + std::to_string(opt.run_threads));
  }
  if (opt.binary.empty() || !fs::exists(opt.binary)) {
    throw std::runtime_error(label + ": cannot find the splinerl binary '" + opt.binary + "'");
  }
  const auto say = [&](const std::string& s) {
    if (!opt.quiet) std::cout << "[" << label << "] " << s << std::endl;
  };
  fs::create_directories(opt.runs_dir);
  SweepOutcome out;
  // Before anything starts: runs on disk must be this sweep's, and within their budgets.
  std::vector<const SweepRun*> todo;
  std::vector<std::string> beyond;
  for (const auto& r : runs) {
    const fs::path dir = opt.runs_dir / r.name;
    if (fs::exists(dir)) check_run_config(r, dir, label);
    const DiskState d = disk_state(r, dir);
    if (d.beyond) {
      beyond.push_back(r.name + " (" + std::to_string(d.done) + ")");
    } else if (d.finished || d.diverged) {
      ++out.already_finished;
      if (d.diverged) out.diverged.push_back(r.name + ": " + d.detail);
    } else {
      todo.push_back(&r);
    }
  }
  if (!beyond.empty()) {
    // Training cannot shorten a run, and a report compares runs at one budget.
    throw std::runtime_error(label + ": " + std::to_string(beyond.size()) + " run(s) in " + opt.runs_dir.string() +
                             " already have more episodes than their budget: " + join(beyond) +
                             ". Raise the budget, or use another directory.");
  }
  say(std::to_string(out.already_finished) + " of " + std::to_string(runs.size()) + " runs already complete; " +
      std::to_string(todo.size()) + " to train, " + std::to_string(opt.jobs) + " at a time, " +
      std::to_string(opt.run_threads) + " thread(s) each");

  // What one process trains: one run, or (opt.population) the unfinished runs of a group
  // whose configuration batches, as one population.
  struct Job {
    std::vector<const SweepRun*> runs;
    bool together = false;  // as one population process
  };
  std::vector<Job> jobs;
  {
    std::map<std::string, size_t> group_job;
    for (const SweepRun* r : todo) {
      bool together = false;
      if (opt.population) {
        try {
          together = agents::population_batches(config::parse_config(r->config_toml, {}, r->name));
        } catch (const std::exception&) {
          together = false;  // the run's own process will name what is wrong
        }
      }
      if (!together) {
        jobs.push_back({{r}, false});
        continue;
      }
      auto [it, fresh] = group_job.emplace(r->group, jobs.size());
      if (fresh) jobs.push_back({{}, true});
      jobs[it->second].runs.push_back(r);
    }
  }

  struct Active {
    std::vector<const SweepRun*> runs;
    std::vector<std::unique_ptr<Claim>> claims;
    bool population = false;
    fs::path log;
  };
  std::map<pid_t, Active> active;
  std::vector<std::string> stopped;
  size_t next = 0;
  int stop = 0, ended = 0;
  const int total = static_cast<int>(todo.size());
  const auto t0 = std::chrono::steady_clock::now();
  auto last_beat = t0;
  const auto beat = [&] {
    if (opt.heartbeat) opt.heartbeat();
    last_beat = std::chrono::steady_clock::now();
  };
  const auto stop_requested = [&] {
    if (stop != 0 || opt.stop == nullptr || opt.stop->load() == 0) return;
    stop = opt.stop->load();
    say("stopping: signal " + std::to_string(stop) + "; each run in progress finishes its episode and writes a "
        "checkpoint");
    for (const auto& [pid, a] : active) kill(pid, SIGTERM);
  };
  while ((next < jobs.size() && stop == 0) || !active.empty()) {
    stop_requested();
    while (next < jobs.size() && stop == 0 && static_cast<int>(active.size()) < opt.jobs) {
      const Job& job = jobs[next++];
      Active act;
      act.population = job.together;
      for (const SweepRun* rp : job.runs) {
        const SweepRun& r = *rp;
        const fs::path dir = opt.runs_dir / r.name;
        auto claim = Claim::take(opt.runs_dir / (r.name + ".claim"));
        if (!claim) {
          ++out.elsewhere;
          say("skipped " + r.name + ": another sweep process is training it");
          continue;
        }
        // Another process may have finished it between the look above and the claim.
        const DiskState d = disk_state(r, dir);
        if (d.finished || d.diverged) {
          ++out.elsewhere;
          continue;
        }
        if (fs::exists(dir)) check_run_config(r, dir, label);
        if (!fs::exists(dir / "checkpoints" / "latest.pt") && fs::exists(dir)) {
          // Cut off before its first checkpoint: nothing to resume. Keep what it wrote
          // beside the fresh run rather than deleting it.
          fs::path aside = dir.string() + ".incomplete";
          for (int k = 1; fs::exists(aside); ++k) aside = dir.string() + ".incomplete" + std::to_string(k);
          fs::rename(dir, aside);
        }
        act.runs.push_back(rp);
        act.claims.push_back(std::move(claim));
      }
      if (act.runs.empty()) continue;
      const SweepRun& r = *act.runs[0];
      std::vector<std::string> args = {"--threads", std::to_string(opt.run_threads), "train", "--quiet"};
      if (r.steps > 0) {
        args.insert(args.end(), {"--steps", std::to_string(r.steps)});
      } else {
        args.insert(args.end(), {"--episodes", std::to_string(r.episodes)});
      }
      const auto fresh_args = [&] {
        args.insert(args.end(), {"--config", r.preset_file.string()});
        for (const auto& s : r.sets) args.insert(args.end(), {"--set", s});
      };
      if (act.population) {
        // The group's members in DIR/runs/GROUP/seed<k>: each continues from its checkpoint
        // or starts.
        std::string seeds;
        for (const SweepRun* m : act.runs) seeds += (seeds.empty() ? "" : ",") + std::to_string(m->seed);
        const fs::path group_dir = opt.runs_dir / r.group;
        fs::create_directories(group_dir);
        args.insert(args.end(), {"--out", group_dir.string(), "--seeds", seeds, "--continue"});
        fresh_args();
        act.log = group_dir / (act.runs.size() > 1 ? "population.log" : "seed" + std::to_string(r.seed) + ".log");
      } else {
        const fs::path dir = opt.runs_dir / r.name;
        args.insert(args.end(), {"--out", dir.string()});
        if (fs::exists(dir / "checkpoints" / "latest.pt")) {
          args.push_back("--resume");
        } else {
          fs::create_directories(dir.parent_path());
          args.insert(args.end(), {"--seed", std::to_string(r.seed)});
          fresh_args();
        }
        act.log = opt.runs_dir / (r.name + ".log");
      }
      const pid_t pid = spawn(opt.binary, args, act.log);
      active.emplace(pid, std::move(act));
      stop_requested();  // a signal that came while this one started
    }
    if (active.empty()) break;
    // Polled rather than blocking, so that a stop signal is seen even when it comes just
    // before the wait (a few wake-ups a second cost nothing beside the training).
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    stop_requested();
    if (pid == 0 || (pid < 0 && errno == EINTR)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      if (std::chrono::steady_clock::now() - last_beat > std::chrono::seconds(60)) beat();
      continue;
    }
    if (pid < 0) throw std::runtime_error(label + ": waitpid failed: " + std::strerror(errno));
    auto it = active.find(pid);
    if (it == active.end()) continue;
    const Active& act = it->second;
    const bool exited = WIFEXITED(status);
    const int code = exited ? WEXITSTATUS(status) : -1;
    for (const SweepRun* rp : act.runs) {
      const SweepRun& r = *rp;
      const fs::path dir = opt.runs_dir / r.name;
      const fs::path failed_file = opt.runs_dir / (r.name + ".failed");
      ++ended;
      const DiskState d = disk_state(r, dir);
      // A population's exit status is its worst member's: each member is judged by what it
      // left on disk.
      const bool ok = act.population ? d.finished : exited && code == 0 && d.finished;
      const bool diverged = act.population ? d.diverged : exited && code == 3 && d.diverged;
      // `splinerl train` exits with 128 + the signal after checkpointing when stopped.
      const bool cut = stop != 0 && exited && (code == 128 + SIGTERM || code == 128 + SIGINT);
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::string what;
      if (ok || diverged) {
        std::error_code ec;
        fs::remove(failed_file, ec);
        if (ok) ++out.trained;
        if (diverged) out.diverged.push_back(r.name + ": " + d.detail);
        what = ok ? "done" : "DIVERGED";
      } else if (cut) {
        stopped.push_back(r.name);
        what = "stopped";
      } else {
        const std::string why = exit_text(status) + (exited && code == 0 ? " without reaching its budget" : "");
        nlohmann::json j;
        j["run"] = r.name;
        j["when"] = now_text();
        j["why"] = why;
        j["log"] = act.log.string();
        j["log_tail"] = tail_of(act.log, 20);
        write_file_atomic(failed_file, j.dump(2) + "\n");
        out.failed.push_back(r.name + " (" + why + "; log: " + act.log.string() + ")");
        what = "FAILED";
      }
      say(what + " " + r.name + "  [" + std::to_string(ended) + "/" + std::to_string(total) + ", " +
          std::to_string(static_cast<long long>(el)) + " s]");
      if (opt.on_end) opt.on_end(r.name, what, ended, total, el);
    }
    active.erase(it);  // lets go of the claims
    beat();
  }
  if (stop != 0 && (next < jobs.size() || !stopped.empty())) {
    std::string msg = label + ": stopped by signal " + std::to_string(stop) + " before every run finished";
    if (!stopped.empty()) msg += "; checkpointed where they stopped: " + join(stopped);
    if (!out.failed.empty()) msg += "; failed: " + join(out.failed, "; ");
    throw std::runtime_error(msg + ". Run the same command again to continue; finished runs are kept.");
  }
  if (!out.failed.empty()) {
    std::string msg = label + ": " + std::to_string(out.failed.size()) + " training run(s) failed:";
    for (const auto& f : out.failed) msg += "\n  " + f;
    throw std::runtime_error(msg + "\nRun the same command again to retry them; finished runs are kept.");
  }
  return out;
}

const char* run_state_name(RunState s) {
  switch (s) {
    case RunState::pending: return "pending";
    case RunState::running: return "running";
    case RunState::finished: return "finished";
    case RunState::diverged: return "diverged";
    case RunState::failed: return "failed";
  }
  return "?";
}

RunStatus run_status(const SweepRun& r, const fs::path& runs_dir) {
  RunStatus s;
  s.name = r.name;
  s.unit = r.steps > 0 ? "steps" : "episodes";
  s.budget = r.steps > 0 ? r.steps : r.episodes;
  const fs::path dir = runs_dir / r.name;
  const DiskState d = disk_state(r, dir);
  s.done = d.done;
  if (d.finished || d.beyond) {
    s.state = RunState::finished;
  } else if (d.diverged) {
    s.state = RunState::diverged;
    s.detail = d.detail;
  } else if (Claim::held(runs_dir / (r.name + ".claim"))) {
    s.state = RunState::running;
  } else if (fs::exists(runs_dir / (r.name + ".failed"))) {
    s.state = RunState::failed;
    try {
      s.detail = nlohmann::json::parse(read_text_file(runs_dir / (r.name + ".failed"))).value("why", "");
    } catch (const std::exception&) {
      s.detail = "see " + (runs_dir / (r.name + ".failed")).string();
    }
  }
  return s;
}

void write_sweep_index(const SweepFile& sweep, const fs::path& dir, const std::string& command) {
  fs::create_directories(dir);
  nlohmann::json j;
  j["sweep_file"] = fs::absolute(sweep.file).lexically_normal().string();
  j["description"] = sweep.description;
  j["command"] = command;
  j["written"] = now_text();
  nlohmann::json runs = nlohmann::json::array();
  for (const auto& r : sweep.runs) {
    runs.push_back({{"name", r.name},
                    {"group", r.group},
                    {"dir", "runs/" + r.name},
                    {"preset", r.preset},
                    {"preset_file", r.preset_file.string()},
                    {"task", r.task},
                    {"seed", r.seed},
                    {"sets", r.sets},
                    {"episodes", r.episodes},
                    {"steps", r.steps}});
  }
  j["runs"] = runs;
  nlohmann::json figures = nlohmann::json::array();
  for (const auto& f : sweep.figures) figures.push_back({{"name", f.name}, {"title", f.title}, {"methods", f.methods}});
  j["figures"] = figures;
  const fs::path copy = dir / "sweep.toml";
  if (fs::absolute(sweep.file).lexically_normal() != fs::absolute(copy).lexically_normal()) {
    write_file_atomic(copy, read_text_file(sweep.file));
  }
  write_file_atomic(dir / "sweep.json", j.dump(2) + "\n");
}

SweepFile read_sweep_index(const fs::path& dir) {
  const fs::path f = dir / "sweep.json";
  if (!fs::exists(f)) throw std::runtime_error(dir.string() + " is not a sweep directory (no sweep.json)");
  SweepFile s;
  try {
    const auto j = nlohmann::json::parse(read_text_file(f));
    s.file = j.at("sweep_file").get<std::string>();
    s.description = j.value("description", "");
    for (const auto& r : j.at("runs")) {
      SweepRun run;
      run.name = r.at("name").get<std::string>();
      run.group = r.value("group", run.name);
      run.preset = r.at("preset").get<std::string>();
      run.preset_file = r.at("preset_file").get<std::string>();
      run.task = r.value("task", "");
      run.seed = r.at("seed").get<uint64_t>();
      run.sets = r.at("sets").get<std::vector<std::string>>();
      run.episodes = r.at("episodes").get<int64_t>();
      run.steps = r.at("steps").get<int64_t>();
      s.runs.push_back(run);
    }
    for (const auto& f : j.value("figures", nlohmann::json::array())) {
      s.figures.push_back({f.at("name").get<std::string>(), f.value("title", ""),
                           f.at("methods").get<std::vector<std::string>>()});
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(f.string() + " cannot be read: " + e.what());
  }
  return s;
}

std::vector<RunStatus> sweep_status(const fs::path& dir) {
  const SweepFile s = read_sweep_index(dir);
  std::vector<RunStatus> out;
  for (const auto& r : s.runs) out.push_back(run_status(r, dir / "runs"));
  return out;
}

fs::path write_slurm_script(const SweepFile& sweep, const fs::path& dir, const std::string& binary,
                            const fs::path& config_root, int group, int run_threads) {
  if (group < 1) throw std::runtime_error("sweep --slurm: --group must be >= 1, got " + std::to_string(group));
  const int n = static_cast<int>(sweep.runs.size());
  if (n == 0) throw std::runtime_error("sweep --slurm: the sweep has no runs");
  const int tasks = (n + group - 1) / group;
  const fs::path adir = fs::absolute(dir).lexically_normal();
  fs::create_directories(adir / "slurm");
  const auto q = [](const std::string& s) {  // single-quoted for the shell
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
  };
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# Written by `splinerl sweep --slurm` on " << now_text() << ": " << n << " runs of " << sweep.file.string()
    << ",\n# " << group << " per array task. Each task trains its runs with `splinerl sweep --only`; a run\n"
    << "# another task or sweep holds is skipped, a finished one kept, a cut-off one resumed.\n"
    << "#SBATCH --job-name=splinerl-sweep\n"
    << "#SBATCH --array=0-" << tasks - 1 << "\n"
    << "#SBATCH --ntasks=1\n"
    << "#SBATCH --cpus-per-task=" << run_threads << "\n"
    << "#SBATCH --output=" << (adir / "slurm" / "%A_%a.out").string() << "\n"
    << "set -euo pipefail\n"
    << "first=$((SLURM_ARRAY_TASK_ID * " << group << "))\n"
    << "last=$((first + " << group - 1 << "))\n"
    << "if [ \"$last\" -gt " << n - 1 << " ]; then last=" << n - 1 << "; fi\n"
    << "exec " << q(binary) << " sweep " << q((adir / "sweep.toml").string()) << " --out " << q(adir.string())
    << " --configs " << q(fs::absolute(config_root).lexically_normal().string()) << " --only \"$first-$last\""
    << " --jobs 1 --run-threads " << run_threads << "\n";
  const fs::path script = adir / "slurm" / "sweep.sbatch";
  write_file_atomic(script, s.str());
  fs::permissions(script, fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec,
                  fs::perm_options::add);
  return script;
}

}  // namespace splinerl::experiments
