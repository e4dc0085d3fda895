// The `stlgame` subcommands. Each register_* adds one subcommand to the CLI11 app; the
// callback it installs does the work through the library layers and throws UserError on
// bad input, which main() turns into a one-line message and exit code 2.
#pragma once

namespace CLI {
class App;
}

namespace stlgame::apps {

void register_stl_command(CLI::App& app);
void register_fsp_command(CLI::App& app);
void register_exploit_command(CLI::App& app);
void register_meta_game_command(CLI::App& app);
void register_refine_command(CLI::App& app);
void register_export_command(CLI::App& app);
void register_br_command(CLI::App& app);
void register_eval_command(CLI::App& app);

// `git describe --always --dirty` of the tree the binary was built from ("unknown" outside
// a git checkout); generated at build time by cmake/build_info.cmake.
const char* build_git_describe();

}  // namespace stlgame::apps
