// The extractor's activations, by name, in one torch-free list: the config parser checks
// `agent.activation` against it and nets::Mlp maps the name to its function.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace splinerl::nets {

enum class Activation { Relu, LeakyRelu, Elu, Tanh };

// "leaky_relu" has slope kLeakySlope below 0.
inline constexpr double kLeakySlope = 0.01;
inline constexpr std::array<std::pair<std::string_view, Activation>, 4> kActivations{{
    {"relu", Activation::Relu},
    {"leaky_relu", Activation::LeakyRelu},
    {"elu", Activation::Elu},
    {"tanh", Activation::Tanh},
}};

inline std::optional<Activation> parse_activation(std::string_view name) {
  for (const auto& [n, a] : kActivations)
    if (n == name) return a;
  return std::nullopt;
}

inline std::vector<std::string> activation_names() {
  std::vector<std::string> v;
  for (const auto& [n, a] : kActivations) v.emplace_back(n);
  return v;
}

}  // namespace splinerl::nets
