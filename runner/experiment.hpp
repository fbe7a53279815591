#pragma once
/// The experiment grid (`ige experiment`): training runs over methods x sizes x lambdas x seeds
/// (ROMAN: methods x lambdas x seeds of one case) through run_training, and the paper's figures
/// as PNG (matplotlib via scripts/plot_experiment.py) with the CSV behind each figure. A run
/// whose folder holds a completed summary of the same config is kept, and a killed one of the
/// same config goes on from its resume file, so a killed experiment resumes on rerun.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "runner/spec.hpp"

namespace ige::run {

struct ExperimentSpec {
  RunRequest base;  ///< every run's request before the grid sets method, size, lambda and seed
  bool sizes_given = false;      ///< --sizes was given
  bool env_steps_given = false;  ///< --env-steps was given
  std::string methods = "rl,ige", sizes = "8", lambdas, plot_script, python = "/usr/bin/python3";
  std::string seeds = "paper";  ///< paper, N, or one count per --sizes entry
  std::string size_steps;       ///< env steps per --sizes entry (empty: --env-steps for all)
  std::string out = "runs/experiment";
  bool quiet = false;
  /// Polled at every update boundary of the run in progress: true stops that run (resumable)
  /// and the grid after it; run_experiment then returns {"interrupted": true, ...}.
  std::function<bool()> stop_requested;
};

/// Runs the grid (under mpirun: the runs dealt out over the ranks) and returns what it wrote
/// (rank 0; the others return null). Throws UsageError before the first run on a bad value.
nlohmann::json run_experiment(const ExperimentSpec& e);

}  // namespace ige::run
