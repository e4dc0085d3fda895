// The interface a two-player game implements: sizes, action bounds, a batched
// differentiable step, and the named signals a spec can read.
//
// Both players' states are [B, n] and actions [B, m] (batch first). step() must be built
// from differentiable tensor ops: the gradient BR backpropagates through it into both
// players' actions. A new game implements this class and registers a factory under a
// name of its own (register_game) before a scenario that names it is read; scenario files
// then refer to that name (`game: NAME`), and the spec may read its signals. (The built-in
// names, vehicles and drones, are registered at the first scenario read and would replace
// a factory of the same name.) A program of your own calls register_game from its main
// (tests/game_test.cc, `AGameRegisteredByTheUser...`, does it from a test); for the
// `stlgame` executable, add the call to register_builtin_games in envs/games.cc, where the
// vehicles and drones factories are.
#pragma once

#include <ATen/core/Tensor.h>

#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "stlgame/stl/robustness.h"

namespace YAML {
class Node;
}

namespace stlgame::envs {

class Game {
 public:
  virtual ~Game() = default;

  virtual std::string name() const = 0;
  virtual int64_t state_dim() const = 0;   // n, per player
  virtual int64_t action_dim() const = 0;  // m, per player
  virtual double dt() const = 0;           // seconds per step

  // Names of the state components, e.g. {"x", "y", "delta", "v", "psi"}. The signals of a
  // trajectory are "ego_<name>" and "opp_<name>".
  virtual std::vector<std::string> state_names() const = 0;

  // (s_ego [B, n], s_opp [B, n], a_ego [B, m], a_opp [B, m]) -> (s_ego', s_opp').
  virtual std::pair<at::Tensor, at::Tensor> step(const at::Tensor& s_ego, const at::Tensor& s_opp,
                                                 const at::Tensor& a_ego,
                                                 const at::Tensor& a_opp) const = 0;

  // Indices of the planar/3-D position inside the state (for plots and distance).
  virtual std::vector<int64_t> position_indices() const = 0;

  // Signals "ego_<name>", "opp_<name>" of trajectories [B, T, n] as [B, T] tensors.
  stl::SignalMap signals(const at::Tensor& ego_traj, const at::Tensor& opp_traj) const;
  std::vector<std::string> signal_names() const;
};

// Builds a game from the `params` mapping of a scenario file (may be null) and dt. The
// factory throws UserError naming a bad or unknown parameter.
using GameFactory = std::function<std::unique_ptr<Game>(const YAML::Node& params, double dt)>;
void register_game(const std::string& name, GameFactory factory);
std::unique_ptr<Game> make_game(const std::string& name, const YAML::Node& params, double dt);
std::vector<std::string> registered_games();

}  // namespace stlgame::envs
