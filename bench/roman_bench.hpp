#pragma once
/// ROMAN lab throughput: the gating env (skills, 1 kHz Bullet multibody per env, Embree camera)
/// with the oracle policy, against raw Bullet stepping and raw Embree, in the same process with
/// the same threads.
///
/// physics_ratio: of the engine's per-env work (the scene's systems, timed per env), the share
/// spent inside Bullet's stepSimulation on the env worlds, timed around each step in the same
/// run: 1.0 would mean skills, IK, state write-back, perception and OI states cost nothing.
/// utilisation: that per-env work over threads x wall time (idle from the static partition of
/// unequal envs over threads, and the schedule's own cost, lower it). raw_twin_ratio: the engine's
/// physics steps/s against a twin env's worlds stepped by a bare stepSimulation loop from the same
/// reset (its arm holds still, so it has fewer contacts to solve; a reference, not the gate).
#include <cstdint>

#include "scenes/roman/roman_env.hpp"

namespace ige::bench {

struct RomanBenchResult {
  int envs = 0, threads = 0, decisions = 0, decision_steps = 0;
  double decisions_per_s = 0, physics_steps_per_s = 0;
  double physics_ratio = 0;    ///< share of per-env work inside Bullet's step (see above)
  double utilisation = 0;      ///< per-env work / (threads x wall time)
  double raw_steps_per_s = 0;  ///< the raw twin's physics steps/s
  double raw_twin_ratio = 0;
  double rays_per_s = 0, baseline_rays_per_s = 0, vision_ratio = 0;  ///< bench_vision on the lab
  double bytes_per_env = 0;
  uint64_t hash = 0;  ///< state hash after the timed decisions
};

/// Times `decisions` decisions of `envs` envs from reset(seed) with the oracle's actions.
RomanBenchResult bench_roman(const roman::Config& cfg, int envs, int threads, int decisions,
                             uint64_t seed = 0);

}  // namespace ige::bench
