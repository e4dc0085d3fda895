#include "policies/lstm_policy.h"

#include <ATen/ATen.h>
#include <ATen/Dispatch.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/serialize.h>

#include <cmath>
#include <cstdio>
#include <tuple>

#include "policies/lstm_cell_kernels.h"
#include "stlgame/error.h"
#include "stlgame/fused.h"

namespace stlgame::policies {
namespace {

// ---------------------------------------------------------------------------------
// The fused LSTM cell: one autograd node instead of the 10 ops (and 10 backward nodes) of
// chunk / sigmoid / tanh / mul / add. The loops are in policies/lstm_cell_kernels.cc.

class LstmCellFunction : public torch::autograd::Function<LstmCellFunction> {
 public:
  static torch::autograd::variable_list forward(torch::autograd::AutogradContext* ctx,
                                                const at::Tensor& gates_in,
                                                const at::Tensor& c_in) {
    const at::Tensor gates = gates_in.contiguous(), c = c_in.contiguous();
    const int64_t n = c.size(0), hidden = c.size(1);
    at::Tensor act = at::empty_like(gates), c_next = at::empty_like(c), tanh_c = at::empty_like(c),
               h_next = at::empty_like(c);
    AT_DISPATCH_FLOATING_TYPES(gates.scalar_type(), "lstm_cell_forward", [&] {
      kernels::lstm_cell_forward(gates.data_ptr<scalar_t>(), c.data_ptr<scalar_t>(), n, hidden,
                                 act.data_ptr<scalar_t>(), c_next.data_ptr<scalar_t>(),
                                 tanh_c.data_ptr<scalar_t>(), h_next.data_ptr<scalar_t>());
    });
    ctx->save_for_backward({act, c, tanh_c});
    return {h_next, c_next};
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    TORCH_CHECK(!at::GradMode::is_enabled(), "the fused LSTM cell has no double backward");
    const auto saved = ctx->get_saved_variables();
    const at::Tensor &act = saved[0], &c = saved[1], &tanh_c = saved[2];
    // An output no gradient reached (the last step's c) comes as an undefined tensor.
    const at::Tensor dh = grads[0].defined() ? grads[0].contiguous() : at::zeros_like(c);
    const at::Tensor dc_next = grads[1].defined() ? grads[1].contiguous() : at::zeros_like(c);
    const int64_t n = c.size(0), hidden = c.size(1);
    at::Tensor dgates = at::empty_like(act), dc = at::empty_like(c);
    AT_DISPATCH_FLOATING_TYPES(act.scalar_type(), "lstm_cell_backward", [&] {
      kernels::lstm_cell_backward(act.data_ptr<scalar_t>(), c.data_ptr<scalar_t>(),
                                  tanh_c.data_ptr<scalar_t>(), dh.data_ptr<scalar_t>(),
                                  dc_next.data_ptr<scalar_t>(), n, hidden,
                                  dgates.data_ptr<scalar_t>(), dc.data_ptr<scalar_t>());
    });
    return {dgates, dc};
  }
};

}  // namespace

std::pair<at::Tensor, at::Tensor> lstm_cell(const at::Tensor& gates, const at::Tensor& c) {
  const bool fused = !tensor_op_fallback_forced() && gates.device().is_cpu() &&
                     gates.layout() == at::kStrided &&
                     (gates.scalar_type() == at::kFloat || gates.scalar_type() == at::kDouble) &&
                     c.scalar_type() == gates.scalar_type();
  if (fused) {
    auto out = LstmCellFunction::apply(gates, c);
    return {out[0], out[1]};
  }
  const auto g = gates.chunk(4, 1);
  const at::Tensor c_next = at::sigmoid(g[1]) * c + at::sigmoid(g[0]) * at::tanh(g[2]);
  return {at::sigmoid(g[3]) * at::tanh(c_next), c_next};
}

LstmShape LstmStack::shape() const {
  LstmShape s;
  s.hidden = head_w.size(2);
  s.action_dim = head_w.size(1);
  s.obs_dim = w.size(2) - s.hidden;
  return s;
}

LstmStack LstmStack::random(int64_t count, const LstmShape& shape, at::Generator& gen,
                            at::TensorOptions options) {
  const int64_t h = shape.hidden;
  const double bound = 1.0 / std::sqrt(static_cast<double>(h));
  auto uniform = [&](at::IntArrayRef size) {
    at::Tensor t = at::empty(size, at::TensorOptions().dtype(at::kDouble));
    t.uniform_(-bound, bound, gen);
    return t.to(options);
  };
  LstmStack s;
  s.w = uniform({count, 4 * h, shape.obs_dim + h});
  s.b = uniform({count, 4 * h});
  s.head_w = uniform({count, shape.action_dim, h});
  s.head_b = uniform({count, shape.action_dim});
  return s;
}

LstmStack LstmStack::slice(int64_t first, int64_t n) const {
  return {w.narrow(0, first, n), b.narrow(0, first, n), head_w.narrow(0, first, n),
          head_b.narrow(0, first, n)};
}

LstmStack LstmStack::clone() const {
  return {w.detach().clone(), b.detach().clone(), head_w.detach().clone(), head_b.detach().clone()};
}

LstmStack LstmStack::concat(const std::vector<LstmStack>& parts) {
  STLGAME_CHECK(!parts.empty(), "concat of no stacks");
  std::vector<at::Tensor> w, b, hw, hb;
  for (const auto& p : parts) {
    w.push_back(p.w.detach());
    b.push_back(p.b.detach());
    hw.push_back(p.head_w.detach());
    hb.push_back(p.head_b.detach());
  }
  return {at::cat(w, 0), at::cat(b, 0), at::cat(hw, 0), at::cat(hb, 0)};
}

LstmStack LstmStack::to(at::TensorOptions options) const {
  return {w.to(options), b.to(options), head_w.to(options), head_b.to(options)};
}

void LstmStack::set_requires_grad(bool on) {
  for (at::Tensor* t : {&w, &b, &head_w, &head_b}) t->requires_grad_(on);
}

void LstmStack::save(const std::string& path) const {
  const std::string tmp = path + ".tmp";
  try {
    std::vector<at::Tensor> tensors;
    for (const auto& t : parameters()) tensors.push_back(t.detach().to(at::kCPU));
    torch::save(tensors, tmp);
  } catch (const c10::Error& e) {
    std::remove(tmp.c_str());
    throw UserError("cannot write checkpoint '" + tmp + "'");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw UserError("cannot rename checkpoint '" + tmp + "' to '" + path + "'");
  }
}

LstmStack LstmStack::load(const std::string& path, at::TensorOptions options) {
  std::vector<at::Tensor> tensors;
  try {
    torch::load(tensors, path);
  } catch (const c10::Error&) {
    throw UserError("cannot read policy checkpoint '" + path +
                    "' (missing or not an stlgame "
                    "checkpoint)");
  }
  if (tensors.size() != 4 || tensors[0].dim() != 3 || tensors[1].dim() != 2 ||
      tensors[2].dim() != 3 || tensors[3].dim() != 2 ||
      tensors[0].size(1) != 4 * tensors[2].size(2)) {
    throw UserError("policy checkpoint '" + path + "' does not hold an LSTM stack");
  }
  return LstmStack{tensors[0], tensors[1], tensors[2], tensors[3]}.to(options);
}

LstmEpisode::LstmEpisode(const LstmStack& stack, const at::Tensor& rows, bool tiled, int64_t batch,
                         const at::Tensor& action_low, const at::Tensor& action_high,
                         const at::Tensor& obs_scale)
    : count_(stack.count()) {
  STLGAME_CHECK(!(tiled && rows.defined()), "tiled is a layout without explicit rows");
  if (!rows.defined() && count_ == 1) {
    mode_ = Mode::kShared;
    w_ = stack.w.select(0, 0).t();  // [in, 4H]
    b_ = stack.b.select(0, 0);
    hw_ = stack.head_w.select(0, 0).t();  // [H, m]
    hb_ = stack.head_b.select(0, 0);
  } else if (!rows.defined()) {
    STLGAME_CHECK(batch % count_ == 0, "blocks need B to be a multiple of the components");
    mode_ = tiled ? Mode::kTiles : Mode::kBlocks;
    w_ = stack.w.transpose(1, 2);        // [K, in, 4H]
    b_ = stack.b.unsqueeze(1);           // [K, 1, 4H]
    hw_ = stack.head_w.transpose(1, 2);  // [K, H, m]
    hb_ = stack.head_b.unsqueeze(1);     // [K, 1, m]
  } else {
    STLGAME_CHECK(rows.size(0) == batch, "one component per row");
    mode_ = Mode::kPerRow;
    w_ = stack.w.index_select(0, rows);        // [B, 4H, in]
    b_ = stack.b.index_select(0, rows);        // [B, 4H]
    hw_ = stack.head_w.index_select(0, rows);  // [B, m, H]
    hb_ = stack.head_b.index_select(0, rows);  // [B, m]
  }
  const int64_t hidden = stack.head_w.size(2);
  h_ = at::zeros({batch, hidden}, stack.w.options().requires_grad(false));
  c_ = at::zeros({batch, hidden}, stack.w.options().requires_grad(false));
  mid_ = (action_high + action_low) * 0.5;
  half_ = (action_high - action_low) * 0.5;
  inv_scale_ = 1.0 / obs_scale;
}

at::Tensor LstmEpisode::linear(const at::Tensor& x, const at::Tensor& w,
                               const at::Tensor& b) const {
  switch (mode_) {
    case Mode::kShared:
      return at::addmm(b, x, w);
    case Mode::kBlocks: {
      const int64_t batch = x.size(0);
      return at::baddbmm(b, x.view({count_, batch / count_, x.size(1)}), w).view({batch, -1});
    }
    case Mode::kTiles: {
      // Row i = r * K + c plays component c: [R, K, in] -> [K, R, in], one GEMM each.
      const int64_t batch = x.size(0);
      const at::Tensor xt = x.view({batch / count_, count_, x.size(1)}).transpose(0, 1);
      return at::baddbmm(b, xt, w).transpose(0, 1).reshape({batch, -1});
    }
    case Mode::kPerRow:
      // A broadcast multiply and a sum are vectorised kernels over the whole batch, where
      // bmm would run one tiny GEMM per row, forward and backward.
      return (w * x.unsqueeze(1)).sum(2) + b;
  }
  return x;
}

at::Tensor LstmEpisode::pre_squash(const at::Tensor& obs) {
  const at::Tensor z = at::cat({obs * inv_scale_, h_}, 1);  // [B, in]
  std::tie(h_, c_) = lstm_cell(linear(z, w_, b_), c_);      // gates [B, 4H]
  return linear(h_, hw_, hb_);                              // [B, m]
}

// ---------------------------------------------------------------------------------
// The Gaussian variant.

namespace {

// A [rows, cols] matrix with orthonormal rows or columns (whichever are fewer), times
// gain: QR of a Gaussian matrix with the sign fix of Saxe et al., as torch.nn.init does,
// but drawn from `gen` so that a BR's seed fixes its initialisation.
at::Tensor orthogonal_matrix(int64_t rows, int64_t cols, double gain, at::Generator& gen) {
  const bool tall = rows >= cols;
  at::Tensor a = at::empty({tall ? rows : cols, tall ? cols : rows}, at::kDouble);
  a.normal_(0.0, 1.0, gen);
  auto [q, r] = at::linalg_qr(a);
  q = q * at::sign(r.diagonal());
  return (tall ? q : q.t()).contiguous() * gain;
}

}  // namespace

void GaussianLstmPolicy::set_requires_grad(bool on) {
  lstm.set_requires_grad(on);
  for (at::Tensor* t : {&log_std, &value_w, &value_b}) t->requires_grad_(on);
}

GaussianLstmPolicy GaussianLstmPolicy::orthogonal(const LstmShape& shape, at::Generator& gen,
                                                  at::TensorOptions options, double lstm_gain,
                                                  double actor_gain, double critic_gain,
                                                  double init_log_std) {
  const int64_t h = shape.hidden, m = shape.action_dim;
  GaussianLstmPolicy p;
  const at::Tensor w_ih = orthogonal_matrix(4 * h, shape.obs_dim, lstm_gain, gen);
  const at::Tensor w_hh = orthogonal_matrix(4 * h, h, lstm_gain, gen);
  p.lstm.w = at::cat({w_ih, w_hh}, 1).unsqueeze(0).to(options);
  p.lstm.b = at::zeros({1, 4 * h}, options);
  p.lstm.head_w = orthogonal_matrix(m, h, actor_gain, gen).unsqueeze(0).to(options);
  p.lstm.head_b = at::zeros({1, m}, options);
  p.log_std = at::full({m}, init_log_std, options);
  p.value_w = orthogonal_matrix(1, h, critic_gain, gen).to(options);
  p.value_b = at::zeros({1}, options);
  return p;
}

at::Tensor squashed_gaussian_log_prob(const at::Tensor& u, const at::Tensor& mu,
                                      const at::Tensor& log_std, const at::Tensor& half) {
  constexpr double kHalfLog2Pi = 0.91893853320467274178;
  const at::Tensor z = (u - mu) * at::exp(-log_std);
  const at::Tensor gaussian = -0.5 * z * z - log_std - kHalfLog2Pi;
  // log(d a / d u) = log(half) + log(1 - tanh(u)^2), and
  // log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)), stable for large |u|.
  const at::Tensor log_jacobian =
      at::log(half) + 2.0 * (std::log(2.0) - u - at::softplus(-2.0 * u));
  return (gaussian - log_jacobian).sum(-1);
}

GaussianLstmEpisode::GaussianLstmEpisode(const GaussianLstmPolicy& policy, int64_t batch,
                                         const at::Tensor& action_low,
                                         const at::Tensor& action_high, const at::Tensor& obs_scale,
                                         at::Generator gen)
    : policy_(policy),
      mean_(policy.lstm, at::Tensor(), false, batch, action_low, action_high, obs_scale),
      gen_(std::move(gen)) {}

at::Tensor GaussianLstmEpisode::act(const at::Tensor& obs) {
  at::NoGradGuard no_grad;
  const at::Tensor mu = mean_.pre_squash(obs);
  at::Tensor eps = at::empty(mu.sizes(), mu.options());
  eps.normal_(0.0, 1.0, gen_);
  const at::Tensor u = mu + at::exp(policy_.log_std) * eps;
  obs_.push_back(obs);
  u_.push_back(u);
  log_prob_.push_back(squashed_gaussian_log_prob(u, mu, policy_.log_std, mean_.half_range()));
  value_.push_back(at::addmm(policy_.value_b, mean_.hidden(), policy_.value_w.t()).squeeze(1));
  return mean_.squash(u);
}

at::Tensor GaussianLstmEpisode::observations() const { return at::stack(obs_, 1); }
at::Tensor GaussianLstmEpisode::samples() const { return at::stack(u_, 1); }
at::Tensor GaussianLstmEpisode::log_probs() const { return at::stack(log_prob_, 1); }
at::Tensor GaussianLstmEpisode::values() const { return at::stack(value_, 1); }

GaussianEvaluation evaluate_episodes(const GaussianLstmPolicy& policy, const at::Tensor& obs,
                                     const at::Tensor& u, const at::Tensor& action_low,
                                     const at::Tensor& action_high, const at::Tensor& obs_scale) {
  const int64_t batch = obs.size(0), steps = obs.size(1);
  LstmEpisode episode(policy.lstm, at::Tensor(), false, batch, action_low, action_high, obs_scale);
  std::vector<at::Tensor> mu, hidden;
  for (int64_t t = 0; t < steps; ++t) {
    mu.push_back(episode.pre_squash(obs.select(1, t)));
    hidden.push_back(episode.hidden());
  }
  const at::Tensor mus = at::stack(mu, 1);  // [B, T, m]
  GaussianEvaluation e;
  e.log_prob = squashed_gaussian_log_prob(u, mus, policy.log_std, episode.half_range());
  e.value = at::matmul(at::stack(hidden, 1), policy.value_w.t()).squeeze(-1) + policy.value_b;
  constexpr double kHalfLog2PiE = 1.41893853320467274178;  // 0.5 + 0.5 log(2 pi)
  e.entropy = (policy.log_std + kHalfLog2PiE).sum();
  return e;
}

}  // namespace stlgame::policies
