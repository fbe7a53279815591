#include "bench/roman_bench.hpp"

#include <algorithm>
#include <chrono>

#include "bench/vision_bench.hpp"

namespace ige::bench {

RomanBenchResult bench_roman(const roman::Config& cfg, int envs, int threads, int decisions,
                             uint64_t seed) {
  using Clock = std::chrono::steady_clock;
  RomanBenchResult r;
  r.envs = envs;
  r.threads = threads;
  r.decisions = decisions;
  r.decision_steps = cfg.decision_steps;
  Executor exec(threads);

  // The engine: full decisions (skills, physics, perception, OI states, observations).
  roman::RomanEnv env(cfg, envs, exec);
  env.reset(seed);
  env.set_physics_timing(true);
  std::vector<int32_t> act(static_cast<size_t>(envs));
  auto t0 = Clock::now();
  for (int d = 0; d < decisions; ++d) {
    for (int i = 0; i < envs; ++i) act[static_cast<size_t>(i)] = roman::oracle_action(env.oi(i));
    env.step(act);
  }
  const double engine_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const double steps = static_cast<double>(envs) * decisions * cfg.decision_steps;
  r.decisions_per_s = static_cast<double>(envs) * decisions / engine_s;
  r.physics_steps_per_s = steps / engine_s;
  const int used = std::min(threads, envs);
  r.physics_ratio = env.physics_seconds() / env.env_work_seconds();
  r.utilisation = env.env_work_seconds() / (engine_s * used);
  r.hash = env.state_hash();
  r.bytes_per_env = env.bytes_per_env();

  // The raw twin: the same worlds from the same reset, stepped by a bare loop.
  {
    roman::Config raw_cfg = cfg;
    raw_cfg.use_vision = false;
    roman::RomanEnv twin(raw_cfg, envs, exec);
    twin.reset(seed);
    auto t1 = Clock::now();
    twin.raw_physics_steps(decisions * cfg.decision_steps);
    const double raw_s = std::chrono::duration<double>(Clock::now() - t1).count();
    r.raw_steps_per_s = steps / raw_s;
    r.raw_twin_ratio = r.physics_steps_per_s / r.raw_steps_per_s;
  }

  // Vision on the lab's own shapes (the state the timed decisions left), against raw Embree.
  vision::VisionConfig vc;
  vc.noise_cm = cfg.noise_cm;
  for (int p = 0; p < comp::kNumPerceived; ++p) vc.tracked.emplace_back(roman::perceived_name(p));
  VisionBenchResult v = bench_vision(*env.geometry(), envs, threads, vc);
  r.rays_per_s = v.rays_per_s;
  r.baseline_rays_per_s = v.baseline_rays_per_s;
  r.vision_ratio = v.vision_ratio;
  return r;
}

}  // namespace ige::bench
