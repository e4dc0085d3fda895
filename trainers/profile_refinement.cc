#include "trainers/profile_refinement.h"

#include <ATen/ATen.h>
#include <torch/optim/adam.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <utility>

#include "stlgame/error.h"
#include "trainers/rollout.h"

namespace stlgame::trainers {
namespace {

void check_weights(const policies::MixturePolicy& m, const char* who) {
  STLGAME_CHECK(m.stack.count() == static_cast<int64_t>(m.weights.size()) && !m.weights.empty(),
                std::string("one weight per component of the ") + who + " mixture");
  for (const double w : m.weights) {
    STLGAME_CHECK(w > 0 && std::isfinite(w), std::string("the ") + who +
                                                 " mixture's weights must be > 0 (leave "
                                                 "unplayed components out)");
  }
}

at::Tensor long_tensor(const std::vector<int64_t>& v) {
  return at::tensor(at::ArrayRef<int64_t>(v), at::kLong);
}

bool finite_grads(const std::vector<at::Tensor>& params) {
  for (const auto& p : params) {
    if (p.grad().defined() && !at::isfinite(p.grad()).all().item<bool>()) return false;
  }
  return true;
}

// The stack of a's components then b's, in the autograd graph (LstmStack::concat detaches).
policies::LstmStack cat_in_graph(const policies::LstmStack& a, const policies::LstmStack& b) {
  return {at::cat({a.w, b.w}), at::cat({a.b, b.b}), at::cat({a.head_w, b.head_w}),
          at::cat({a.head_b, b.head_b})};
}

[[noreturn]] void diverged(const std::string& what, int epoch) {
  throw UserError("profile refinement diverged: non-finite " + what + " at epoch " +
                  std::to_string(epoch) + "; lower --lr or --temperature");
}

}  // namespace

RefinedProfile refine_profile(const envs::Scenario& scenario, int64_t init,
                              const policies::MixturePolicy& ego,
                              const policies::MixturePolicy& opp, const RefineOptions& options,
                              const std::function<void(const RefineProgress&)>& progress,
                              const policies::LstmStack* ego_exploiter,
                              const policies::LstmStack* opp_exploiter) {
  check_weights(ego, "ego");
  check_weights(opp, "opp");
  STLGAME_CHECK(!options.train_semantics.empty(), "a refinement needs a training semantics");
  STLGAME_CHECK(options.epochs >= 0 && options.exploiter_steps >= 0,
                "epochs and exploiter steps must be >= 0");
  const bool exploiters = options.objective == RefineObjective::kExploitability;
  STLGAME_CHECK(!exploiters || (ego_exploiter && opp_exploiter && ego_exploiter->count() == 1 &&
                                opp_exploiter->count() == 1),
                "the exploitability objective needs one exploiter policy a side");
  const auto topt = at::TensorOptions().dtype(options.dtype);
  const int64_t ke = ego.stack.count(), ko = opp.stack.count(), pairs = ke * ko;

  // Trained leaves, one Adam each: each player's components and (kExploitability) its
  // exploiter, which plays as component ke of the ego's stack and ko of the opponent's.
  auto leaf = [&](const policies::LstmStack& stack) {
    policies::LstmStack t = stack.to(topt).clone();
    t.set_requires_grad(true);
    return t;
  };
  auto adam = [&](const policies::LstmStack& t) {
    return std::make_unique<torch::optim::Adam>(t.parameters(),
                                                torch::optim::AdamOptions(options.lr));
  };
  policies::LstmStack ego_parts = leaf(ego.stack), opp_parts = leaf(opp.stack);
  policies::LstmStack ego_x, opp_x;
  if (exploiters) {
    ego_x = leaf(*ego_exploiter);
    opp_x = leaf(*opp_exploiter);
  }
  const auto ego_adam = adam(ego_parts), opp_adam = adam(opp_parts);
  const auto ego_x_adam = exploiters ? adam(ego_x) : nullptr;
  const auto opp_x_adam = exploiters ? adam(opp_x) : nullptr;

  // Rows 0..pairs-1: every pair of components, (i, j) at i * ko + j, weighted p_i q_j.
  // kExploitability, after them: the ego exploiter against opp component j, weighted q_j,
  // then ego component i against the opp exploiter, weighted p_i.
  std::vector<int64_t> ego_rows, opp_rows, x_ego_rows, x_opp_rows;
  for (int64_t i = 0; i < ke; ++i) {
    for (int64_t j = 0; j < ko; ++j) {
      ego_rows.push_back(i);
      opp_rows.push_back(j);
    }
  }
  for (int64_t j = 0; j < ko; ++j) {
    x_ego_rows.push_back(ke);
    x_opp_rows.push_back(j);
  }
  for (int64_t i = 0; i < ke; ++i) {
    x_ego_rows.push_back(i);
    x_opp_rows.push_back(ko);
  }
  const at::Tensor p = at::tensor(at::ArrayRef<double>(ego.weights), at::kDouble);
  const at::Tensor q = at::tensor(at::ArrayRef<double>(opp.weights), at::kDouble);
  const at::Tensor pair_weight = at::outer(p, q).reshape({pairs}).to(topt);
  const at::Tensor x_weight = at::cat({q, p}).to(topt);
  if (exploiters) {
    ego_rows.insert(ego_rows.end(), x_ego_rows.begin(), x_ego_rows.end());
    opp_rows.insert(opp_rows.end(), x_opp_rows.begin(), x_opp_rows.end());
  }
  const at::Tensor weight = exploiters ? at::cat({pair_weight, x_weight}) : pair_weight;
  const stl::RobustnessOptions hard{stl::Semantics::kHard, 1.0};
  const double per_semantics = 1.0 / static_cast<double>(options.train_semantics.size());

  RefinedProfile out;
  // The rows' hard rollout and the objective J on it: the weighted mean over the training
  // semantics of the rows' robustness (the ego's policies ascend it, the opponent's
  // descend it).
  auto play = [&](const std::vector<int64_t>& er, const std::vector<int64_t>& orows,
                  const at::Tensor& w, int epoch) {
    const policies::LstmStack ego_all = exploiters ? cat_in_graph(ego_parts, ego_x) : ego_parts;
    const policies::LstmStack opp_all = exploiters ? cat_in_graph(opp_parts, opp_x) : opp_parts;
    RolloutResult r =
        rollout(scenario, init, static_cast<int64_t>(er.size()), {&ego_all, long_tensor(er)},
                {&opp_all, long_tensor(orows)}, hard, topt);
    out.simulated_steps += r.simulated_steps;
    at::Tensor objective = at::zeros({}, topt);
    for (const auto& sem : options.train_semantics) {
      const at::Tensor rho = sem.semantics == stl::Semantics::kHard
                                 ? r.robustness.rho
                                 : spec_robustness(scenario, r, sem).rho;
      objective = objective + (rho * w).sum() * per_semantics;
    }
    if (!std::isfinite(objective.item<double>())) diverged("objective", epoch);
    return std::make_pair(std::move(r), objective);
  };
  // One backward pass of -J: the ego's gradients are those of minimising -J (ascending
  // J); the opponent's are then -dJ/d(opp), turned into dJ/d(opp) so that it descends J.
  auto backward = [&](const at::Tensor& objective, int epoch) {
    for (const auto* t : {&ego_parts, &opp_parts, &ego_x, &opp_x}) {
      if (!t->w.defined()) continue;
      for (auto& param : t->parameters()) {
        if (param.grad().defined()) param.mutable_grad().zero_();
      }
    }
    (-objective).backward();
    for (const auto* t : {&opp_parts, &opp_x}) {
      if (!t->w.defined()) continue;
      for (const auto& param : t->parameters()) {
        if (param.grad().defined()) param.mutable_grad().neg_();
      }
    }
    for (const auto* t : {&ego_parts, &opp_parts, &ego_x, &opp_x}) {
      if (t->w.defined() && !finite_grads(t->parameters())) diverged("gradient", epoch);
    }
  };

  for (int epoch = 0;; ++epoch) {
    const bool last = epoch == options.epochs;
    // kExploitability: the exploiters first take their own steps against the components.
    for (int s = 0; exploiters && !last && s < options.exploiter_steps; ++s) {
      const at::Tensor objective = play(x_ego_rows, x_opp_rows, x_weight, epoch).second;
      backward(objective, epoch);
      ego_x_adam->step();
      opp_x_adam->step();
    }
    auto [r, objective] = play(ego_rows, opp_rows, weight, epoch);
    // The components' hard payoff matrix A [ke, ko]: the profile's value and its gap; and
    // what the exploiters gain against it.
    const at::Tensor rho = r.robustness.rho.detach().to(at::kDouble);
    const at::Tensor a = rho.narrow(0, 0, pairs).view({ke, ko});
    const double value = (a * at::outer(p, q)).sum().item<double>();
    if (!std::isfinite(value)) diverged("robustness", epoch);
    out.objective.push_back(objective.item<double>());
    out.value.push_back(value);
    out.gap.push_back(at::mv(a, q).max().item<double>() - at::mv(a.t(), p).min().item<double>());
    if (exploiters) {
      const double gain_ego = (rho.narrow(0, pairs, ko) * q).sum().item<double>() - value;
      const double gain_opp = value - (rho.narrow(0, pairs + ko, ke) * p).sum().item<double>();
      out.exploiters.push_back(gain_ego + gain_opp);
    }
    if (progress) {
      progress(
          {epoch, options.epochs, value, out.gap.back(), exploiters ? out.exploiters.back() : 0.0});
    }
    if (last) break;
    backward(objective, epoch);
    ego_adam->step();
    opp_adam->step();
    if (exploiters) {
      ego_x_adam->step();
      opp_x_adam->step();
    }
  }
  out.ego = ego_parts.clone();  // detached, requires_grad off
  out.opp = opp_parts.clone();
  if (exploiters) {
    out.ego_exploiter = ego_x.clone();
    out.opp_exploiter = opp_x.clone();
  }
  return out;
}

}  // namespace stlgame::trainers
