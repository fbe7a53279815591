#pragma once
/// Progress on stderr for the command line: on a terminal, one bar that redraws (done/total,
/// rate, elapsed, ETA, the last evaluation); otherwise one plain line per evaluation, for logs.
/// TerminalProgress::callbacks() gives a run's RunCallbacks over it.
#include <chrono>
#include <string>

#include "runner/training.hpp"

namespace ige::run {

class TerminalProgress {
 public:
  /// `on` false: silent. `label` prefixes every line (a grid's cell).
  TerminalProgress(bool on, std::string label);
  /// Redraws the bar (at most 5 times a second; always at the end). Not on a terminal: nothing,
  /// or with plain_every(s) a line "done/total unit, elapsed, ETA" every s seconds (and at the end
  /// after one): a short run prints none.
  void update(int64_t done, int64_t total, const char* unit = "steps");
  void plain_every(double seconds) { plain_every_s_ = seconds; }
  /// After an evaluation: a line when not on a terminal; the bar's "eval" field otherwise.
  void eval(const train::MetricsRow& r);
  /// A line of its own (the bar, if drawn, is ended first).
  void message(const std::string& m);
  /// Ends the bar's line if one is drawn.
  void close();
  RunCallbacks callbacks();

 private:
  bool on_, tty_;
  std::string label_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  double last_draw_ = -1, last_eval_ = -1;
  double plain_every_s_ = 0, plain_last_ = 0;
  int64_t first_done_ = -1;  ///< the count at the first update (a resumed run starts past 0)
  bool drawn_ = false;
};

/// "1m05s", "2h03m", "45s".
std::string duration_text(double seconds);

}  // namespace ige::run
