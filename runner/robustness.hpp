#pragma once
/// The robustness grid (`ige robustness`): every model (trained ROMAN runs, and the oracle or
/// random policy by name) over task cases x gating-observation noise, as the paper's robustness
/// figure. Each cell is an evaluation (runner/evaluation.hpp) on a fresh env set. Finished cells
/// go to a journal, DIR/robustness.cells.jsonl, one line each, written and fsync'ed before the
/// next cell starts; a rerun reuses every journal cell whose key (the model's checkpoint hash,
/// case, noise, episodes, seed, env count, greedy, scene flags, the scene's revision and the
/// evaluation loop's) matches and computes the rest. DIR/robustness.csv is rewritten from the
/// journal in grid order after every cell (temporary file, fsync, rename), so a killed and
/// resumed grid gives the same CSV as an unbroken one.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenes/scene_args.hpp"

namespace ige::run {

/// The grid's scene (its `case` and `noise-cm` flags are the grid's axes), found through the
/// registry (scenes/registry.hpp).
inline constexpr const char* kRobustnessScene = "roman";

struct RobustnessSpec {
  SceneArgs scene_args;  ///< over every model's own flags (without case and noise-cm)
  std::vector<std::string> runs;
  std::string cases = "1-7", noise = "0,0.5,1,1.5,2", out = "runs/robustness";
  std::string plot_script, python = "/usr/bin/python3";
  int episodes = 100, envs = 0, threads = 2;
  uint64_t seed = 0;
  bool greedy = false, quiet = false;
  /// Polled before each cell (one process only): true stops the grid there, every finished
  /// cell kept in the journal; run_robustness then returns {"interrupted": true, ...}.
  std::function<bool()> stop_requested;
};

/// Runs the grid and returns what it wrote (rank 0; the others return null).
nlohmann::json run_robustness(const RobustnessSpec& o);

}  // namespace ige::run
