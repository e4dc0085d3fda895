// Shared by the fuzz targets: the error contract every refusal must keep, and the entry point.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <map>
#include <string>

namespace stlgame::fuzz {

// `stlgame` prints a refusal as one line, "error: <what()>"; a message that holds a line
// break (from a key, name or value copied into it unescaped) breaks that contract. Empty
// messages are not clear either.
inline void check_message(const std::exception& e) {
  const char* what = e.what();
  if (what == nullptr || *what == '\0' || std::strchr(what, '\n') != nullptr ||
      std::strchr(what, '\r') != nullptr) {
    std::fprintf(stderr, "error message is empty or spans lines: [%s]\n", what ? what : "");
    std::abort();
  }
}

using FuzzFn = int (*)(const uint8_t* data, size_t size);

// Every target, by name, for the replay driver (replay_main.cc).
inline std::map<std::string, FuzzFn>& registry() {
  static std::map<std::string, FuzzFn> targets;
  return targets;
}
struct Registrar {
  Registrar(const char* name, FuzzFn fn) { registry()[name] = fn; }
};

}  // namespace stlgame::fuzz

// STLGAME_FUZZ_TARGET(name, fn): with libFuzzer (the STLGAME_FUZZ build defines
// STLGAME_LIBFUZZER) `fn` is LLVMFuzzerTestOneInput; otherwise it is registered by name for
// the replay driver, which links every target into one executable.
#if defined(STLGAME_LIBFUZZER)
#define STLGAME_FUZZ_TARGET(name, fn) \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) { return fn(data, size); }
#else
#define STLGAME_FUZZ_TARGET(name, fn) \
  static const stlgame::fuzz::Registrar stlgame_fuzz_registrar_##name(#name, fn);
#endif
