#include "policies/actor_wrappers.h"

#include <ATen/ATen.h>

#include "stlgame/error.h"

namespace stlgame::policies {

NoisyActor::NoisyActor(std::unique_ptr<Actor> inner, double amplitude, at::Tensor low,
                       at::Tensor high, at::Generator gen)
    : inner_(std::move(inner)),
      amplitude_(amplitude),
      low_(std::move(low)),
      high_(std::move(high)),
      gen_(std::move(gen)) {
  STLGAME_CHECK(amplitude_ >= 0, "noise amplitude is >= 0");
}

at::Tensor NoisyActor::act(const at::Tensor& obs) {
  const at::Tensor a = inner_->act(obs);
  if (amplitude_ == 0) return a;
  // Drawn in float64 on the CPU so the noise sequence does not depend on the dtype.
  at::Tensor noise = at::empty(a.sizes(), at::TensorOptions().dtype(at::kDouble));
  noise.uniform_(-amplitude_, amplitude_, gen_);
  return at::clamp(a + noise.to(a.options()), low_.to(a.options()), high_.to(a.options()));
}

SplitActor::SplitActor(std::vector<std::unique_ptr<Actor>> actors, std::vector<at::Tensor> rows,
                       int64_t batch)
    : actors_(std::move(actors)), rows_(std::move(rows)), batch_(batch) {
  STLGAME_CHECK(actors_.size() == rows_.size() && !actors_.empty(), "one row set per actor");
  int64_t total = 0;
  for (auto& r : rows_) {
    r = r.to(at::kLong);
    total += r.size(0);
  }
  STLGAME_CHECK(total == batch_, "the row sets cover the batch");
}

at::Tensor SplitActor::act(const at::Tensor& obs) {
  if (actors_.size() == 1) return actors_[0]->act(obs);
  at::Tensor out;
  for (size_t j = 0; j < actors_.size(); ++j) {
    if (rows_[j].size(0) == 0) continue;
    const at::Tensor a = actors_[j]->act(obs.index_select(0, rows_[j]));
    if (!out.defined()) out = at::empty({batch_, a.size(1)}, a.options());
    out.index_copy_(0, rows_[j], a);
  }
  return out;
}

}  // namespace stlgame::policies
