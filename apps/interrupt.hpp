#pragma once
/// Ctrl-C and a cluster's preemption for the long commands: while an InterruptGuard lives,
/// SIGINT and SIGTERM set a flag the command polls (the run stops at its next update boundary,
/// or a grid after its current cell, keeping what is done), and a second signal exits at once
/// (128 + the signal). The previous handlers come back when the guard goes.
#include <csignal>
#include <stdexcept>
#include <string>

namespace ige::app {

class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

  /// Whether SIGINT or SIGTERM came.
  static bool requested();
  /// 130 after SIGINT, 143 after SIGTERM (128 + the signal).
  static int exit_code();

 private:
  struct sigaction old_int_ {
  }, old_term_{};
};

/// Thrown by a command that stopped on a signal after saying so: main exits with `code`.
struct ExitWith : std::runtime_error {
  explicit ExitWith(int c) : std::runtime_error("exit " + std::to_string(c)), code(c) {}
  int code;
};

}  // namespace ige::app
