#include "bench/roman_bench.hpp"

#include <algorithm>
#include <chrono>

#include "bench/vision_bench.hpp"
#include "scenes/roman/perception.hpp"

namespace ige::bench {
namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
void oracle_decisions(roman::RomanEnv& env, int decisions, std::vector<int32_t>& act) {
  for (int d = 0; d < decisions; ++d) {
    for (int i = 0; i < env.num_envs(); ++i)
      act[static_cast<size_t>(i)] = roman::oracle_action(env.oi(i));
    env.step(act);
  }
}
}  // namespace

RomanBenchResult bench_roman(const roman::Config& given, int envs, int threads, int decisions,
                             uint64_t seed, bool with_vision_bench) {
  const roman::Config cfg = given.resolved();
  RomanBenchResult r;
  r.arm = cfg.arm;
  r.envs = envs;
  r.threads = threads;
  r.decisions = decisions;
  r.decision_steps = cfg.decision_steps;
  Executor exec(threads);

  // The engine: full decisions (skills, physics, perception, OI states, observations).
  roman::RomanEnv env(cfg, envs, exec);
  env.reset(seed);
  std::vector<int32_t> act(static_cast<size_t>(envs));
  auto skipped = [&] {
    double n = 0;
    for (int i = 0; i < envs; ++i) n += static_cast<double>(env.physics().skipped_steps(i));
    return n;
  };
  const double skipped0 = skipped();
  auto t0 = Clock::now();
  oracle_decisions(env, decisions, act);
  const double engine_s = seconds_since(t0);
  const double steps = static_cast<double>(envs) * decisions * cfg.decision_steps;
  r.decisions_per_s = static_cast<double>(envs) * decisions / engine_s;
  r.physics_steps_per_s = steps / engine_s;
  r.skipped_share = (skipped() - skipped0) / steps;
  r.hash = env.state_hash();
  r.bytes_per_env = env.bytes_per_env();

  // Where the time goes: the same number of decisions again with the schedule's profiling on.
  env.schedule().set_profiling(true);
  env.schedule().reset_profile();
  auto t1 = Clock::now();
  oracle_decisions(env, decisions, act);
  const double profiled_s = seconds_since(t1);
  env.schedule().set_profiling(false);
  r.profile = env.schedule().profile();
  double total = 0, step = 0;
  const auto& systems = env.schedule().systems();
  for (const auto& [name, sec] : r.profile) {
    for (const auto& s : systems)
      if (s.name == name) total += sec;  // top-level nodes only: a loop's time holds its members'
    if (name == "physics_step") step += sec;
  }
  r.physics_ratio = total > 0 ? step / total : 0;
  r.utilisation = total / (profiled_s * std::min(threads, envs));

  // The raw twin: the same worlds from the same reset, stepped by a bare loop.
  {
    roman::Config raw_cfg = cfg;
    raw_cfg.use_vision = false;
    roman::RomanEnv twin(raw_cfg, envs, exec);
    twin.reset(seed);
    auto t2 = Clock::now();
    twin.raw_physics_steps(decisions * cfg.decision_steps);
    const double raw_s = seconds_since(t2);
    r.raw_steps_per_s = steps / raw_s;
    r.raw_twin_ratio = r.physics_steps_per_s / r.raw_steps_per_s;
  }

  // Vision on the lab's own shapes (the state the timed decisions left), against raw Embree.
  if (with_vision_bench) {
    vision::VisionConfig vc;
    vc.camera = roman::robot_camera();
    for (int p = 0; p < comp::kNumPerceived; ++p) vc.tracked.emplace_back(roman::perceived_name(p));
    VisionBenchResult v = bench_vision(*env.capability<SceneGeometry>(), envs, threads, vc);
    r.rays_per_s = v.rays_per_s;
    r.baseline_rays_per_s = v.baseline_rays_per_s;
    r.vision_ratio = v.vision_ratio;
  }
  return r;
}

}  // namespace ige::bench
