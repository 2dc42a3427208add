// Ornstein-Uhlenbeck exploration noise for DDPG (Uhlenbeck & Ornstein 1930; Lillicrap et
// al. 2016; the paper's Appendix A.3: OU(0, 0.1)), torch-free. One process per action
// dimension, in the actor's [-1, 1] units, with a unit time step:
//   x <- x + theta (mu - x) + sigma N(0, 1).
// Reset to mu at the start of every episode (Algorithm 1 line 3). Normals by Box-Muller
// from the top 53 bits of a std::mt19937_64, so a seed gives the same noise with every
// standard library; the state (x, the engine, a spare normal) saves as text.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace splinerl::agents {

class OrnsteinUhlenbeck {
 public:
  OrnsteinUhlenbeck(int dim = 1, double mu = 0.0, double theta = 0.15, double sigma = 0.1, uint64_t seed = 0)
      : mu_(mu), theta_(theta), sigma_(sigma), x_(dim, mu), rng_(seed) {}
  void reset() { x_.assign(x_.size(), mu_); }
  // The next value of every dimension.
  const std::vector<double>& sample() {
    for (double& x : x_) x += theta_ * (mu_ - x) + sigma_ * normal();
    return x_;
  }
  double sigma() const { return sigma_; }
  const std::vector<double>& state() const { return x_; }

  std::string save() const {
    std::ostringstream o;
    o.precision(17);
    o << x_.size();
    for (double x : x_) o << ' ' << std::hexfloat << x << std::defaultfloat;
    o << ' ' << (has_spare_ ? 1 : 0) << ' ' << std::hexfloat << spare_ << std::defaultfloat << ' ' << rng_;
    return o.str();
  }
  void load(const std::string& text) {
    std::istringstream in(text);
    size_t n = 0;
    in >> n;
    if (!in || n != x_.size()) throw std::runtime_error("OU noise state: wrong dimension");
    std::vector<double> x(n);
    for (auto& v : x) {
      std::string tok;
      in >> tok;
      v = std::strtod(tok.c_str(), nullptr);
    }
    int spare_flag = 0;
    std::string spare_tok;
    in >> spare_flag >> spare_tok;
    std::mt19937_64 r;
    in >> r;
    if (!in) throw std::runtime_error("OU noise state is malformed");
    x_ = x;
    has_spare_ = spare_flag != 0;
    spare_ = std::strtod(spare_tok.c_str(), nullptr);
    rng_ = r;
  }

 private:
  double uniform01() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - uniform01(), u2 = uniform01();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }

  double mu_, theta_, sigma_;
  std::vector<double> x_;
  std::mt19937_64 rng_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace splinerl::agents
