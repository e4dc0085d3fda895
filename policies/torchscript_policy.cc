#include "policies/torchscript_policy.h"

#include <ATen/ATen.h>
#include <torch/script.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>

#include "stlgame/error.h"
#include "stlgame/io/files.h"

namespace stlgame::policies {
namespace {

// The methods of an exported module. obs is converted to the parameters' dtype, so a
// float32 policy accepts float64 observations and the other way round; the outputs are
// in the parameters' dtype.
constexpr const char* kModuleSource = R"JIT(
def initial_state(self, batch: int) -> Tuple[Tensor, Tensor]:
    h = torch.zeros([batch, self.hidden], dtype=self.w.dtype)
    c = torch.zeros([batch, self.hidden], dtype=self.w.dtype)
    return h, c

def step(self, k: int, obs: Tensor, h: Tensor, c: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    assert k >= 0 and k < self.num_policies, "component index out of range"
    x = obs.to(self.w.dtype) * (1.0 / self.obs_scale)
    if self.obs_squash:
        x = torch.tanh(x)
    z = torch.cat([x, h.to(self.w.dtype)], 1)
    g = torch.addmm(self.b[k], z, self.w[k].t()).chunk(4, 1)
    c_next = torch.sigmoid(g[1]) * c.to(self.w.dtype) + torch.sigmoid(g[0]) * torch.tanh(g[2])
    h_next = torch.sigmoid(g[3]) * torch.tanh(c_next)
    mid = (self.action_high + self.action_low) * 0.5
    half = (self.action_high - self.action_low) * 0.5
    action = mid + half * torch.tanh(torch.addmm(self.head_b[k], h_next, self.head_w[k].t()))
    return action, h_next, c_next
)JIT";

at::Tensor double_tensor(const std::vector<double>& v) {
  return at::tensor(at::ArrayRef<double>(v), at::kDouble);
}

std::vector<double> to_vector(const at::Tensor& t) {
  const at::Tensor d = t.detach().to(at::kCPU).to(at::kDouble).contiguous().view({-1});
  return std::vector<double>(d.data_ptr<double>(), d.data_ptr<double>() + d.numel());
}

std::string first_line(const std::string& s) {
  const size_t nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

std::string join(const std::vector<double>& v) {
  std::ostringstream out;
  out << "[";
  for (size_t i = 0; i < v.size(); ++i) out << (i ? ", " : "") << v[i];
  out << "]";
  return out.str();
}

}  // namespace

PolicyMetadata scenario_metadata(const envs::Scenario& scenario, const std::string& role,
                                 const std::string& source) {
  return {scenario.name, role, scenario.dt, scenario.action_low, scenario.action_high, source};
}

void export_torchscript(const LstmStack& stack, const std::vector<double>& weights,
                        const std::vector<double>& observation_scale, bool observation_squash,
                        const PolicyMetadata& metadata, const std::string& path) {
  const LstmShape shape = stack.shape();
  const int64_t count = stack.count();
  STLGAME_CHECK(static_cast<int64_t>(weights.size()) == count, "one weight per component");
  double total = 0;
  for (double w : weights) {
    STLGAME_CHECK(w >= 0 && std::isfinite(w), "weights are probabilities");
    total += w;
  }
  STLGAME_CHECK(std::abs(total - 1.0) < 1e-9, "weights sum to 1");
  STLGAME_CHECK(static_cast<int64_t>(observation_scale.size()) * 2 == shape.obs_dim,
                "observation scale of the own state, n values");
  STLGAME_CHECK(static_cast<int64_t>(metadata.action_low.size()) == shape.action_dim &&
                    static_cast<int64_t>(metadata.action_high.size()) == shape.action_dim,
                "action bounds of m values");
  STLGAME_CHECK(metadata.role == "ego" || metadata.role == "opp", "role is ego or opp");

  const auto options = stack.w.options().requires_grad(false);
  torch::jit::Module m("__torch__.StlgamePolicy");
  m.register_parameter("w", stack.w.detach().clone(), false);
  m.register_parameter("b", stack.b.detach().clone(), false);
  m.register_parameter("head_w", stack.head_w.detach().clone(), false);
  m.register_parameter("head_b", stack.head_b.detach().clone(), false);
  m.register_buffer("weights", double_tensor(weights));
  const at::Tensor own = double_tensor(observation_scale);
  m.register_buffer("obs_scale", at::cat({own, own}).to(options));
  m.register_buffer("action_low", double_tensor(metadata.action_low).to(options));
  m.register_buffer("action_high", double_tensor(metadata.action_high).to(options));
  m.register_attribute("obs_squash", c10::BoolType::get(), observation_squash);
  m.register_attribute("interface_version", c10::IntType::get(), kTorchScriptInterfaceVersion);
  m.register_attribute("num_policies", c10::IntType::get(), count);
  m.register_attribute("obs_dim", c10::IntType::get(), shape.obs_dim);
  m.register_attribute("action_dim", c10::IntType::get(), shape.action_dim);
  m.register_attribute("hidden", c10::IntType::get(), shape.hidden);
  m.register_attribute("dt", c10::FloatType::get(), metadata.dt);
  m.register_attribute("scenario", c10::StringType::get(), metadata.scenario);
  m.register_attribute("role", c10::StringType::get(), metadata.role);
  m.register_attribute("source", c10::StringType::get(), metadata.source);
  m.define(kModuleSource);

  std::ostringstream bytes;
  try {
    m.save(bytes);
  } catch (const std::exception& e) {
    throw UserError("cannot write '" + path + "': " + first_line(e.what()));
  }
  io::write_file_atomic(path, bytes.str());  // temp file, fsync, rename
}

// ---------------------------------------------------------------------------------
// Loading.

struct TorchScriptPolicy::Module {
  torch::jit::Module module;
};

namespace {

// The signature check of one method: argument kinds after self, and the tuple size it
// returns.
void check_method(const torch::jit::Module& m, const std::string& path, const std::string& name,
                  const std::vector<c10::TypeKind>& args, const std::string& signature,
                  size_t returns) {
  const auto method = m.find_method(name);
  const std::string expected = "expected " + signature;
  if (!method) {
    throw UserError("policy file '" + path + "' does not implement the stlgame policy interface: " +
                    "no method '" + name + "' (" + expected + "; see docs/torchscript.md)");
  }
  const c10::FunctionSchema& schema = method->function().getSchema();
  bool ok = schema.arguments().size() == args.size() + 1 && schema.returns().size() == 1;
  for (size_t i = 0; ok && i < args.size(); ++i) {
    ok = schema.arguments()[i + 1].type()->kind() == args[i];
  }
  if (ok) {
    const auto tuple = schema.returns()[0].type()->cast<c10::TupleType>();
    ok = tuple && tuple->elements().size() == returns;
    for (size_t i = 0; ok && i < returns; ++i) {
      ok = tuple->elements()[i]->kind() == c10::TypeKind::TensorType;
    }
  }
  if (!ok) {
    std::ostringstream got;
    got << schema;
    throw UserError("policy file '" + path + "': method '" + name + "' has the signature " +
                    got.str() + ", " + expected);
  }
}

c10::IValue attribute(const torch::jit::Module& m, const std::string& path,
                      const std::string& name) {
  if (!m.hasattr(name)) {
    throw UserError("policy file '" + path + "' does not implement the stlgame policy interface: " +
                    "no attribute '" + name + "' (see docs/torchscript.md)");
  }
  return m.attr(name);
}

int64_t int_attribute(const torch::jit::Module& m, const std::string& path,
                      const std::string& name) {
  const c10::IValue v = attribute(m, path, name);
  if (!v.isInt())
    throw UserError("policy file '" + path + "': attribute '" + name + "' is not an int");
  return v.toInt();
}

std::string string_attribute(const torch::jit::Module& m, const std::string& path,
                             const std::string& name) {
  const c10::IValue v = attribute(m, path, name);
  if (!v.isString()) {
    throw UserError("policy file '" + path + "': attribute '" + name + "' is not a str");
  }
  return v.toStringRef();
}

double float_attribute(const torch::jit::Module& m, const std::string& path,
                       const std::string& name) {
  const c10::IValue v = attribute(m, path, name);
  if (!v.isDouble() && !v.isInt()) {
    throw UserError("policy file '" + path + "': attribute '" + name + "' is not a float");
  }
  return v.isDouble() ? v.toDouble() : static_cast<double>(v.toInt());
}

std::vector<double> tensor_attribute(const torch::jit::Module& m, const std::string& path,
                                     const std::string& name, int64_t size) {
  const c10::IValue v = attribute(m, path, name);
  if (!v.isTensor() || v.toTensor().dim() != 1 || v.toTensor().size(0) != size) {
    throw UserError("policy file '" + path + "': attribute '" + name +
                    "' must be a 1-D tensor of " + std::to_string(size) + " values");
  }
  std::vector<double> out = to_vector(v.toTensor());
  for (double x : out) {
    if (!std::isfinite(x)) {
      throw UserError("policy file '" + path + "': attribute '" + name + "' is not finite");
    }
  }
  return out;
}

// The per-episode state of a batch of rows: the rows that play component k form one
// group, stepped with step(k, obs[group], h, c).
class TorchScriptEpisode final : public Actor {
 public:
  TorchScriptEpisode(std::shared_ptr<TorchScriptPolicy::Module> module, std::string path,
                     const at::Tensor& rows, int64_t components, int64_t action_dim,
                     const at::Tensor& low, const at::Tensor& high, at::TensorOptions options)
      : module_(std::move(module)),
        path_(std::move(path)),
        batch_(rows.size(0)),
        action_dim_(action_dim),
        options_(options),
        low_(low.to(options)),
        high_(high.to(options)) {
    const at::Tensor r = rows.to(at::kLong).contiguous();
    const int64_t* p = r.data_ptr<int64_t>();
    std::vector<std::vector<int64_t>> members(static_cast<size_t>(components));
    for (int64_t i = 0; i < batch_; ++i) {
      STLGAME_CHECK(p[i] >= 0 && p[i] < components, "row plays a component of the file");
      members[static_cast<size_t>(p[i])].push_back(i);
    }
    for (int64_t k = 0; k < components; ++k) {
      const auto& idx = members[static_cast<size_t>(k)];
      if (idx.empty()) continue;
      Group g;
      g.k = k;
      g.all_rows = static_cast<int64_t>(idx.size()) == batch_;
      g.rows = at::tensor(at::ArrayRef<int64_t>(idx), at::kLong);
      const c10::IValue state = call("initial_state", {static_cast<int64_t>(idx.size())});
      const auto& e = state.toTupleRef().elements();
      g.h = e[0].toTensor();
      g.c = e[1].toTensor();
      groups_.push_back(std::move(g));
    }
  }

