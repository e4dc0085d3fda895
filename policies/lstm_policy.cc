#include "policies/lstm_policy.h"

#include <ATen/ATen.h>
#include <torch/serialize.h>

#include <cmath>
#include <cstdio>

#include "stlgame/error.h"

namespace stlgame::policies {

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

at::Tensor LstmEpisode::act(const at::Tensor& obs) {
  const at::Tensor z = at::cat({obs * inv_scale_, h_}, 1);  // [B, in]
  const auto g = linear(z, w_, b_).chunk(4, 1);             // gates [B, 4H]
  c_ = at::sigmoid(g[1]) * c_ + at::sigmoid(g[0]) * at::tanh(g[2]);
  h_ = at::sigmoid(g[3]) * at::tanh(c_);
  return mid_ + half_ * at::tanh(linear(h_, hw_, hb_));  // [B, m]
}

}  // namespace stlgame::policies
