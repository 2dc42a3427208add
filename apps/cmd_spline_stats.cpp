// `splinerl spline-stats --run DIR`: for an SPL run (DQN, or a DDPG or SAC critic), the
// shape of the learned splines and the size of their gradients at states from the run's
// own replay buffer (the states its updates were made on), one CSV row per (state, action)
// on stdout:
//   state,action,alpha,range,beta,min_width,max_height,tail_height,max_slope,q_first,q_last,
//   mean,jac_width,jac_height,jac_derivative,jac_alpha,jac_beta
// action: the action's index (DQN: every action of each state); for DDPG and SAC two rows
// per state: "replay", the action stored with the state (the behaviour policy's), and
// "policy", the evaluation policy's action at the state (what the actor climbs to).
// range: the total height q(1) - q(0) (Eq. 13: exp(alpha), or the head's scale map);
// min_width, max_height: the narrowest bin's width and the tallest bin's normalized
// height; tail_height: the normalized height of the first and last bins together (what
// lies outside every training fraction when they are narrow); max_slope: the largest
// normalized secant slope g_k = h_k / w_k of Eq. 11; q_first, q_last: the quantiles at the
// first and last training fractions; mean: the exact mean. jac_*: the Frobenius norm of
// the Jacobian of the N training quantiles with respect to each group of the head's
// packed outputs (K width logits, K height logits, K - 1 derivative logits, alpha, beta),
// computed by the spline's own backward kernel. Closing lines on stderr give medians (per
// action kind for DDPG and SAC).
// --states picks that many transitions evenly from the stored ones (latest.pt's buffer).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "splinerl/common/strings.h"
#include "splinerl/agents/agent.h"
#include "splinerl/distributions/spline.h"
#include "splinerl/heads/head.h"
#include "splinerl/replay/replay.h"
#include "splinerl/train/trainer.h"

