#include "splinerl/train/population.h"


#include <chrono>
#include <exception>
#include <filesystem>
#include <iostream>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <ucontext.h>
#include <sys/mman.h>
#include <unistd.h>

#include "splinerl/agents/dqn.h"
#include "splinerl/common/files.h"

// AddressSanitizer keeps its own record of the stack in use; a switch to another stack
// (swapcontext) must be announced to it, or it reports false stack overflows and errors
// once a member's frames are unwound elsewhere (<sanitizer/common_interface_defs.h>).
#if defined(__SANITIZE_ADDRESS__)
#define SPLINERL_ASAN_FIBERS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SPLINERL_ASAN_FIBERS 1
#endif
#endif
#ifdef SPLINERL_ASAN_FIBERS
#include <sanitizer/common_interface_defs.h>
#endif

namespace splinerl::train {
namespace {
// Before a switch: the stack about to run (`save` nullptr when the current one is left for
// good). After it, on the new stack: `save` as given before, and where the previous stack was.
inline void fiber_leaving(void** save, const void* bottom, size_t size) {
#ifdef SPLINERL_ASAN_FIBERS
  __sanitizer_start_switch_fiber(save, bottom, size);
#else
  (void)save, (void)bottom, (void)size;
#endif
}
inline void fiber_arrived(void* save, const void** old_bottom, size_t* old_size) {
#ifdef SPLINERL_ASAN_FIBERS
  __sanitizer_finish_switch_fiber(save, old_bottom, old_size);
#else
  (void)save, (void)old_bottom, (void)old_size;
#endif
}
}  // namespace

namespace fs = std::filesystem;

std::vector<uint64_t> parse_seeds(const std::string& text) {
  auto number = [&](const std::string& part) -> uint64_t {
    if (part.empty() || part.find_first_not_of("0123456789") != std::string::npos || part.size() > 18) {
      throw std::invalid_argument("--seeds: '" + part + "' in '" + text + "' is not a seed (a number >= 0)");
    }
    return std::stoull(part);
  };
  std::vector<uint64_t> seeds;
  std::set<uint64_t> seen;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t comma = text.find(',', start);
    const std::string part = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const size_t dash = part.find('-');
    uint64_t lo, hi;
    if (dash == std::string::npos) {
      lo = hi = number(part);
    } else {
      lo = number(part.substr(0, dash));
      hi = number(part.substr(dash + 1));
      if (hi < lo) throw std::invalid_argument("--seeds: the range '" + part + "' runs backwards");
      if (hi - lo >= 4096) throw std::invalid_argument("--seeds: the range '" + part + "' has more than 4096 seeds");
    }
    for (uint64_t s = lo; s <= hi; ++s) {
      if (!seen.insert(s).second) throw std::invalid_argument("--seeds: seed " + std::to_string(s) + " is listed twice");
      seeds.push_back(s);
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return seeds;
}

namespace {

// Whose turn it is, and the updates the members asked for. The members are coroutines on
// this thread (ucontext, each on its own stack): one runs at a time, until it asks for an
// update or its run ends, and then the scheduler (run()) resumes the next one in order. A
// switch costs a few microseconds where a hand-over between threads cost tens on the project
// machine (a futex wake and a reschedule per member per update).
class Turns {
 public:
  Turns(size_t n, std::chrono::milliseconds slice) : members_(n), slice_(slice) {}
  ~Turns() {
    for (auto& m : members_) {
      if (m.stack) munmap(m.stack, kStack);
    }
  }

  // Runs every member's `body` to its end.
  void run(const std::function<void(size_t)>& body) {
    body_ = &body;
    const long page = sysconf(_SC_PAGESIZE);
    for (size_t k = 0; k < members_.size(); ++k) {
      Member& m = members_[k];
      m.stack = mmap(nullptr, kStack, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
      if (m.stack == MAP_FAILED) {
        m.stack = nullptr;
        throw std::runtime_error("population: cannot map a member's stack");
      }
      mprotect(m.stack, static_cast<size_t>(page), PROT_NONE);  // an overflow faults instead of corrupting
      getcontext(&m.context);
      m.context.uc_stack.ss_sp = m.stack;
      m.context.uc_stack.ss_size = kStack;
      m.context.uc_link = &scheduler_;
      const auto self = reinterpret_cast<uintptr_t>(this);
      makecontext(&m.context, reinterpret_cast<void (*)()>(&Turns::entry), 3, static_cast<unsigned>(self >> 32),
                  static_cast<unsigned>(self & 0xffffffffu), static_cast<unsigned>(k));
    }
    size_t last = members_.size() - 1;
    while (true) {
      const int next = runnable_after(last);
      if (next >= 0) {
        last = static_cast<size_t>(next);
        resume(last);
      } else if (everyone_asked()) {
        compute();
      } else {
        break;  // everyone is done
      }
    }
  }

  void attach(size_t k, agents::Agent* agent) {
    members_[k].agent = agent;
    auto* d = dynamic_cast<agents::DqnAgent*>(agent);
    members_[k].dqn = d && d->batchable() ? d : nullptr;  // decided by the configuration alone
  }
  // In member k: waits until every member still training has asked for an update, then
  // returns k's. A member whose updates cannot be batched updates at once (drawing from its
  // agent's own generator), and hands the turn on only once
  // it has run for the slice: switching members at every update cost 3-8 % (the
  // scheduler's round trip, and the members' networks evicting one another from the
  // caches).
  agents::UpdateStats update(size_t k) {
    Member& me = members_[k];
    if (!me.dqn) {
      if (std::chrono::steady_clock::now() >= me.slice_end) {
        me.state = State::Yielded;
        fiber_leaving(&me.fake_stack, scheduler_stack_, scheduler_stack_size_);
        swapcontext(&me.context, &scheduler_);
        fiber_arrived(me.fake_stack, nullptr, nullptr);
        me.state = State::Running;
      }
      ++sequential_;
      return me.agent->update();
    }
    me.state = State::Asked;
    me.answered = false;
    fiber_leaving(&me.fake_stack, scheduler_stack_, scheduler_stack_size_);
    swapcontext(&me.context, &scheduler_);
    fiber_arrived(me.fake_stack, nullptr, nullptr);
    me.state = State::Running;
    if (me.error) std::rethrow_exception(std::exchange(me.error, nullptr));
    return me.result;
  }
  int64_t batched_rounds() const { return batched_; }
  int64_t sequential_rounds() const { return sequential_; }

 private:
  static constexpr size_t kStack = size_t(16) << 20;  // reserved, touched as used
  // Waiting: not started; Yielded: handed the turn on between two of its own updates.
  enum class State { Waiting, Running, Asked, Yielded, Done };
  struct Member {
    State state = State::Waiting;
    bool answered = false;
    agents::UpdateStats result;
    std::exception_ptr error;
    agents::Agent* agent = nullptr;
    agents::DqnAgent* dqn = nullptr;  // the agent when its updates batch, else nullptr
    ucontext_t context;
    void* stack = nullptr;
    void* fake_stack = nullptr;  // AddressSanitizer's, while this member is switched out
    std::chrono::steady_clock::time_point slice_end;  // unbatched members: when to hand on
  };

  static void entry(unsigned hi, unsigned lo, unsigned k) {
    auto* self = reinterpret_cast<Turns*>((static_cast<uintptr_t>(hi) << 32) | lo);
    fiber_arrived(nullptr, &self->scheduler_stack_, &self->scheduler_stack_size_);
    (*self->body_)(k);  // catches everything itself
    self->members_[k].state = State::Done;
    fiber_leaving(nullptr, self->scheduler_stack_, self->scheduler_stack_size_);  // this stack is done
  }  // returns to uc_link, the scheduler

  void resume(size_t k) {
    Member& m = members_[k];
    if (m.state == State::Waiting || m.state == State::Yielded) m.state = State::Running;
    m.slice_end = std::chrono::steady_clock::now() + slice_;
    void* fake = nullptr;
    fiber_leaving(&fake, m.stack, kStack);
    swapcontext(&scheduler_, &m.context);
    fiber_arrived(fake, nullptr, nullptr);
  }

  bool everyone_asked() const {
    bool any = false;
    for (const auto& m : members_) {
      if (m.state == State::Done) continue;
      if (m.state != State::Asked || m.answered) return false;
      any = true;
    }
    return any;
  }

  // The next member after `last` (in order, wrapping) that can run: one not started yet,
  // one that handed the turn on, or one whose update is answered; -1 if none.
  int runnable_after(size_t last) const {
    const size_t n = members_.size();
    for (size_t i = 1; i <= n; ++i) {
      const size_t j = (last + i) % n;
      const Member& m = members_[j];
      if (m.state == State::Waiting || m.state == State::Yielded || (m.state == State::Asked && m.answered))
        return static_cast<int>(j);
    }
    return -1;
  }

  // The update every member asked for, as one batched computation. Only members whose
  // updates batch ask (update()); the others update on their own.
  void compute() {
    std::vector<size_t> asked;
    std::vector<agents::DqnAgent*> dqn;
    for (size_t j = 0; j < members_.size(); ++j) {
      if (members_[j].state == State::Asked && !members_[j].answered) {
        asked.push_back(j);
        dqn.push_back(members_[j].dqn);
      }
    }
    try {
      std::vector<agents::UpdateStats> r = agents::DqnAgent::update_population(dqn);
      for (size_t i = 0; i < asked.size(); ++i) members_[asked[i]].result = std::move(r[i]);
    } catch (...) {
      for (size_t j : asked) members_[j].error = std::current_exception();
    }
    ++batched_;
    for (size_t j : asked) members_[j].answered = true;
  }

  std::vector<Member> members_;
  ucontext_t scheduler_;
  const void* scheduler_stack_ = nullptr;  // the scheduler's stack, for AddressSanitizer
  size_t scheduler_stack_size_ = 0;
  const std::function<void(size_t)>* body_ = nullptr;
  int64_t batched_ = 0, sequential_ = 0;
  std::chrono::milliseconds slice_;
};

// A member's agent: the real one, whose updates go through the turns.
class MemberAgent : public agents::Agent {
 public:
  MemberAgent(std::unique_ptr<agents::Agent> inner, Turns& turns, size_t k)
      : inner_(std::move(inner)), turns_(turns), k_(k) {
    turns_.attach(k_, inner_.get());
  }
  std::string name() const override { return inner_->name(); }
  int64_t obs_dim() const override { return inner_->obs_dim(); }
  const envs::ActionSpace& action_space() const override { return inner_->action_space(); }
  envs::Action act(const envs::Observation& obs, agents::ActMode mode) override { return inner_->act(obs, mode); }
  void observe(const envs::Observation& obs, const envs::Action& action, double reward,
               const envs::Observation& next_obs, bool terminated) override {
    inner_->observe(obs, action, reward, next_obs, terminated);
  }
  void end_episode() override { inner_->end_episode(); }
  void set_progress(int64_t steps, int64_t episodes) override { inner_->set_progress(steps, episodes); }
  double exploration() const override { return inner_->exploration(); }
  void seed_evaluation(uint64_t seed) override { inner_->seed_evaluation(seed); }
  bool ready() const override { return inner_->ready(); }
  agents::UpdateStats update() override { return turns_.update(k_); }
  const std::vector<StatSpec>& stat_specs() const override { return inner_->stat_specs(); }
  int64_t updates() const override { return inner_->updates(); }
  torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor& actions,
                                  const torch::Tensor& taus) override {
    return inner_->quantile_function(obs, actions, taus);
  }
  torch::Tensor values(const torch::Tensor& obs, const torch::Tensor& actions) override {
    return inner_->values(obs, actions);
  }
  CriticView critic_view(const torch::Tensor& obs, const torch::Tensor& actions) override {
    return inner_->critic_view(obs, actions);
  }
  const replay::ReplayBuffer& replay_buffer() const override { return inner_->replay_buffer(); }
  torch::Tensor generator_state() const override { return inner_->generator_state(); }
  void set_generator_state(const torch::Tensor& state) override { inner_->set_generator_state(state); }
  void save(torch::serialize::OutputArchive& ar) const override { inner_->save(ar); }
  void load(torch::serialize::InputArchive& ar) override { inner_->load(ar); }
  void save_policy(torch::serialize::OutputArchive& ar) const override { inner_->save_policy(ar); }
  void load_policy(torch::serialize::InputArchive& ar) override { inner_->load_policy(ar); }

 private:
  std::unique_ptr<agents::Agent> inner_;
  Turns& turns_;
  size_t k_;
};

}  // namespace

PopulationSummary train_population(const config::RunConfig& config, const PopulationOptions& options) {
  if (options.seeds.empty()) throw std::invalid_argument("a population needs at least one seed");
  if (options.out_dir.empty()) throw std::invalid_argument("a population needs --out DIR (members go in DIR/seed<k>)");
  std::set<uint64_t> distinct(options.seeds.begin(), options.seeds.end());
  if (distinct.size() != options.seeds.size()) throw std::invalid_argument("a population's seeds must be distinct");
  const fs::path dir(options.out_dir);
  if (!options.resume) fs::create_directories(dir);
  if (!fs::is_directory(dir)) throw std::runtime_error(options.out_dir + ": no such population directory to resume");

  const size_t S = options.seeds.size();
  PopulationSummary sum;
  sum.members.resize(S);
  Turns turns(S, options.turn_slice);
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t k = 0; k < S; ++k) {
    sum.members[k].seed = options.seeds[k];
    sum.members[k].dir = (dir / ("seed" + std::to_string(options.seeds[k]))).string();
  }
  turns.run([&](size_t k) {
    MemberResult& r = sum.members[k];
    try {
      config::RunConfig c = config;
      c.run.seed = r.seed;
      TrainOptions opt;
      opt.out_dir = r.dir;
      opt.resume = options.resume ||
                   (options.resume_existing && fs::exists(fs::path(r.dir) / "checkpoints" / "latest.pt"));
      opt.quiet = true;
      opt.stop = options.stop;
      opt.make_env = options.make_env;
      opt.make_agent = [&, k](const config::RunConfig& rc, const envs::Env& env) -> std::unique_ptr<agents::Agent> {
        std::unique_ptr<agents::Agent> inner;
        if (options.make_agent) {
          inner = options.make_agent(rc, env);
        } else {
          try {
            inner = agents::make_agent(rc, env);
          } catch (const std::invalid_argument& e) {
            throw std::runtime_error(e.what());
          }
        }
        return std::make_unique<MemberAgent>(std::move(inner), turns, k);
      };
      r.summary = train(c, opt);
    } catch (const std::exception& e) {
      r.error = e.what();
    } catch (...) {
      r.error = "unknown error";
    }
    if (!options.quiet) {
      std::cout << "[population] seed " << r.seed << ": "
                << (!r.error.empty() ? "failed" : !r.summary.diverged.empty() ? "diverged"
                                              : r.summary.interrupted       ? "stopped"
                                                                            : "finished")
                << std::endl;
    }
  });
  sum.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sum.batched_rounds = turns.batched_rounds();
  sum.sequential_rounds = turns.sequential_rounds();

  nlohmann::json members = nlohmann::json::array();
  for (const MemberResult& m : sum.members) {
    sum.updates += m.summary.updates;
    nlohmann::json j = {{"seed", m.seed}, {"dir", fs::path(m.dir).filename().string()}};
    if (!m.error.empty()) {
      j["state"] = "failed";
      j["error"] = m.error;
    } else if (!m.summary.diverged.empty()) {
      j["state"] = "diverged";
      j["diverged"] = m.summary.diverged;
    } else if (m.summary.interrupted) {
      j["state"] = "stopped";
    } else {
      j["state"] = "finished";
      j["final_running_score"] = m.summary.final_running_score;
    }
    members.push_back(j);
  }
  sum.updates_per_second = sum.wall_seconds > 0 ? static_cast<double>(sum.updates) / sum.wall_seconds : 0.0;
  const nlohmann::json j = {{"seeds", options.seeds},
                            {"members", members},
                            {"wall_seconds", sum.wall_seconds},
                            {"updates_this_invocation", sum.updates},
                            {"updates_per_second", sum.updates_per_second},
                            {"threads", torch::get_num_threads()},
                            {"batched_rounds", sum.batched_rounds},
                            {"sequential_rounds", sum.sequential_rounds}};
  write_file_atomic(dir / "population.json", j.dump(2) + "\n");
  return sum;
}

}  // namespace splinerl::train
