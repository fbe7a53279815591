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
  std::string method = "rl", llm = "rules", llm_url, llm_model = "gpt-4", dictionary, config_file;
  std::string out;
  double lambda = 0.1, lambda_count = 0.1, lambda_icm = 0.1, lambda_rnd = 0.1;
  double llm_error_rate = 0, llm_backoff = 0.5, llm_timeout = 30, decay_fraction = 1, lr = 1e-3;
  int llm_retries = 5, llm_max_in_flight = 8, envs = 1024, threads = 2, eval_envs = 32, evals = 20;
  int rollout_steps = 16, epochs = 4, minibatches = 4;
  long long env_steps = 2000000;
  unsigned long long seed = 1;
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
