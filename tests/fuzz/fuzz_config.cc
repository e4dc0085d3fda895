// libFuzzer target: the strict YAML config reader (stlgame/io/yaml_config.h) as the run
// folder's config.yaml uses it. `stlgame fsp --resume` reads config.yaml through YamlMap
// with one field list (apps/cmd_fsp.cc FspConfig, not a library function); this target
// reads the same keys with the same YamlMap calls, so every read path (string, integer,
// number, boolean, defaults, unknown keys) sees hostile input.
//
// Any input either gives a config or throws UserError. An accepted config, written back
// with YAML::Emitter (as FspConfig::to_yaml does) and read again, must give the same values.
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "stlgame/error.h"
#include "stlgame/io/yaml_config.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

struct Config {
  std::string scenario, br = "grad", averaging = "uniform", train_semantics = "lse",
                        dtype = "float32";
  int64_t init = 0, opponent_samples = 0, hidden = 32, seed = 0;
  int64_t iterations = 50, epochs = 200, restarts = 4, plot_samples = 12;
  double lr = 1e-3, temperature = 10.0;
  bool warm_start = false, parallel_brs = true;

  template <typename Self, typename V>
  static void visit(Self& c, V&& v) {
    v("scenario", c.scenario);
    v("init", c.init);
    v("iterations", c.iterations);
    v("br", c.br);
    v("seed", c.seed);
    v("averaging", c.averaging);
    v("epochs", c.epochs);
    v("lr", c.lr);
    v("restarts", c.restarts);
    v("warm_start", c.warm_start);
    v("train_semantics", c.train_semantics);
    v("temperature", c.temperature);
    v("opponent_samples", c.opponent_samples);
    v("hidden", c.hidden);
    v("dtype", c.dtype);
    v("parallel_brs", c.parallel_brs);
    v("plot_samples", c.plot_samples);
  }
};

void read(stlgame::io::YamlMap& m, const char* k, std::string& v) { v = m.string(k, v); }
void read(stlgame::io::YamlMap& m, const char* k, int64_t& v) { v = m.integer(k, v); }
void read(stlgame::io::YamlMap& m, const char* k, double& v) { v = m.number(k, v); }
void read(stlgame::io::YamlMap& m, const char* k, bool& v) { v = m.boolean(k, v); }

Config parse(const std::string& text) {
  stlgame::io::YamlMap m(stlgame::io::parse_yaml(text, "fuzz.yaml"), "");
  Config c;
  Config::visit(c, [&m](const char* key, auto& value) { read(m, key, value); });
  m.finish();
  return c;
}

std::string emit(const Config& c) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  Config::visit(c, [&e](const char* key, const auto& value) {
    e << YAML::Key << key << YAML::Value << value;
  });
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

bool same(const Config& a, const Config& b) {
  bool ok = true;
  Config::visit(a, [&](const char* key, const auto& va) {
    Config::visit(b, [&](const char* key_b, const auto& vb) {
      if constexpr (std::is_same_v<std::decay_t<decltype(va)>, std::decay_t<decltype(vb)>>) {
        if (std::string(key) == key_b && !(va == vb)) {
          std::fprintf(stderr, "key '%s' changed in the round trip\n", key);
          ok = false;
        }
      }
    });
  });
  return ok;
}

}  // namespace

static int one_input(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  Config c;
  try {
    c = parse(text);
  } catch (const stlgame::UserError& e) {
    stlgame::fuzz::check_message(e);
    return 0;
  }
  const std::string written = emit(c);
  Config again;
  try {
    again = parse(written);
  } catch (const stlgame::UserError& e) {
    std::fprintf(stderr, "written config does not read back: %s\n%s\n", e.what(), written.c_str());
    std::abort();
  }
  if (!same(c, again)) {
    std::fprintf(stderr, "%s\n", written.c_str());
    std::abort();
  }
  return 0;
}

STLGAME_FUZZ_TARGET(fuzz_config, one_input)
