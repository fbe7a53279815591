#pragma once
/// One training run as `ige train` and `ige experiment` do it: resolve the config (defaults <
/// scene defaults < --config file < flags), make the envs, the LLM rating service and the
/// intrinsic modules, train, and write DIR/config.json, DIR/metrics.csv, DIR/checkpoint/ and
/// DIR/summary.json.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "apps/command.hpp"
#include "trainers/config.hpp"

namespace ige::app {

/// The flags of `ige train` (also used by `ige experiment` and `ige bench train`).
struct TrainFlags {
  SceneFlags scene;
  // Values bound to the flags; add_to sets each to its default (trainers/config.hpp's, under the
  // help scene's train_defaults), and resolve() takes only the flags given.
  std::string method, llm, llm_url, llm_model, dictionary, config_file;
  std::string out;
  double lambda = 0, lambda_count = 0, lambda_icm = 0, lambda_rnd = 0;
  double llm_error_rate = 0, llm_backoff = 0, llm_timeout = 0, decay_fraction = 0, lr = 0;
  int llm_retries = 0, llm_max_in_flight = 0, envs = 0, threads = 0, eval_envs = 0, evals = 0;
  int rollout_steps = 0, epochs = 0, minibatches = 0;
  long long env_steps = 0;
  unsigned long long seed = 0;
  bool llm_cot = false, quiet = false;
  CLI::App* cmd = nullptr;

  /// Adds the flags; `with_out` adds --out (not for the bench).
  void add_to(CLI::App* c, bool with_out = true);
  /// Whether the user gave --name.
  bool given(const std::string& name) const;
  /// The resolved config for `scene`.
  train::TrainConfig resolve() const;
};

struct RunOptions {
  std::string scene;
  SceneArgs args;
  train::TrainConfig config;
  std::string out;       ///< the run folder
  bool progress = true;  ///< progress on stderr (a bar on a terminal, lines otherwise)
  std::string policy;    ///< "" (PPO), "llm-argmax" or "llm-cot-argmax" (no training)
  std::string label;     ///< prefix of progress lines
};

/// Runs and returns the summary (also written to out/summary.json). Bad input throws UsageError
/// before any file is written; a failure mid-run writes a summary with "completed": false and
/// rethrows.
nlohmann::json run_training(const RunOptions& o);

}  // namespace ige::app