  at::Tensor act(const at::Tensor& obs) override {
    at::Tensor out = groups_.size() == 1 && groups_[0].all_rows
                         ? at::Tensor()
                         : at::empty({batch_, action_dim_}, options_);
    for (Group& g : groups_) {
      const at::Tensor o = g.all_rows ? obs : obs.index_select(0, g.rows);
      const c10::IValue result = call("step", {g.k, o, g.h, g.c});
      const auto& e = result.toTupleRef().elements();
      const at::Tensor a = e[0].toTensor();
      const int64_t n = g.rows.size(0);
      if (a.dim() != 2 || a.size(0) != n || a.size(1) != action_dim_) {
        throw UserError("policy file '" + path_ + "': step returned an action of shape " +
                        c10::str(a.sizes()) + ", expected [" + std::to_string(n) + ", " +
                        std::to_string(action_dim_) + "]");
      }
      // A NaN action would pass the clamp below and end as a NaN robustness in the report.
      if (!at::isfinite(a).all().item<bool>()) {
        throw UserError("policy file '" + path_ +
                        "': step returned non-finite actions (NaN or Inf)");
      }
      g.h = e[1].toTensor();
      g.c = e[2].toTensor();
      if (!out.defined()) {
        out = a.to(options_);
      } else {
        out.index_copy_(0, g.rows, a.to(options_));
      }
    }
    return at::clamp(out, low_, high_);
  }

