// Stochastic Windy Gridworld (Section 3.3, Appendix A.1), after Sutton & Barto (2018),
// Example 6.5, with the paper's random moves.
//
// Exact semantics:
// - Grid: 7 rows x 10 columns. Cells are (row, col); row 0 is the top (north) row, col 0
//   the left (west) column. Start (3, 0), goal (3, 7).
// - Wind: an upward (northward, toward row 0) push per column, 0 0 0 1 1 1 2 2 1 0 for
//   columns 0..9. The strength is that of the column the agent is in BEFORE the move (as
//   in Sutton & Barto).
// - Actions: 0 up (row - 1), 1 down (row + 1), 2 left (col - 1), 3 right (col + 1).
// - A windy move from (r, c) in direction (dr, dc) lands on
//     (clip(r + dr - wind[c], 0, 6), clip(c + dc, 0, 9)):
//   move and wind are added, then the result is clipped to the grid once (the widely used
//   reference implementation of Sutton & Barto's example). Moving into an edge leaves
//   that coordinate unchanged; the wind can still push along the other.
// - Stochasticity: with probability random_prob (default 0.1) the agent moves instead in
//   a direction drawn uniformly from all four (the chosen one included) and the wind does
//   not act on that step (the move is clipped to the grid); otherwise, with probability
//   1 - random_prob, it makes the chosen move with the wind. So the chosen windy move has
//   probability 1 - random_prob and each wind-free move random_prob / 4 (outcomes that
//   land on the same cell add up; windy_transitions lists them merged).
// - Reward -1 on every step, the one that reaches the goal included; reaching the goal
//   terminates the episode (gamma = 1, so a return is minus the number of steps).
// - Time limit: the step that makes the episode max_steps long (default 1000) is truncated
//   unless it reached the goal. The optimal policy needs about 17 steps on average and
//   essentially never 1000 (the exact return distribution puts no visible mass there), so
//   the limit does not change the distributions the study measures; it only bounds
//   episodes of an early, poorly trained greedy policy that pushes into a wall.
// - Observation: the coordinates (row, col) as doubles, raw integers by default; with
//   normalize_obs = 1 they are scaled to [0, 1] as (row / 6, col / 9).
// - Random numbers: one std::mt19937_64; each step draws one uniform to decide whether the
//   move is random and, only when it is, one uniform integer for the direction.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "splinerl/envs/env.h"

namespace splinerl::envs {

// A cell of the grid; row 0 is the top (north) row.
struct GridCell {
  int row = 0;
  int col = 0;
  bool operator==(const GridCell& o) const { return row == o.row && col == o.col; }
  bool operator!=(const GridCell& o) const { return !(*this == o); }
};

struct WindyGridworldOptions {
  double random_prob = 0.1;    // probability of a random wind-free move, [0, 1]
  int max_steps = 1000;        // time limit in steps (truncation), >= 1
  bool normalize_obs = false;  // observation (row / 6, col / 9) instead of (row, col)
};

// Converts registry options ("random_prob", "max_steps", "normalize_obs" in {0, 1}) to the
// struct and validates them; raises EnvError naming the option and its allowed range.
WindyGridworldOptions windy_gridworld_options(const EnvOptions& options);
// The registry defaults of WindyGridworldOptions.
EnvOptions windy_gridworld_default_options();

// ---- Geometry and the exact transition model (no randomness) -------------------------
namespace windy {

constexpr int kRows = 7;
constexpr int kCols = 10;
constexpr int kNumCells = kRows * kCols;
constexpr int kNumActions = 4;
constexpr int kUp = 0, kDown = 1, kLeft = 2, kRight = 3;
constexpr GridCell kStart{3, 0};
constexpr GridCell kGoal{3, 7};

// Upward wind strength of column `col` (0 0 0 1 1 1 2 2 1 0).
int wind(int col);
// True when the cell lies on the grid.
bool in_grid(GridCell c);
// Row-major index row * 10 + col, in [0, 70); raises std::invalid_argument off the grid.
int cell_index(GridCell c);
// Inverse of cell_index; raises std::invalid_argument outside [0, 70).
GridCell cell_at(int index);
// Where a move in `direction` (0..3) from `from` lands, with or without the wind of
// from's column, clipped to the grid (see the header comment).
GridCell move(GridCell from, int direction, bool with_wind);

// One outcome of a (state, action) pair of the exact model.
struct Transition {
  GridCell next;
  double prob = 0.0;
  double reward = 0.0;
  bool terminal = false;  // next is the goal
};

// Every outcome of taking `action` in `from`, merged by next cell (probabilities > 0,
// summing to 1), in order of first appearance: the windy move, then up, down, left, right.
// Reward -1 each. The goal is absorbing: from it every action gives {goal, 1, 0, true}.
// Raises std::invalid_argument for a cell off the grid, an action outside 0..3 or
// random_prob outside [0, 1].
std::vector<Transition> transitions(GridCell from, int action, double random_prob);

}  // namespace windy

class WindyGridworld final : public Env {
 public:
  // Validates options (EnvError naming the bad one). The engine starts seeded with 0.
  explicit WindyGridworld(const WindyGridworldOptions& options = {});

  std::string name() const override { return "WindyGridworld"; }
  int observation_size() const override { return 2; }
  ActionSpace action_space() const override;
  void seed(std::uint64_t seed) override;
  // Starts an episode at the start cell (3, 0).
  Observation reset() override;
  // Raises EnvError on a bad action, before reset() and after the episode has ended.
  StepResult step(const Action& action) override;
  std::string save_state() const override;
  void load_state(const std::string& state) override;
  std::optional<std::pair<double, double>> reward_range() const override { return std::make_pair(-1.0, -1.0); }

  // Starts an episode at any non-goal cell (Monte-Carlo rollouts from a state); raises
  // EnvError for the goal or a cell off the grid.
  Observation reset_to(GridCell cell);
  // The observation of a cell under these options.
  Observation observe(GridCell cell) const;

  GridCell cell() const { return cell_; }
  int steps() const { return steps_; }
  const WindyGridworldOptions& options() const { return options_; }

 private:
  WindyGridworldOptions options_;
  std::mt19937_64 rng_;
  GridCell cell_ = windy::kStart;
  int steps_ = 0;
  bool started_ = false;
  bool done_ = false;
};

}  // namespace splinerl::envs
