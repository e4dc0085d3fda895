// Progress of a command that trains BRs iteration by iteration (`stlgame fsp`, and the
// fresh BRs of `stlgame exploit`): a live line on a terminal, plain log lines otherwise.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <mutex>

#include "trainers/best_response.h"
#include "trainers/fictitious_play.h"

namespace stlgame::apps {

class Progress {
 public:
  // `tag` starts every line: "fsp", or "exploit" for the check's BRs.
  Progress(int iterations, const char* tag) : iterations_(iterations), tag_(tag) {
    live_ = ::isatty(STDERR_FILENO) != 0;
    start_ = std::chrono::steady_clock::now();
  }
  void begin_iteration(int k) {
    std::lock_guard<std::mutex> lock(mutex_);
    iteration_ = k;
  }
  void on_epoch(const trainers::BrProgress& p) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& slot = p.role == trainers::Role::kEgo ? ego_ : opp_;
    slot = p;
    // The robust rule's robust members train after the BRs, named apart from them.
    auto kind = [](const trainers::BrProgress& q) { return q.worst_case ? "robust" : "BR"; };
    if (live_) {
      std::fprintf(stderr,
                   "\r[%s] iteration %d/%d  %s ego step %d/%d best %.4f  %s opp step "
                   "%d/%d best %.4f   ",
                   tag_, iteration_ + 1, iterations_, kind(ego_), ego_.epoch, ego_.epochs,
                   ego_.best_value, kind(opp_), opp_.epoch, opp_.epochs, opp_.best_value);
    } else if (p.epoch % 50 == 0 || p.epoch == p.epochs) {
      std::fprintf(stderr, "[%s] iteration %d/%d %s %s step %d/%d best %.4f\n", tag_,
                   iteration_ + 1, iterations_, kind(p), trainers::to_string(p.role).c_str(),
                   p.epoch, p.epochs, p.best_value);
    }
  }
  void end_iteration(const trainers::IterationSummary& s, int done_this_session) {
    std::lock_guard<std::mutex> lock(mutex_);
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double eta = elapsed / done_this_session * (iterations_ - s.iteration - 1);
    std::fprintf(stderr,
                 "%s[%s] iteration %d/%d  exploitability %.4f (gain ego %.4f, opp %.4f)  "
                 "U(avg,avg) %.4f  %.1fs  ETA %.0fs\n",
                 live_ ? "\r" : "", tag_, s.iteration + 1, iterations_, s.exploitability,
                 s.gain_ego, s.gain_opp, s.average_value, s.wall_seconds, eta);
  }

 private:
  int iterations_;
  const char* tag_;
  bool live_ = false;
  int iteration_ = 0;
  trainers::BrProgress ego_, opp_;
  std::mutex mutex_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace stlgame::apps
