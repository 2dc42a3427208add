// `splinerl spline-stats --run DIR`: for an SPL run, the shape of the learned splines and
// the size of their gradients at states from the run's own replay buffer (the states its
// updates were made on), one CSV row per (state, action) on stdout:
//   state,action,alpha,range,beta,min_width,max_height,tail_height,max_slope,q_first,q_last,
//   mean,jac_width,jac_height,jac_derivative,jac_alpha,jac_beta
// range = exp(alpha) (or softplus(alpha)), the total height q(1) - q(0) (Eq. 13);
// min_width, max_height: the narrowest bin's width and the tallest bin's normalized
// height; tail_height: the normalized height of the first and last bins together (what
// lies outside every training fraction when they are narrow); max_slope: the largest
// normalized secant slope g_k = h_k / w_k of Eq. 11; q_first, q_last: the quantiles at the
// first and last training fractions; mean: the exact mean. jac_*: the Frobenius norm of
// the Jacobian of the N training quantiles with respect to each group of the head's
// packed outputs (K width logits, K height logits, K - 1 derivative logits, alpha, beta),
// computed by the spline's own backward kernel. A closing line on stderr gives medians.
// --states picks that many transitions evenly from the stored ones (latest.pt's buffer).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "splinerl/common/strings.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/distributions/spline.h"
#include "splinerl/heads/head.h"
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
  auto states = std::make_shared<int64_t>(256);
  sub.add_option("--run", *run, "Run directory (head.kind = \"spl\")")->required();
  sub.add_option("--checkpoint", *checkpoint, "The network to inspect: latest, or best")
      ->check(CLI::IsMember({"latest", "best"}))
      ->capture_default_str();
  sub.add_option("--states", *states, "Transitions taken evenly from the replay buffer")
      ->check(splinerl::cli::at_least(1))
      ->capture_default_str();
  return [=]() -> int {
    using namespace splinerl;
    train::LoadedRun r = train::load_run(*run, *checkpoint);
    const auto& cfg = r.config;
    if (cfg.head.kind != "spl") {
      throw std::runtime_error("spline-stats: run " + *run + " has head.kind = \"" + cfg.head.kind + "\", not spl");
    }
    // States: the replay buffer of latest.pt (best.pt keeps only the policy).
    torch::Tensor obs;
    {
      const std::string file = *run + "/checkpoints/latest.pt";
      torch::serialize::InputArchive ar, agent_ar, rep;
      splinerl::train::read_checkpoint(file, ar);  // its refusals name the file already
      try {
        ar.read("agent", agent_ar);
        agent_ar.read("replay", rep);
        rep.read("obs", obs);
      } catch (const std::exception& e) {  // c10::Error or TorchScript's ErrorReport
        throw std::runtime_error("spline-stats: cannot read the replay buffer of " + file + ": " +
                                 splinerl::first_line(e.what()));
      }
    }
    const int64_t stored = obs.size(0), S = std::min(*states, stored);
    if (stored == 0) throw std::runtime_error("spline-stats: the replay buffer of " + *run + " is empty");
    obs = obs.index_select(0, torch::linspace(0, static_cast<double>(stored - 1), S).round().to(torch::kLong));

    auto* dqn = dynamic_cast<agents::DqnAgent*>(r.agent.get());
    if (!dqn) throw std::runtime_error("spline-stats: run " + *run + " is not a DQN run (run.agent = " + cfg.run.agent + ")");
    auto& net = dqn->online();
    auto lin = std::dynamic_pointer_cast<torch::nn::LinearImpl>(net->head->named_children()["out"]);
    if (!lin) throw std::runtime_error("spline-stats: the SPL head has no 'out' layer");
    const int64_t A = dqn->num_actions(), K = cfg.head.num_bins, N = cfg.head.num_quantiles, P = 3 * K + 1;
    torch::Tensor v;
    {
      torch::NoGradGuard ng;
      v = lin->forward(net->features(obs.to(torch::kFloat32))).view({S * A, P}).to(torch::kFloat64);
    }
    const torch::Tensor tau = heads::uniform_taus(N, v.options());
    const sd::SplineOptions& o = cfg.head.spline;
    sd::SplineQuery q;
    q.slopes = false;
    torch::Tensor leaf = v.clone().requires_grad_(true);
    sd::SplineQuantiles s = sd::spline_quantiles_packed(leaf, tau, o, q);
    // Jacobian rows: one backward per training fraction (rows are independent).
    torch::Tensor jac = torch::zeros({S * A, N, P}, v.options());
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
    std::vector<double> m_range, m_slope, m_jw, m_jh, m_jd, m_ja;
    for (int64_t row = 0; row < S * A; ++row) {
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
      std::printf("%lld,%lld", static_cast<long long>(row / A), static_cast<long long>(row % A));
      for (double x : vals) std::printf(",%.6g", x);
      std::printf("\n");
      m_range.push_back(vals[1]);
      m_slope.push_back(vals[6]);
      m_jw.push_back(vals[10]);
      m_jh.push_back(vals[11]);
      m_jd.push_back(vals[12]);
      m_ja.push_back(vals[13]);
    }
    std::fprintf(stderr,
                 "spline-stats %s (%s, episode %lld): medians over %lld rows: range %.4g, max slope %.4g, |J| width "
                 "%.4g, height %.4g, derivative %.4g, alpha %.4g, beta %.4g\n",
                 run->c_str(), checkpoint->c_str(), static_cast<long long>(r.episode),
                 static_cast<long long>(S * A), median(m_range), median(m_slope), median(m_jw), median(m_jh),
                 median(m_jd), median(m_ja), std::sqrt(static_cast<double>(N)));
    return 0;
  };
}});

}  // namespace
