#include "policies/lstm_policy.h"

#include <ATen/ATen.h>
#include <ATen/Dispatch.h>
#include <torch/csrc/autograd/custom_function.h>
#include <torch/serialize.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <tuple>

#include "policies/lstm_cell_kernels.h"
#include "stlgame/error.h"
#include "stlgame/fused.h"
#include "stlgame/io/files.h"

namespace stlgame::policies {
namespace {

// ---------------------------------------------------------------------------------
// One policy step, fused: a single autograd node for input scaling, the gate GEMM, the
// LSTM cell, the head GEMM and (for act) the action squash, instead of about 17 ops and
// their backward nodes. The
// forward uses the same layout_linear as the tensor-op path; the backward is written out
// with plain ATen calls and the cell loops of policies/lstm_cell_kernels.cc.

// The rows of one group: [offsets[c], offsets[c + 1]) for component c (kGroups).
int64_t group_size(const std::vector<int64_t>& offsets, int64_t c) {
  return offsets[c + 1] - offsets[c];
}

// y = x W + b for the row layouts of LstmEpisode (weights as prepared by its constructor;
// `offsets`, K + 1 row offsets, only for kGroups).
at::Tensor layout_linear(RowLayout layout, int64_t count, const std::vector<int64_t>& offsets,
                         const at::Tensor& x, const at::Tensor& w, const at::Tensor& b) {
  const int64_t batch = x.size(0);
  switch (layout) {
    case RowLayout::kShared:
      return at::addmm(b, x, w);
    case RowLayout::kBlocks:
      return at::baddbmm(b, x.view({count, batch / count, x.size(1)}), w).view({batch, -1});
    case RowLayout::kTiles: {
      // Row i = r * K + c plays component c: [R, K, in] -> [K, R, in], one GEMM each.
      const at::Tensor xt = x.view({batch / count, count, x.size(1)}).transpose(0, 1);
      return at::baddbmm(b, xt, w).transpose(0, 1).reshape({batch, -1});
    }
    case RowLayout::kGroups: {
      // One GEMM per component over its contiguous rows; empty groups cost nothing.
      std::vector<at::Tensor> parts;
      for (int64_t c = 0; c < count; ++c) {
        const int64_t n = group_size(offsets, c);
        if (n > 0) parts.push_back(at::addmm(b[c], x.narrow(0, offsets[c], n), w[c]));
      }
      return at::cat(parts, 0);
    }
  }
  return x;
}

struct LinearGrads {
  at::Tensor dx, dw, db;
};

// The backward of layout_linear for dy [B, out]; each gradient only when asked for.
LinearGrads layout_linear_backward(RowLayout layout, int64_t count,
                                   const std::vector<int64_t>& offsets, const at::Tensor& dy,
                                   const at::Tensor& x, const at::Tensor& w, bool need_dx,
                                   bool need_dw, bool need_db) {
  LinearGrads g;
  const int64_t batch = x.size(0), in = x.size(1), out = dy.size(1);
  switch (layout) {
    case RowLayout::kShared:  // w [in, out], b [out]
      if (need_dx) g.dx = at::mm(dy, w.t());
      if (need_dw) g.dw = at::mm(x.t(), dy);
      if (need_db) g.db = dy.sum(0);
      break;
    case RowLayout::kBlocks: {  // w [K, in, out], b [K, 1, out]
      const at::Tensor x3 = x.view({count, batch / count, in});
      const at::Tensor dy3 = dy.view({count, batch / count, out});
      if (need_dx) g.dx = at::bmm(dy3, w.transpose(1, 2)).view({batch, in});
      if (need_dw) g.dw = at::bmm(x3.transpose(1, 2), dy3);
      if (need_db) g.db = dy3.sum(1, /*keepdim=*/true);
      break;
    }
    case RowLayout::kTiles: {
      const at::Tensor xt = x.view({batch / count, count, in}).transpose(0, 1);
      const at::Tensor dyt = dy.view({batch / count, count, out}).transpose(0, 1);
      if (need_dx) g.dx = at::bmm(dyt, w.transpose(1, 2)).transpose(0, 1).reshape({batch, in});
      if (need_dw) g.dw = at::bmm(xt.transpose(1, 2), dyt);
      if (need_db) g.db = dyt.sum(1, /*keepdim=*/true);
      break;
    }
    case RowLayout::kGroups: {  // w [K, in, out], b [K, 1, out]; rows grouped by component
      if (need_dx) g.dx = at::empty({batch, in}, dy.options());
      if (need_dw) g.dw = at::zeros({count, in, out}, dy.options());
      if (need_db) g.db = at::zeros({count, 1, out}, dy.options());
      for (int64_t c = 0; c < count; ++c) {
        const int64_t n = group_size(offsets, c);
        if (n == 0) continue;
        const at::Tensor dy_c = dy.narrow(0, offsets[c], n);
        if (need_dx) {
          at::Tensor dx_c = g.dx.narrow(0, offsets[c], n);
          at::mm_out(dx_c, dy_c, w[c].t());
        }
        if (need_dw) {
          at::Tensor dw_c = g.dw[c];
          at::mm_out(dw_c, x.narrow(0, offsets[c], n).t(), dy_c);
        }
        if (need_db) g.db[c].copy_(dy_c.sum(0, /*keepdim=*/true));
      }
      break;
    }
  }
  return g;
}

// Inputs (tensor order = autograd edge order): obs, h, c, w, b, hw, hb, inv_scale, mid,
// half; then whether to squash, the layout, the component count and (kGroups) the group
// offsets. Outputs: the head output u (or, with squash, the action mid + half tanh(u)),
// h', c'.
class LstmStepFunction : public torch::autograd::Function<LstmStepFunction> {
 public:
  static torch::autograd::variable_list forward(torch::autograd::AutogradContext* ctx,
                                                const at::Tensor& obs, const at::Tensor& h,
                                                const at::Tensor& c_in, const at::Tensor& w,
                                                const at::Tensor& b, const at::Tensor& hw,
                                                const at::Tensor& hb, const at::Tensor& inv_scale,
                                                const at::Tensor& mid, const at::Tensor& half,
                                                bool squash, int64_t layout, int64_t count,
                                                const std::vector<int64_t>& offsets) {
    const auto l = static_cast<RowLayout>(layout);
    const at::Tensor z = at::cat({obs * inv_scale, h}, 1);  // [B, in]
    const at::Tensor gates = layout_linear(l, count, offsets, z, w, b).contiguous();
    const at::Tensor c = c_in.contiguous();
    const int64_t n = c.size(0), hidden = c.size(1);
    at::Tensor act = at::empty_like(gates), c_next = at::empty_like(c), tanh_c = at::empty_like(c),
               h_next = at::empty_like(c);
    AT_DISPATCH_FLOATING_TYPES(gates.scalar_type(), "lstm_step_forward", [&] {
      kernels::lstm_cell_forward(gates.data_ptr<scalar_t>(), c.data_ptr<scalar_t>(), n, hidden,
                                 act.data_ptr<scalar_t>(), c_next.data_ptr<scalar_t>(),
                                 tanh_c.data_ptr<scalar_t>(), h_next.data_ptr<scalar_t>());
    });
    const at::Tensor u = layout_linear(l, count, offsets, h_next, hw, hb);
    // With squash, the output is the action mid + half tanh(u) and t = tanh(u) is saved.
    const at::Tensor t = squash ? at::tanh(u) : at::Tensor();
    ctx->save_for_backward({z, act, c, tanh_c, h_next, w, hw, inv_scale, t, half});
    ctx->saved_data["layout"] = layout;
    ctx->saved_data["count"] = count;
    ctx->saved_data["offsets"] = offsets;
    return {squash ? mid + half * t : u, h_next, c_next};
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    TORCH_CHECK(!at::GradMode::is_enabled(), "the fused LSTM step has no double backward");
    const auto saved = ctx->get_saved_variables();
    const at::Tensor &z = saved[0], &act = saved[1], &c = saved[2], &tanh_c = saved[3],
                     &h_next = saved[4], &w = saved[5], &hw = saved[6], &inv_scale = saved[7],
                     &t = saved[8], &half = saved[9];
    const auto l = static_cast<RowLayout>(ctx->saved_data["layout"].toInt());
    const int64_t count = ctx->saved_data["count"].toInt();
    const std::vector<int64_t> offsets = ctx->saved_data["offsets"].toIntVector();
    const int64_t n = c.size(0), hidden = c.size(1), obs_dim = z.size(1) - hidden;

    // Head: u = h' hw + hb. An output no gradient reached comes as an undefined tensor.
    LinearGrads head;
    at::Tensor dh = grads[1].defined() ? grads[1] : at::zeros_like(h_next);
    if (grads[0].defined()) {
      const at::Tensor du = t.defined() ? grads[0] * half * (1 - t * t) : grads[0];
      head = layout_linear_backward(l, count, offsets, du, h_next, hw, true,
                                    ctx->needs_input_grad(5), ctx->needs_input_grad(6));
      dh = dh + head.dx;
    }
    dh = dh.contiguous();
    const at::Tensor dc_next = grads[2].defined() ? grads[2].contiguous() : at::zeros_like(c);
    at::Tensor dgates = at::empty_like(act), dc = at::empty_like(c);
    AT_DISPATCH_FLOATING_TYPES(act.scalar_type(), "lstm_step_backward", [&] {
      kernels::lstm_cell_backward(act.data_ptr<scalar_t>(), c.data_ptr<scalar_t>(),
                                  tanh_c.data_ptr<scalar_t>(), dh.data_ptr<scalar_t>(),
                                  dc_next.data_ptr<scalar_t>(), n, hidden,
                                  dgates.data_ptr<scalar_t>(), dc.data_ptr<scalar_t>());
    });
    // Gates: gates = [obs * inv_scale, h] w + b.
    const bool need_dz = ctx->needs_input_grad(0) || ctx->needs_input_grad(1);
    const LinearGrads gate =
        layout_linear_backward(l, count, offsets, dgates, z, w, need_dz, ctx->needs_input_grad(3),
                               ctx->needs_input_grad(4));
    at::Tensor d_obs, d_h;
    if (need_dz) {
      d_obs = gate.dx.narrow(1, 0, obs_dim) * inv_scale;
      d_h = gate.dx.narrow(1, obs_dim, hidden);
    }
    return {d_obs,        d_h,          dc,           gate.dw,      gate.db,
            head.dw,      head.db,      at::Tensor(), at::Tensor(), at::Tensor(),
            at::Tensor(), at::Tensor(), at::Tensor(), at::Tensor()};
  }
};

bool fused_step_available(const at::Tensor& obs, const at::Tensor& w) {
  return !tensor_op_fallback_forced() && obs.device().is_cpu() && w.device().is_cpu() &&
         obs.layout() == at::kStrided &&
         (obs.scalar_type() == at::kFloat || obs.scalar_type() == at::kDouble) &&
         w.scalar_type() == obs.scalar_type();
}

}  // namespace

std::pair<at::Tensor, at::Tensor> lstm_cell(const at::Tensor& gates, const at::Tensor& c) {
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
  std::ostringstream bytes;
  try {
    std::vector<at::Tensor> tensors;
    for (const auto& t : parameters()) tensors.push_back(t.detach().to(at::kCPU));
    torch::save(tensors, bytes);
  } catch (const c10::Error& e) {
    throw UserError("cannot serialize checkpoint '" + path + "'");
  }
  // Temp file, fsync, rename: as durable as state.json, which refers to it.
  io::write_file_atomic(path, bytes.str());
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
                         const ObservationInput& input)
    : count_(stack.count()) {
  STLGAME_CHECK(!(tiled && rows.defined()), "tiled is a layout without explicit rows");
  if (!rows.defined() && count_ == 1) {
    layout_ = RowLayout::kShared;
    w_ = stack.w.select(0, 0).t();  // [in, 4H]
    b_ = stack.b.select(0, 0);
    hw_ = stack.head_w.select(0, 0).t();  // [H, m]
    hb_ = stack.head_b.select(0, 0);
  } else {
    if (!rows.defined()) {
      STLGAME_CHECK(batch % count_ == 0, "blocks need B to be a multiple of the components");
      layout_ = tiled ? RowLayout::kTiles : RowLayout::kBlocks;
    } else {
      STLGAME_CHECK(rows.dim() == 1 && rows.size(0) == batch, "one component per row");
      layout_ = RowLayout::kGroups;
      // The episode's state is kept with the rows sorted by component (stable), so each
      // component's rows are one contiguous group: order_[j] is the row at sorted position
      // j, inverse_ maps back.
      const at::Tensor rows_cpu = rows.to(at::kCPU, at::kLong).contiguous();
      const at::Tensor order = std::get<1>(at::sort(rows_cpu, /*stable=*/true, 0, false));
      const at::Tensor counts = at::bincount(rows_cpu, {}, count_);
      STLGAME_CHECK(counts.size(0) == count_, "a row plays a component the stack does not have");
      offsets_.assign(count_ + 1, 0);
      const auto* n = counts.data_ptr<int64_t>();
      for (int64_t c = 0; c < count_; ++c) offsets_[c + 1] = offsets_[c] + n[c];
      order_ = order.to(stack.w.device());
      inverse_ = at::argsort(order).to(stack.w.device());
    }
    w_ = stack.w.transpose(1, 2);        // [K, in, 4H]
    b_ = stack.b.unsqueeze(1);           // [K, 1, 4H]
    hw_ = stack.head_w.transpose(1, 2);  // [K, H, m]
    hb_ = stack.head_b.unsqueeze(1);     // [K, 1, m]
  }
  const int64_t hidden = stack.head_w.size(2);
  h_ = at::zeros({batch, hidden}, stack.w.options().requires_grad(false));
  c_ = at::zeros({batch, hidden}, stack.w.options().requires_grad(false));
  mid_ = (action_high + action_low) * 0.5;
  half_ = (action_high - action_low) * 0.5;
  if (input.tanh) {
    tanh_inv_scale_ = 1.0 / input.scale;
    inv_scale_ = at::ones_like(input.scale);
  } else {
    inv_scale_ = 1.0 / input.scale;
  }
}

at::Tensor LstmEpisode::observation_input(const at::Tensor& obs) const {
  return tanh_inv_scale_.defined() ? at::tanh(obs * tanh_inv_scale_) : obs;
}

at::Tensor LstmEpisode::squash(const at::Tensor& u) const { return mid_ + half_ * u.tanh(); }

at::Tensor LstmEpisode::act(const at::Tensor& obs) {
  const at::Tensor x = observation_input(obs);
  if (noise_.defined()) {
    STLGAME_CHECK(noise_t_ < noise_.size(1), "more steps than the action noise has");
    return squash(pre_squash_input(x) + noise_.select(1, noise_t_++));
  }
  if (fused_step_available(x, w_)) return fused_step(x, /*squash=*/true);
  return squash(pre_squash_input(x));
}

void LstmEpisode::set_action_noise(at::Tensor noise) {
  if (noise.defined()) {
    STLGAME_CHECK(noise.dim() == 3 && noise.size(0) == h_.size(0) && noise.size(2) == half_.size(0),
                  "action noise is [B, steps, m]");
  }
  noise_ = std::move(noise);
  noise_t_ = 0;
}

at::Tensor LstmEpisode::to_state_order(const at::Tensor& x) const {
  return layout_ == RowLayout::kGroups ? x.index_select(0, order_) : x;
}

at::Tensor LstmEpisode::to_row_order(const at::Tensor& x) const {
  return layout_ == RowLayout::kGroups ? x.index_select(0, inverse_) : x;
}

at::Tensor LstmEpisode::hidden() const { return to_row_order(h_); }

at::Tensor LstmEpisode::fused_step(const at::Tensor& obs, bool squash) {
  const auto out =
      LstmStepFunction::apply(to_state_order(obs), h_, c_, w_, b_, hw_, hb_, inv_scale_, mid_,
                              half_, squash, static_cast<int64_t>(layout_), count_, offsets_);
  h_ = out[1];
  c_ = out[2];
  return to_row_order(out[0]);
}

at::Tensor LstmEpisode::pre_squash(const at::Tensor& obs) {
  return pre_squash_input(observation_input(obs));
}

at::Tensor LstmEpisode::pre_squash_input(const at::Tensor& x) {
  if (fused_step_available(x, w_)) return fused_step(x, /*squash=*/false);
  const at::Tensor z = at::cat({to_state_order(x) * inv_scale_, h_}, 1);  // [B, in]
  std::tie(h_, c_) = lstm_cell(layout_linear(layout_, count_, offsets_, z, w_, b_), c_);
  return to_row_order(layout_linear(layout_, count_, offsets_, h_, hw_, hb_));  // [B, m]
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
                                         const at::Tensor& action_high,
                                         const ObservationInput& input, at::Generator gen)
    : policy_(policy),
      mean_(policy.lstm, at::Tensor(), false, batch, action_low, action_high, input),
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
                                     const at::Tensor& action_high, const ObservationInput& input) {
  const int64_t batch = obs.size(0), steps = obs.size(1);
  LstmEpisode episode(policy.lstm, at::Tensor(), false, batch, action_low, action_high, input);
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

at::Tensor sample_components(const std::vector<double>& weights, int64_t batch,
                             at::Generator& gen) {
  if (weights.size() == 1) return at::zeros({batch}, at::kLong);
  return at::multinomial(at::tensor(at::ArrayRef<double>(weights), at::kDouble), batch,
                         /*replacement=*/true, gen);
}

bool MixturePolicy::stochastic() const {
  return std::any_of(noise.begin(), noise.end(), [](double s) { return s != 0.0; });
}

}  // namespace stlgame::policies