 private:
  struct Group {
    int64_t k = 0;
    bool all_rows = false;
    at::Tensor rows;  // [n] long
    at::Tensor h, c;
  };

  c10::IValue call(const std::string& method, std::vector<c10::IValue> args) {
    try {
      return module_->module.get_method(method)(std::move(args));
    } catch (const std::exception& e) {
      throw UserError("policy file '" + path_ + "': " + method +
                      "() failed: " + first_line(e.what()));
    }
  }

  std::shared_ptr<TorchScriptPolicy::Module> module_;
  std::string path_;
  int64_t batch_, action_dim_;
  at::TensorOptions options_;
  at::Tensor low_, high_;
  std::vector<Group> groups_;
};

}  // namespace

std::shared_ptr<const TorchScriptPolicy> TorchScriptPolicy::load(const std::string& path) {
  auto module = std::make_shared<Module>();
  if (FILE* f = std::fopen(path.c_str(), "rb")) {
    std::fclose(f);
  } else {
    throw UserError("cannot open policy file '" + path + "': " + std::strerror(errno));
  }
  try {
    module->module = torch::jit::load(path);
  } catch (const std::exception& e) {
    throw UserError("'" + path + "' is not a TorchScript file (" + first_line(e.what()) + ")");
  }
  const torch::jit::Module& m = module->module;
  check_method(m, path, "initial_state", {c10::TypeKind::IntType},
               "initial_state(batch: int) -> Tuple[Tensor, Tensor]", 2);
  check_method(m, path, "step",
               {c10::TypeKind::IntType, c10::TypeKind::TensorType, c10::TypeKind::TensorType,
                c10::TypeKind::TensorType},
               "step(k: int, obs: Tensor, h: Tensor, c: Tensor) -> Tuple[Tensor, Tensor, Tensor]",
               3);
  auto p = std::shared_ptr<TorchScriptPolicy>(new TorchScriptPolicy());
  p->module_ = module;
  p->path_ = path;
  const int64_t version = int_attribute(m, path, "interface_version");
  if (version != kTorchScriptInterfaceVersion) {
    throw UserError("policy file '" + path + "' has interface_version " + std::to_string(version) +
                    "; this stlgame reads version " + std::to_string(kTorchScriptInterfaceVersion));
  }
  p->num_policies_ = int_attribute(m, path, "num_policies");
  p->obs_dim_ = int_attribute(m, path, "obs_dim");
  p->action_dim_ = int_attribute(m, path, "action_dim");
  if (p->num_policies_ < 1 || p->obs_dim_ < 1 || p->action_dim_ < 1) {
    throw UserError("policy file '" + path +
                    "': num_policies, obs_dim and action_dim must be >= 1");
  }
  p->weights_ = tensor_attribute(m, path, "weights", p->num_policies_);
  double total = 0;
  for (double w : p->weights_) {
    if (w < 0) throw UserError("policy file '" + path + "': a mixture weight is negative");
    total += w;
  }
  if (std::abs(total - 1.0) > 1e-6) {
    throw UserError("policy file '" + path + "': the weights sum to " + std::to_string(total) +
                    ", not 1");
  }
  PolicyMetadata& md = p->metadata_;
  md.scenario = string_attribute(m, path, "scenario");
  md.role = string_attribute(m, path, "role");
  if (md.role != "ego" && md.role != "opp") {
    throw UserError("policy file '" + path + "': role is '" + md.role + "', not ego or opp");
  }
  md.dt = float_attribute(m, path, "dt");
  md.action_low = tensor_attribute(m, path, "action_low", p->action_dim_);
  md.action_high = tensor_attribute(m, path, "action_high", p->action_dim_);
  for (int64_t i = 0; i < p->action_dim_; ++i) {
    if (!(md.action_low[i] < md.action_high[i])) {
      throw UserError("policy file '" + path + "': action_low must be below action_high");
    }
  }
  if (m.hasattr("source") && m.attr("source").isString())
    md.source = m.attr("source").toStringRef();
  return p;
}

void TorchScriptPolicy::check_compatible(const envs::Scenario& scenario, const std::string& role,
                                         const std::string& what) const {
  const std::string file = what + " '" + path_ + "'";
  const int64_t n = scenario.game->state_dim(), m = scenario.game->action_dim();
  if (metadata_.scenario != scenario.name) {
    throw UserError(file + " is a policy for scenario '" + metadata_.scenario + "', not for '" +
                    scenario.name + "'");
  }
  if (obs_dim_ != 2 * n || action_dim_ != m) {
    throw UserError(file + " has obs_dim " + std::to_string(obs_dim_) + " and action_dim " +
                    std::to_string(action_dim_) + "; scenario '" + scenario.name + "' needs " +
                    std::to_string(2 * n) + " and " + std::to_string(m));
  }
  if (metadata_.role != role) {
    throw UserError(file + " is a policy for the " + metadata_.role + ", used as the " + role);
  }
  for (int64_t i = 0; i < m; ++i) {
    const auto close = [](double a, double b) {
      return std::abs(a - b) <= 1e-6 * (1 + std::abs(b));
    };
    if (!close(metadata_.action_low[i], scenario.action_low[i]) ||
        !close(metadata_.action_high[i], scenario.action_high[i])) {
      throw UserError(file + " has action bounds " + join(metadata_.action_low) + " .. " +
                      join(metadata_.action_high) + "; the scenario's are " +
                      join(scenario.action_low) + " .. " + join(scenario.action_high));
    }
  }
  if (std::abs(metadata_.dt - scenario.dt) > 1e-9) {
    throw UserError(file + " has dt " + std::to_string(metadata_.dt) + "; the scenario's is " +
                    std::to_string(scenario.dt));
  }
}

at::Tensor TorchScriptPolicy::sample_rows(int64_t batch, at::Generator& gen) const {
  return sample_components(weights_, batch, gen);
}

std::unique_ptr<Actor> TorchScriptPolicy::episode(const at::Tensor& rows,
                                                  at::TensorOptions options) const {
  return std::make_unique<TorchScriptEpisode>(module_, path_, rows, num_policies_, action_dim_,
                                              double_tensor(metadata_.action_low),
                                              double_tensor(metadata_.action_high), options);
}

}  // namespace stlgame::policies
