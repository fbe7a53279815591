#pragma once
/// DeepSea throughput: the engine's vector env against its raw twin, a plain-array loop with the
/// same dynamics, observations and auto-reset, run in the same process with the same threads.
#include <cstdint>
#include <string>

#include "scenes/deepsea/deepsea.hpp"

namespace ige::bench {

struct DeepSeaBenchResult {
  int envs = 0, threads = 0, steps = 0;
  double env_steps_per_s = 0, baseline_steps_per_s = 0, ratio = 0, bytes_per_env = 0;
  uint64_t hash = 0;
  bool baseline_match = false;  ///< the twin ended in the same observations and rewards
};

/// Times `steps` steps (0: enough for about 5e7 env-steps) of each, best of `repeats`.
DeepSeaBenchResult bench_deepsea(const deepsea::Config& cfg, int envs, int threads, int steps,
                                 int repeats = 3);

}  // namespace ige::bench
