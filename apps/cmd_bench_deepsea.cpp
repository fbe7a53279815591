// `ige bench deepsea`: env-steps/s of the DeepSea vector env against its raw twin.
#include <nlohmann/json.hpp>
#include <thread>

#include "apps/command.hpp"
#include "bench/deepsea_bench.hpp"
#include "engine/error.hpp"
#include "scenes/deepsea/deepsea.hpp"
#include "scenes/registry.hpp"

namespace ige::app {
namespace {

struct Options {
  SceneFlags scene;
  int envs = 0, threads = 0, steps = 0, repeats = 3;
  bool json = false;
};

void run(const Options& o) {
  SceneArgs args = o.scene.args();
  check_scene_args(deepsea::scene_info(), args);
  deepsea::Config cfg = deepsea::parse_config(args);
  if (cfg.stochastic) throw UsageError("--stochastic: the bench times the deterministic variants");
  if (o.envs < 0 || o.threads < 0 || o.steps < 0)
    throw UsageError("--envs, --threads and --steps must be positive");
  if (o.repeats < 1) throw UsageError("--repeats must be at least 1");
  std::vector<int> envs =
      o.envs ? std::vector<int>{o.envs} : std::vector<int>{1, 64, 1024, 4096, 16384};
  std::vector<int> threads = o.threads ? std::vector<int>{o.threads} : std::vector<int>{1, 2};
  for (int e : envs)
    for (int t : threads) {
      auto r = bench::bench_deepsea(cfg, e, t, o.steps, o.repeats);
      nlohmann::json j{{"bench", deepsea::scene_info().name},
                       {"variant", deepsea::variant_name(cfg.variant)},
                       {"size", cfg.size},
                       {"envs", r.envs},
                       {"threads", r.threads},
                       {"steps", r.steps},
                       {"env_steps_per_s", r.env_steps_per_s},
                       {"baseline_steps_per_s", r.baseline_steps_per_s},
                       {"ratio", r.ratio},
                       {"bytes_per_env", r.bytes_per_env},
                       {"hash", std::to_string(r.hash)},
                       {"baseline_match", r.baseline_match},
                       {"hardware_threads", std::thread::hardware_concurrency()}};
      if (o.json)
        print_json_line(j.dump());
      else
        std::printf(
            "envs=%6d threads=%d  engine %.3g steps/s  baseline %.3g  ratio %.2f  %.0f B/env  hash "
            "%s\n",
            r.envs, r.threads, r.env_steps_per_s, r.baseline_steps_per_s, r.ratio, r.bytes_per_env,
            std::to_string(r.hash).c_str());
    }
}

BenchRegistrar reg(deepsea::scene_info().name, [](CLI::App& bench) {
  auto o = std::make_shared<Options>();
  auto* cmd = bench.add_subcommand(
      deepsea::scene_info().name,
      "DeepSea env-steps/s, engine vs a plain-array twin in the same run (ratio = engine / "
      "baseline). Without --envs / --threads: sweeps envs {1, 64, 1024, 4096, 16384} x threads {1, "
      "2}.");
  o->scene.add_to(cmd, deepsea::scene_info().name, {"scene"});
  cmd->add_option("--envs", o->envs, "Env instances (default: sweep)");
  cmd->add_option("--threads", o->threads, "Threads (default: sweep 1, 2)");
  cmd->add_option("--steps", o->steps, "Steps per timed run (default: about 5e7 env-steps)");
  cmd->add_option("--repeats", o->repeats, "Timed runs, best kept")->capture_default_str();
  cmd->add_flag("--json", o->json, "One JSON row per run");
  cmd->callback([o] { run(*o); });
});

}  // namespace
}  // namespace ige::app