namespace {

namespace sd = splinerl::distributions;

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

splinerl::cli::RegisterCommand reg({"spline-stats", "Print an SPL run's spline shapes and gradient sizes as CSV",
                                    [](CLI::App& sub) {
  auto run = std::make_shared<std::string>();
  auto checkpoint = std::make_shared<std::string>("latest");
  auto states_wanted = std::make_shared<int64_t>(256);
  sub.add_option("--run", *run, "Run directory (head.kind = \"spl\")")->required();
  sub.add_option("--checkpoint", *checkpoint, "The network to inspect: latest, or best")
      ->check(CLI::IsMember({"latest", "best"}))
      ->capture_default_str();
  sub.add_option("--states", *states_wanted, "Transitions taken evenly from the replay buffer")
      ->check(splinerl::cli::at_least(1))
      ->capture_default_str();
  return [=]() -> int {
    using namespace splinerl;
    train::LoadedRun r = train::load_run(*run, *checkpoint);
    const auto& cfg = r.config;
    if (cfg.head.kind != "spl") {
      throw std::runtime_error("spline-stats: run " + *run + " has head.kind = \"" + cfg.head.kind + "\", not spl");
    }
    // States (and their stored actions): the replay buffer of latest.pt, the whole state a
    // resume would continue from (best.pt keeps only the policy).
    replay::Batch states;
    {
      train::LoadedRun whole = train::load_run_state(*run);
      if (whole.agent->replay_buffer().size() == 0) {
        throw std::runtime_error("spline-stats: the replay buffer of " + *run + " is empty");
      }
      states = whole.agent->replay_buffer().evenly(*states_wanted);
    }
    const int64_t S = states.obs.size(0);
    const bool discrete = r.agent->action_space().discrete();
    const int64_t K = cfg.head.num_bins, N = cfg.head.num_quantiles, P = 3 * K + 1;
    // The packed spline parameters of every row: [S x A, P] (DQN) or [2 S, P] (the stored
    // actions' rows, then the policy's).
    std::vector<std::string> action_names;
    torch::Tensor v;
    {
      torch::NoGradGuard ng;
      std::vector<torch::Tensor> parts;
      for (int pass = 0; pass < (discrete ? 1 : 2); ++pass) {
        const auto view = r.agent->critic_view(states.obs, discrete || pass == 1 ? torch::Tensor() : states.actions);
        auto* spline = dynamic_cast<heads::SplineView*>(view.head.get());
        if (!spline) throw std::runtime_error("spline-stats: the run's head does not show its spline");
        parts.push_back(spline->spline_parameters(view.features).reshape({-1, P}).to(torch::kFloat64));
      }
      v = torch::cat(parts, 0);
    }
    const int64_t A = discrete ? v.size(0) / S : 1, rows = v.size(0);
    for (int64_t row = 0; row < rows; ++row) {
      action_names.push_back(discrete ? std::to_string(row % A) : row < S ? "replay" : "policy");
    }
    const torch::Tensor tau = heads::uniform_taus(N, v.options());
    // The options the head computes with (what the task filled in included).
    const sd::SplineOptions o = [&] {
      const auto view = r.agent->critic_view(states.obs.narrow(0, 0, 1), torch::Tensor());
      return dynamic_cast<heads::SplineView*>(view.head.get())->spline_options();
    }();
    sd::SplineQuery q;
    q.slopes = false;
    torch::Tensor leaf = v.clone().requires_grad_(true);
    sd::SplineQuantiles s = sd::spline_quantiles_packed(leaf, tau, o, q);
    // Jacobian rows: one backward per training fraction (rows are independent).
    torch::Tensor jac = torch::zeros({rows, N, P}, v.options());
    for (int64_t i = 0; i < N; ++i) {
      torch::Tensor g = torch::autograd::grad({s.quantiles.select(-1, i).sum()}, {leaf}, {}, /*retain_graph=*/true)[0];
      jac.select(1, i).copy_(g);
    }
    auto group = [&](int64_t from, int64_t n) { return jac.narrow(2, from, n).pow(2).sum({1, 2}).sqrt(); };
    const torch::Tensor jw = group(0, K), jh = group(K, K), jd = group(2 * K, K - 1), ja = group(3 * K - 1, 1),
                        jb = group(3 * K, 1);
    const torch::Tensor x = s.x.detach(), y = s.y.detach();
    const torch::Tensor alpha = v.select(1, 3 * K - 1), beta = v.select(1, 3 * K);
    const torch::Tensor range = y.select(1, K) - y.select(1, 0);
    const torch::Tensor w = x.narrow(1, 1, K) - x.narrow(1, 0, K);
    const torch::Tensor h = (y.narrow(1, 1, K) - y.narrow(1, 0, K)) / range.unsqueeze(1);
    const torch::Tensor slope = h / w;

    std::printf(
        "state,action,alpha,range,beta,min_width,max_height,tail_height,max_slope,q_first,q_last,mean,"
        "jac_width,jac_height,jac_derivative,jac_alpha,jac_beta\n");
    // Medians per kind of action ("all" for DQN).
    struct Medians {
      std::vector<double> alpha, range, slope, jw, jh, jd, ja, mean;
    };
    std::map<std::string, Medians> by_kind;
    for (int64_t row = 0; row < rows; ++row) {
      auto at = [&](const torch::Tensor& t) { return t[row].item<double>(); };
      const double vals[] = {at(alpha),
                             at(range),
                             at(beta),
                             w[row].min().item<double>(),
                             h[row].max().item<double>(),
                             (h[row][0] + h[row][K - 1]).item<double>(),
                             slope[row].max().item<double>(),
                             s.quantiles[row][0].item<double>(),
                             s.quantiles[row][N - 1].item<double>(),
                             s.mean[row].item<double>(),
                             at(jw),
                             at(jh),
                             at(jd),
                             at(ja),
                             at(jb)};
      const int64_t state = discrete ? row / A : row % S;
      std::printf("%lld,%s", static_cast<long long>(state), action_names[static_cast<size_t>(row)].c_str());
      for (double x : vals) std::printf(",%.6g", x);
      std::printf("\n");
      Medians& m = by_kind[discrete ? std::string("all") : action_names[static_cast<size_t>(row)]];
      m.alpha.push_back(vals[0]);
      m.range.push_back(vals[1]);
      m.slope.push_back(vals[6]);
      m.mean.push_back(vals[9]);
      m.jw.push_back(vals[10]);
      m.jh.push_back(vals[11]);
      m.jd.push_back(vals[12]);
      m.ja.push_back(vals[13]);
    }
    for (const auto& [kind, m] : by_kind) {
      std::fprintf(stderr,
                   "spline-stats %s (%s, episode %lld): %s actions, medians over %lld rows: alpha %.4g, range %.4g, "
                   "mean %.4g, max slope %.4g, |J| width %.4g, height %.4g, derivative %.4g, alpha %.4g, beta %.4g\n",
                   run->c_str(), checkpoint->c_str(), static_cast<long long>(r.episode), kind.c_str(),
                   static_cast<long long>(m.range.size()), median(m.alpha), median(m.range), median(m.mean),
                   median(m.slope), median(m.jw), median(m.jh), median(m.jd), median(m.ja), std::sqrt(static_cast<double>(N)));
    }
    return 0;
  };
}});

}  // namespace
