// Stochastic CartPole (Section 4.1, Appendix A.2): the classic cart-pole of Barto, Sutton
// and Anderson (1983) as in Gym's CartPole-v1, plus the paper's random moves to a
// neighbouring state.
//
// Dynamics (Gym's constants and equations, explicit Euler, one step = tau = 0.02 s):
//   state s = (x, x_dot, theta, theta_dot); action 0 pushes left (-10 N), 1 right (+10 N).
//   gravity 9.8, cart mass 1.0, pole mass 0.1, pole half-length 0.5, force 10.
// Initial state: each of the four components ~ U(-0.05, 0.05).
// Termination: |x| > 2.4 or |theta| > 12 degrees (12 * 2 pi / 360 rad), checked on the
//   next state (after any neighbour move). Reward: +1 for every step taken, including the
//   step that ends the episode (as Gym), so an episode's return is its length.
// Truncation: the step that makes the episode max_steps long (default 500) is truncated
//   unless it also terminated; termination takes precedence when both happen.
//
// "Each transition moves to a neighbouring state with probability 0.05" (Section 4.1) is
// not defined further by the paper. Here: after the Euler step, with probability
// neighbour_prob the next state is replaced by a neighbouring state, namely the next state
// displaced by independent uniform offsets U(-r, r) in each of its four components, with
// r = neighbour_radius (default 0.05, the half-width of the initial-state box, i.e. a
// displacement of the same size as the initial state's spread around upright). With
// probability 1 - neighbour_prob the classic deterministic next state is kept; with
// neighbour_prob = 0 the task is exactly classic cart-pole. Every step draws one uniform
// to decide, and four more when it moves.
//
// Observation: (x, x_dot, theta, theta_dot) as doubles, unscaled.
// Random numbers: one std::mt19937_64 per env, uniforms from its top 53 bits (portable);
// save_state/load_state capture the engine, the state, the step counter and episode flags.
#pragma once

#include <array>
#include <cstdint>
#include <random>
#include <string>

#include "splinerl/envs/env.h"

namespace splinerl::envs {

struct CartPoleOptions {
  double neighbour_prob = 0.05;    // probability that a transition moves to a neighbour, [0, 1]
  double neighbour_radius = 0.05;  // half-width of the neighbour displacement per component, >= 0
  int max_steps = 500;             // time limit in steps (truncation), >= 1
};

// Converts registry options ("neighbour_prob", "neighbour_radius", "max_steps") to the
// struct and validates them; raises EnvError naming the option and its allowed range.
CartPoleOptions cartpole_options(const EnvOptions& options);
// The registry defaults of CartPoleOptions.
EnvOptions cartpole_default_options();

class CartPole final : public Env {
 public:
  // Gym's constants.
  static constexpr double kGravity = 9.8;
  static constexpr double kMassCart = 1.0;
  static constexpr double kMassPole = 0.1;
  static constexpr double kLength = 0.5;  // half the pole's length
  static constexpr double kForceMag = 10.0;
  static constexpr double kTau = 0.02;    // seconds per step
  static constexpr double kThetaThreshold = 12.0 * 2.0 * 3.141592653589793 / 360.0;
  static constexpr double kXThreshold = 2.4;
  static constexpr double kInitHalfWidth = 0.05;

  using State = std::array<double, 4>;  // x, x_dot, theta, theta_dot

  // Validates options (EnvError naming the bad one). The engine starts seeded with 0.
  explicit CartPole(const CartPoleOptions& options = {});

  std::string name() const override { return "CartPole"; }
  int observation_size() const override { return 4; }
  ActionSpace action_space() const override;
  void seed(std::uint64_t seed) override;
  Observation reset() override;
  // Raises EnvError on a bad action, before reset() and after the episode has ended.
  StepResult step(const Action& action) override;
  std::string save_state() const override;
  void load_state(const std::string& state) override;
  std::optional<std::pair<double, double>> reward_range() const override { return std::make_pair(1.0, 1.0); }

  // The classic deterministic Euler step from `s` under `action` (0 or 1): no noise.
  static State dynamics(const State& s, int action);
  // True when `s` is outside the thresholds (|x| > 2.4 or |theta| > 12 degrees).
  static bool out_of_bounds(const State& s);

  const State& state() const { return state_; }
  int steps() const { return steps_; }
  const CartPoleOptions& options() const { return options_; }
  // Number of steps so far in this episode whose transition moved to a neighbour.
  int neighbour_moves() const { return neighbour_moves_; }

 private:
  CartPoleOptions options_;
  std::mt19937_64 rng_;
  State state_{};
  int steps_ = 0;
  int neighbour_moves_ = 0;
  bool started_ = false;  // reset() has been called
  bool done_ = false;     // the current episode has ended
};

}  // namespace splinerl::envs
