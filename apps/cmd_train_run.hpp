#pragma once
/// One training run as `ige train` and `ige experiment` do it: resolve the config (defaults <
/// scene defaults < --config file < flags), make the envs, the LLM rating service and the
/// intrinsic modules, train, and write DIR/config.json, DIR/metrics.csv, DIR/checkpoint/ and
/// DIR/summary.json.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include <vector>
#include "engine/comm.hpp"

#include "apps/command.hpp"
#include "trainers/config.hpp"

namespace ige::app {

/// The flags of `ige train` (also used by `ige experiment`, `ige bench train` and `ige llm
/// prefill`): the scene's, one per trainers/config.hpp ConfigField that has a flag (its help, its
/// default for the help scene), and the few the command resolves itself (--method, --lambda,
/// --llm-cot, --config, --out, --quiet).
struct TrainFlags {
  SceneFlags scene;
  std::string method, config_file, out;
  double lambda = 0;
  bool llm_cot = false, quiet = false;
  /// `method` was chosen by the command (ige experiment's --methods): as if --method were given.
  bool method_chosen = false;
  CLI::App* cmd = nullptr;

  /// Adds the flags; `with_out` adds --out (not for the bench).
  void add_to(CLI::App* c, bool with_out = true);
  /// Whether the user gave --name.
  bool given(const std::string& name) const;
  /// The value given for a config field's flag, or "" when not given.
  std::string value(const std::string& name) const;
  /// The resolved config for the scene: defaults < the scene's train_defaults < the method's
  /// (train::method_train_defaults) < --config < flags; throws UsageError naming the flag on a
  /// bad value.
  train::TrainConfig resolve() const;

 private:
  // Each config field's flag value as given (CLI11 binds strings; resolve() converts them to the
  // field's type), in config_fields() order.
  std::vector<std::string> values_;
};

struct RunOptions {
  std::string scene;
  SceneArgs args;
  train::TrainConfig config;
  std::string out;       ///< the run folder
  bool progress = true;  ///< progress on stderr (a bar on a terminal, lines otherwise)
  std::string policy;    ///< "" (PPO), "llm-argmax" or "llm-cot-argmax" (no training)
  std::string label;     ///< prefix of progress lines
  /// Go on from out/checkpoint/resume.bin (ige train --resume): the run's metrics.csv is cut back
  /// to the rows the resume file holds and the run continues from there.
  bool resume = false;
  /// The MPI ranks this run is split over (null or one rank: this process alone). Every rank
  /// runs it with the same options; rank 0 writes the outputs, the others write nothing.
  Comm* comm = nullptr;
};

/// The run in `dir` as `ige train --resume DIR` continues it: scene, its flags and the training
/// config from DIR/config.json (`threads` > 0 replaces the thread count, which changes no
/// result). Throws UsageError naming what is missing or finished.
RunOptions resume_options(const std::string& dir, int threads);

/// Whether the run in `dir` finished (its summary.json says "completed": true).
bool run_completed(const std::string& dir);

/// Runs and returns the summary (also written to out/summary.json). Bad input throws UsageError
/// before any file is written; a failure mid-run writes a summary with "completed": false and
/// rethrows.
nlohmann::json run_training(const RunOptions& o);

}  // namespace ige::app
