#pragma once
/// A training run as one object: run_training(spec, callbacks) assembles it (envs, split over MPI
/// ranks when asked, the LLM rating service, the intrinsic modules, the trainer), records it
/// (runner/record.hpp: config, metrics, updates, checkpoints, resume files, summary) and
/// summarizes it. `ige train`, `ige experiment`, `ige bench train` and Python's ige.train are
/// faces of this one function.
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "runner/spec.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/ppo.hpp"

namespace ige::run {

/// What a face hears from a run, and how it stops one. Every callback is optional and is called
/// on the thread that called run_training, on the writing rank only (stop_requested on every
/// rank: under MPI each rank must answer the same).
struct RunCallbacks {
  std::function<void(int64_t done, int64_t total)> on_progress;  ///< env steps, after each update
  std::function<void(const train::MetricsRow&)> on_eval;         ///< each evaluation's row
  std::function<void(const train::UpdateStats&)> on_update;      ///< each PPO update's row
  std::function<void(const std::string&)> on_message;            ///< a line worth telling
  /// Polled at every update's boundary (after its evaluation, if any): true ends the run there,
  /// resumable (the
  /// resume file is written even without --checkpoint-every), with summary.json
  /// "completed": false, "interrupted": true.
  std::function<bool()> stop_requested;
};

/// The run's parts, made and checked before any file is written.
struct AssembledRun {
  std::unique_ptr<Executor> exec;
  std::unique_ptr<VecEnv> env, eval_env;
  std::unique_ptr<llm::RatingService> ratings;
  std::string dictionary;                      ///< the dictionary file ("" without an LLM)
  std::unique_ptr<train::PpoTrainer> trainer;  ///< null for an LLM policy
};

/// The envs (`spec.comm` of several ranks: this rank's share in DistributedVecEnvs), the rating
/// service (its dictionary `dictionary`, default DIR/dictionary.sqlite), the modules and the
/// trainer. `with_eval` false: no eval envs (the bench). Throws UsageError on bad input.
AssembledRun assemble(const RunSpec& spec, bool with_eval = true);

/// Runs and returns the summary (also written to out/summary.json). Bad input throws UsageError
/// before any file is written; a failure mid-run writes a summary with "completed": false and
/// rethrows; a stop (RunCallbacks::stop_requested) returns the summary with "interrupted": true.
nlohmann::json run_training(const RunSpec& spec, const RunCallbacks& callbacks = {});

/// The run in `dir` as `ige train --resume DIR` continues it: scene, its flags and the training
/// config from DIR/config.json (`threads` > 0 replaces the thread count, which changes no
/// result). `env_steps` > 0 sets a new budget: a finished run is then extended from its final
/// state (checkpoint/final.bin), an interrupted one goes on to it. The LR annealing and the IGE
/// weight w_i follow the new budget from the resume point on (what a run of that budget has at
/// that update: both step back up), the updates before stay as trained. Throws UsageError naming
/// what is missing, finished (without a larger --env-steps) or too small.
RunSpec resume_spec(const std::string& dir, int threads, int64_t env_steps = 0);

/// The command that resumes the run in `dir`: "ige train --resume DIR", after "mpirun -np R"
/// for a run split over R > 1 ranks.
std::string resume_command(const std::string& dir, int ranks = 1);

}  // namespace ige::run
