// libFuzzer target: the run folder's config.yaml reader, FspConfig::from_yaml
// (apps/fsp_config.h), the code `stlgame fsp --resume`, `exploit`, `export` and `eval` use,
// over the strict YAML reader (stlgame/io/yaml_config.h), and FspConfig::validate().
//
// Any input either gives a config or throws UserError with a one-line message. An accepted
// config, written back with to_yaml() (as `stlgame fsp` writes config.yaml) and read again,
// must give the same config: the written text must be a fixed point.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "apps/fsp_config.h"
#include "stlgame/error.h"
#include "tests/fuzz/fuzz_common.h"

static int one_input(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  stlgame::apps::FspConfig c;
  try {
    c = stlgame::apps::FspConfig::from_yaml(text, "fuzz.yaml");
  } catch (const stlgame::UserError& e) {
    stlgame::fuzz::check_message(e);
    return 0;
  }
  try {
    c.validate();
  } catch (const stlgame::UserError& e) {
    stlgame::fuzz::check_message(e);
  }
  const std::string written = c.to_yaml();
  std::string again;
  try {
    again = stlgame::apps::FspConfig::from_yaml(written, "written.yaml").to_yaml();
  } catch (const stlgame::UserError& e) {
    std::fprintf(stderr, "written config does not read back: %s\n%s\n", e.what(), written.c_str());
    std::abort();
  }
  if (again != written) {
    std::fprintf(stderr, "config changed in the round trip:\n%s\n---\n%s\n", written.c_str(),
                 again.c_str());
    std::abort();
  }
  return 0;
}

STLGAME_FUZZ_TARGET(fuzz_config, one_input)
