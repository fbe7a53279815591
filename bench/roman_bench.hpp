#pragma once
/// ROMAN lab throughput: the gating env (skills, 1 kHz Bullet per env, perception) with the
/// oracle policy, against raw Bullet stepping and raw Embree, in the same process with the same
/// threads, for one arm model (roman::ArmMode).
///
/// The timed pass runs with the schedule's profiling off; a second pass of the same length, from
/// the state the first left, runs with it on and gives the shares:
/// physics_ratio: of the time in the scene's systems (summed over threads), the share in the
/// physics_step member (Bullet's stepSimulation); 1.0 would mean skills, IK, write-back,
/// perception and OI states cost nothing. utilisation: that system time over threads x wall time
/// of the profiled pass (idle threads and the schedule's own cost lower it). raw_twin_ratio: the
/// engine's physics steps/s against a twin env's worlds stepped by a bare stepSimulation loop
/// from the same reset (its arm holds still, so it has fewer contacts: a reference, not a gate).
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "scenes/roman/roman_env.hpp"

namespace ige::bench {

struct RomanBenchResult {
  roman::ArmMode arm = roman::ArmMode::kKinematic;
  int envs = 0, threads = 0, decisions = 0, decision_steps = 0;
  double decisions_per_s = 0, physics_steps_per_s = 0;
  /// Of the timed physics steps, the share that took the quiet path (nothing awake near the arm,
  /// nothing grasped).
  double skipped_share = 0;
  double physics_ratio = 0;    ///< share of system time inside Bullet's step (see above)
  double utilisation = 0;      ///< system time / (threads x wall time), profiled pass
  double raw_steps_per_s = 0;  ///< the raw twin's physics steps/s
  double raw_twin_ratio = 0;
  double rays_per_s = 0, baseline_rays_per_s = 0, vision_ratio = 0;  ///< bench_vision on the lab
  double bytes_per_env = 0;
  uint64_t hash = 0;  ///< state hash after the timed decisions
  /// Seconds per system (substep members included), profiled pass.
  std::vector<std::pair<std::string, double>> profile;
};

/// Times `decisions` decisions of `envs` envs from reset(seed) with the oracle's actions.
/// `with_vision_bench`: also time bench_vision on the lab's shapes.
RomanBenchResult bench_roman(const roman::Config& cfg, int envs, int threads, int decisions,
                             uint64_t seed = 0, bool with_vision_bench = true);

}  // namespace ige::bench
