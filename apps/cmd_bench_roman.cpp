// `ige bench roman`: decisions/s and physics steps/s of the ROMAN lab against raw Bullet, and its
// camera against raw Embree.
#include <nlohmann/json.hpp>
#include <thread>

#include "apps/command.hpp"
#include "bench/roman_bench.hpp"
#include "engine/error.hpp"
#include "scenes/registry.hpp"
#include "scenes/roman/roman_env.hpp"

namespace ige::app {
namespace {

struct Options {
  SceneFlags scene;
  int envs = 0, threads = 0, decisions = 20;
  uint64_t seed = 0;
  bool json = false;
};

nlohmann::json mode_json(const bench::RomanBenchResult& r) {
  nlohmann::json prof = nlohmann::json::object();
  for (const auto& [name, sec] : r.profile) prof[name] = sec;
  return {{"arm", roman::arm_mode_name(r.arm)},
          {"decisions_per_s", r.decisions_per_s},
          {"physics_steps_per_s", r.physics_steps_per_s},
          {"skipped_share", r.skipped_share},
          {"physics_ratio", r.physics_ratio},
          {"utilisation", r.utilisation},
          {"raw_steps_per_s", r.raw_steps_per_s},
          {"raw_twin_ratio", r.raw_twin_ratio},
          {"bytes_per_env", r.bytes_per_env},
          {"hash", std::to_string(r.hash)},
          {"profile_s", prof}};
}

void run(const Options& o) {
  const SceneArgs args = o.scene.args();
  check_scene_args(roman::scene_info(), args);
  roman::Config cfg = roman::parse_config(args);
  if (o.envs < 0 || o.threads < 0) throw UsageError("--envs and --threads must be positive");
  if (o.decisions < 1) throw UsageError("--decisions must be at least 1");
  std::vector<int> envs = o.envs ? std::vector<int>{o.envs} : std::vector<int>{1, 16, 64, 256};
  std::vector<int> threads = o.threads ? std::vector<int>{o.threads} : std::vector<int>{1, 2};
  // Both arm models side by side unless --arm names one; the row's top-level figures are the
  // named model's, else the fast (kinematic) one's, the model the README's training runs use.
  std::vector<roman::ArmMode> arms = {cfg.arm};
  if (!args.count("arm")) arms = {roman::ArmMode::kKinematic, roman::ArmMode::kDynamic};
  for (int e : envs)
    for (int t : threads) {
      std::vector<bench::RomanBenchResult> rs;
      for (roman::ArmMode arm : arms) {
        roman::Config c = cfg;
        c.arm = arm;
        rs.push_back(bench::bench_roman(c, e, t, o.decisions, o.seed, rs.empty()));
      }
      const auto& r = rs.front();
      nlohmann::json j = mode_json(r);
      j["bench"] = roman::scene_info().name;
      j["case"] = cfg.case_id;
      j["envs"] = r.envs;
      j["threads"] = r.threads;
      j["decisions"] = r.decisions;
      j["decision_steps"] = r.decision_steps;
      j["perception"] = cfg.use_vision ? "camera" : "truth";
      j["rays_per_s"] = r.rays_per_s;
      j["baseline_rays_per_s"] = r.baseline_rays_per_s;
      j["vision_ratio"] = r.vision_ratio;
      j["hardware_threads"] = std::thread::hardware_concurrency();
      nlohmann::json modes = nlohmann::json::array();
      for (const auto& m : rs) modes.push_back(mode_json(m));
      j["modes"] = modes;
      if (rs.size() > 1) j["speedup_vs_other_arm"] = r.decisions_per_s / rs[1].decisions_per_s;
      if (o.json) {
        print_json_line(j.dump());
        continue;
      }
      for (const auto& m : rs)
        std::printf(
            "envs=%4d threads=%d arm=%-9s %.3g decisions/s  %.3g physics steps/s  skipped %.2f  "
            "physics_ratio %.2f  utilisation %.2f  raw twin %.3g (%.2f)  %.0f B/env  hash %s\n",
            m.envs, m.threads, roman::arm_mode_name(m.arm), m.decisions_per_s,
            m.physics_steps_per_s, m.skipped_share, m.physics_ratio, m.utilisation,
            m.raw_steps_per_s, m.raw_twin_ratio, m.bytes_per_env, std::to_string(m.hash).c_str());
      std::printf("  vision: %.3g rays/s, vision_ratio %.2f\n", r.rays_per_s, r.vision_ratio);
    }
}

BenchRegistrar reg(roman::scene_info().name, [](CLI::App& bench) {
  auto o = std::make_shared<Options>();
  auto* cmd = bench.add_subcommand(
      roman::scene_info().name,
      "ROMAN lab: decisions/s, physics steps/s, physics_ratio (share of system time inside "
      "Bullet's step), utilisation, raw twin, rays/s and vision_ratio (vs raw Embree), "
      "bytes/env, hash, a profile per system; both arm models side by side unless --arm names "
      "one. Without --envs / --threads: sweeps envs {1, 16, 64, 256} x threads {1, 2}.");
  o->scene.add_to(cmd, roman::scene_info().name, {"scene"});
  cmd->add_option("--envs", o->envs, "Env instances (default: sweep)");
  cmd->add_option("--threads", o->threads, "Threads (default: sweep 1, 2)");
  cmd->add_option("--decisions", o->decisions,
                  "Timed decisions (the first ones after a reset, with nothing asleep yet, cost "
                  "the most)")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed")->capture_default_str();
  cmd->add_flag("--json", o->json, "One JSON row per run");
  cmd->callback([o] { run(*o); });
});

}  // namespace
}  // namespace ige::app
