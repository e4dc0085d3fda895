// Entry point of the `stlgame` executable: global flags, subcommand dispatch, and the one
// place where user errors become exit code 2 (and any other exception exit code 1).
#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>

#include "apps/commands.h"
#include "stlgame/error.h"
#include "stlgame/threads.h"

int main(int argc, char** argv) {
  CLI::App app{"stlgame: Signal Temporal Logic games solved by fictitious self-play"};
  app.require_subcommand(1);
  int threads = 1;
  try {
    threads = stlgame::default_compute_threads();
  } catch (const stlgame::UserError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
  app.add_option("--threads", threads,
                 "intra-op (OpenMP/BLAS) threads; default: $STLGAME_THREADS or the number of cores")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.parse_complete_callback([&threads]() { stlgame::set_compute_threads(threads); });
  // A global flag after the subcommand (`stlgame fsp ... --threads 1`) reaches the app too.
  app.fallthrough();
  stlgame::apps::register_stl_command(app);
  stlgame::apps::register_fsp_command(app);
  stlgame::apps::register_exploit_command(app);
  stlgame::apps::register_meta_game_command(app);
  stlgame::apps::register_refine_command(app);
  stlgame::apps::register_export_command(app);
  stlgame::apps::register_br_command(app);
  stlgame::apps::register_eval_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "error: " << e.what() << " (see --help)\n";
    return 2;
  } catch (const stlgame::SpecSyntaxError& e) {
    std::cerr << "error: " << e.what() << "\n" << e.caret() << "\n";
    return 2;
  } catch (const stlgame::UserError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    // Not the input's fault: an internal error (a bug: STLGAME_CHECK names file and line)
    // or the machine's (out of memory). Exit 1 with the message instead of an abort; every
    // file a run wrote is complete (atomic writes), and `fsp --resume` continues a run
    // from its last finished iteration.
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
