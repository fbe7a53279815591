// `ige eval`: runs a fixed policy (oracle or random) for a number of episodes and prints the
// success rate, mean extrinsic return and mean episode length (decisions).
#include <map>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <memory>

#include "apps/command.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "scenes/registry.hpp"
#include "scenes/roman/roman_env.hpp"

namespace ige::app {
namespace {

struct EvalOptions {
  SceneFlags scene;
  std::string policy = "oracle";
  int episodes = 20;
  int envs = 0;
  int threads = 2;
  uint64_t seed = 0;
  bool json = false;
};

void run_eval(const EvalOptions& o) {
  if (o.policy != "oracle" && o.policy != "random")
    throw UsageError("--policy: unknown policy '" + o.policy + "'; allowed: oracle, random");
  if (o.episodes < 1) throw UsageError("--episodes must be at least 1");
  if (o.threads < 1) throw UsageError("--threads must be at least 1");
  if (o.envs < 0) throw UsageError("--envs must be at least 1 (0: one per episode, up to 64)");
  const int envs = o.envs > 0 ? std::min(o.envs, o.episodes) : std::min(o.episodes, 64);
  Executor exec(o.threads);
  auto env = make_env(o.scene.scene(), o.scene.args(), envs, exec);
  const auto* roman_env = dynamic_cast<const roman::RomanEnv*>(env.get());
  if (o.policy == "oracle" && !roman_env)
    throw UsageError("--policy oracle: only --scene roman has an oracle; use --policy random");

  // Rounds of `envs` episodes, one per env, each round from its own seed, so the result depends
  // on the seed and --envs but not on --threads.
  int done_total = 0, successes = 0;
  std::map<std::string, int> stuck;
  double return_sum = 0, decision_sum = 0;
  std::vector<int32_t> actions(static_cast<size_t>(envs));
  std::vector<Pcg32> policy_rng(static_cast<size_t>(envs));
  for (int round = 0; done_total < o.episodes; ++round) {
    const int want = std::min(envs, o.episodes - done_total);
    env->reset(o.seed + static_cast<uint64_t>(round) * 1000003ull);
    for (int i = 0; i < envs; ++i)
      policy_rng[static_cast<size_t>(i)] =
          Pcg32::from(o.seed ^ 0x9E3779B97F4A7C15ull, static_cast<uint64_t>(round * envs + i));
    std::vector<uint8_t> finished(static_cast<size_t>(envs), 0), success(finished);
    std::vector<double> ret(static_cast<size_t>(envs), 0.0);
    std::vector<int> len(static_cast<size_t>(envs), 0);
    int remaining = want;
    while (remaining > 0) {
      for (int i = 0; i < envs; ++i) {
        size_t u = static_cast<size_t>(i);
        actions[u] = o.policy == "oracle" ? roman::oracle_action(roman_env->oi(i))
                                          : static_cast<int32_t>(policy_rng[u].below(
                                                static_cast<uint32_t>(env->action_space().n)));
      }
      env->step(actions);
      for (int i = 0; i < want; ++i) {
        size_t u = static_cast<size_t>(i);
        if (finished[u]) continue;
        ret[u] += env->rewards()[u];
        ++len[u];
        if (env->terminated()[u] || env->truncated()[u]) {
          finished[u] = 1;
          --remaining;
          // Judged now: the scene may look at the state the episode ended in.
          success[u] = env->is_success(i, ret[u]) ? 1 : 0;
          // Where a failed ROMAN episode stuck: the first sub-task its last state had not done.
          if (roman_env && !success[u])
            ++stuck[roman::skill_name(roman::oracle_action(roman_env->oi_after_step(i)))];
        }
      }
    }
    for (int i = 0; i < want; ++i) {
      size_t u = static_cast<size_t>(i);
      successes += success[u];
      return_sum += ret[u];
      decision_sum += len[u];
    }
    done_total += want;
  }
  nlohmann::json row{{"scene", o.scene.scene()},
                     {"policy", o.policy},
                     {"variant", env->task().variant},
                     {"episodes", done_total},
                     {"success_rate", static_cast<double>(successes) / done_total},
                     {"mean_return", return_sum / done_total},
                     {"mean_decisions", decision_sum / done_total},
                     {"seed", o.seed}};
  auto args = o.scene.args();
  if (roman_env) {
    row["case"] = roman_env->config().case_id;
    row["noise_cm"] = roman_env->config().noise_cm;
    row["skill_noise_cm"] = roman_env->config().skill_noise_cm;
    row["arm"] = roman::arm_mode_name(roman_env->config().arm);
    row["perception"] = roman_env->config().use_vision ? "camera" : "truth";
    row["failed_at"] = stuck;  // failed episodes by the sub-task they did not get done
  }
  if (o.json)
    print_json_line(row.dump());
  else
    std::printf("%s %s %s: success %.3f, mean return %.3f, mean decisions %.1f over %d episodes\n",
                o.scene.scene().c_str(), env->task().variant.c_str(), o.policy.c_str(),
                static_cast<double>(successes) / done_total, return_sum / done_total,
                decision_sum / done_total, done_total);
}

CommandRegistrar reg("eval", [](CLI::App& app) {
  auto o = std::make_shared<EvalOptions>();
  auto* cmd = app.add_subcommand(
      "eval",
      "Run a fixed policy for --episodes episodes and print success_rate, mean_return, "
      "mean_decisions. Policies: oracle (roman: the next skill the case needs, from the true OI "
      "states) and random (uniform actions).");
  o->scene.add_to(cmd, "roman");
  cmd->add_option("--policy", o->policy, "oracle or random")->capture_default_str();
  cmd->add_option("--episodes", o->episodes, "Episodes to run")->capture_default_str();
  cmd->add_option("--envs", o->envs,
                  "Env instances run side by side (default: one per episode, up to 64)");
  cmd->add_option("--threads", o->threads, "Threads")->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed")->capture_default_str();
  cmd->add_flag("--json", o->json, "One JSON row");
  cmd->callback([o] { run_eval(*o); });
});

}  // namespace
}  // namespace ige::app
