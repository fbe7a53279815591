// `ige bench roman`: decisions/s and physics steps/s of the ROMAN lab against raw Bullet, and its
// camera against raw Embree.
#include <nlohmann/json.hpp>
#include <thread>

#include "apps/command.hpp"
#include "bench/roman_bench.hpp"
#include "engine/error.hpp"

namespace ige::app {
namespace {

struct Options {
  SceneFlags scene;
  int envs = 0, threads = 0, decisions = 2;
  uint64_t seed = 0;
  bool json = false;
};

void run(const Options& o) {
  roman::Config cfg = roman::parse_config(o.scene.args());
  if (o.envs < 0 || o.threads < 0) throw UsageError("--envs and --threads must be positive");
  if (o.decisions < 1) throw UsageError("--decisions must be at least 1");
  std::vector<int> envs = o.envs ? std::vector<int>{o.envs} : std::vector<int>{1, 16, 64, 256};
  std::vector<int> threads = o.threads ? std::vector<int>{o.threads} : std::vector<int>{1, 2};
  for (int e : envs)
    for (int t : threads) {
      auto r = bench::bench_roman(cfg, e, t, o.decisions, o.seed);
      nlohmann::json j{{"bench", "roman"},
                       {"case", cfg.case_id},
                       {"envs", r.envs},
                       {"threads", r.threads},
                       {"decisions", r.decisions},
                       {"decision_steps", r.decision_steps},
                       {"decisions_per_s", r.decisions_per_s},
                       {"physics_steps_per_s", r.physics_steps_per_s},
                       {"physics_ratio", r.physics_ratio},
                       {"utilisation", r.utilisation},
                       {"raw_steps_per_s", r.raw_steps_per_s},
                       {"raw_twin_ratio", r.raw_twin_ratio},
                       {"rays_per_s", r.rays_per_s},
                       {"baseline_rays_per_s", r.baseline_rays_per_s},
                       {"vision_ratio", r.vision_ratio},
                       {"bytes_per_env", r.bytes_per_env},
                       {"hash", std::to_string(r.hash)},
                       {"hardware_threads", std::thread::hardware_concurrency()}};
      if (o.json)
        print_json_line(j.dump());
      else
        std::printf(
            "envs=%4d threads=%d  %.3g decisions/s  %.3g physics steps/s  physics_ratio %.2f  raw "
            "twin %.3g (%.2f)  %.3g rays/s  vision_ratio %.2f  %.0f B/env  hash %s\n",
            r.envs, r.threads, r.decisions_per_s, r.physics_steps_per_s, r.physics_ratio,
            r.raw_steps_per_s, r.raw_twin_ratio, r.rays_per_s, r.vision_ratio, r.bytes_per_env,
            std::to_string(r.hash).c_str());
    }
}

BenchRegistrar reg("roman", [](CLI::App& bench) {
  auto o = std::make_shared<Options>();
  auto* cmd = bench.add_subcommand(
      "roman",
      "ROMAN lab: decisions/s, physics steps/s, physics_ratio (share of thread time inside "
      "Bullet's step), raw twin, rays/s and vision_ratio (vs raw Embree), bytes/env, hash. "
      "Without --envs / --threads: sweeps envs {1, 16, 64, 256} x threads {1, 2}.");
  o->scene.add_to(cmd, "roman");
  cmd->add_option("--envs", o->envs, "Env instances (default: sweep)");
  cmd->add_option("--threads", o->threads, "Threads (default: sweep 1, 2)");
  cmd->add_option("--decisions", o->decisions, "Timed decisions")->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed")->capture_default_str();
  cmd->add_flag("--json", o->json, "One JSON row per run");
  cmd->callback([o] { run(*o); });
});

}  // namespace
}  // namespace ige::app
