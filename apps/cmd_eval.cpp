// `ige eval`: runs a policy (oracle, random, or a trained checkpoint) for a number of episodes
// and prints the success rate, mean extrinsic return and mean episode length (decisions). The
// loop itself is runner/evaluation.cpp's, shared with `ige robustness`.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "apps/command.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "runner/evaluation.hpp"
#include "runner/progress.hpp"
#include "scenes/registry.hpp"

namespace ige::app {
using namespace ige::run;  // evaluation: runner/evaluation.hpp
namespace {

struct EvalOptions {
  SceneFlags scene;
  std::string policy = "oracle";
  std::string checkpoint;
  bool greedy = false;
  double epsilon = 0;
  int episodes = 20;
  int envs = 0;
  int threads = 2;
  uint64_t seed = 0;
  bool json = false, quiet = false, envs_given = false;
};

void run_eval(const EvalOptions& o) {
  if (o.policy != "oracle" && o.policy != "random" && o.policy != "checkpoint")
    throw UsageError("--policy: unknown policy '" + o.policy +
                     "'; allowed: oracle, random, checkpoint");
  if (o.policy == "checkpoint" && o.checkpoint.empty())
    throw UsageError("--policy checkpoint needs --checkpoint DIR (an `ige train --out DIR` run)");
  if (o.policy != "checkpoint" && !o.checkpoint.empty())
    throw UsageError("--checkpoint: only with --policy checkpoint");
  if (o.greedy && o.policy != "checkpoint")
    throw UsageError("--greedy: only with --policy checkpoint");
  if (o.episodes < 1) throw UsageError("--episodes must be at least 1");
  if (o.threads < 1 || o.threads > 256) throw UsageError("--threads: must be 1 to 256");
  if (o.envs_given && o.envs < 1)
    throw UsageError("--envs must be at least 1 (leave it out for one env per episode, up to 64)");
  const int envs = eval_env_count(o.envs, o.episodes);

  // A checkpoint is evaluated on its own scene and scene flags unless flags say otherwise.
  std::string scene = o.scene.scene();
  SceneArgs args = o.scene.args();
  TrainedRun run;
  if (o.policy == "checkpoint") {
    run = load_run(o.checkpoint);
    args = run_scene_args(run, o.scene.scene_given() ? o.scene.scene() : "", args);
    scene = run.scene;
  }
  Executor exec(o.threads);
  auto env = make_env(scene, args, envs, exec);
  EvalSpec spec;
  spec.policy = o.policy;
  spec.checkpoint = run.policy.get();
  spec.greedy = o.greedy;
  spec.epsilon = o.epsilon;
  spec.episodes = o.episodes;
  spec.seed = o.seed;
  run::TerminalProgress bar(!o.quiet, "eval ");
  bar.plain_every(10);  // in a log: a line every 10 s and one at the end
  spec.progress = [&bar](int done, int total) { bar.update(done, total, "episodes"); };
  EvalStats s = run_episodes(*env, spec);
  bar.close();

  const double n = s.episodes;
  nlohmann::json row{
      {"scene", scene},
      {"policy", o.policy},
      {"variant", env->task().variant},
      {"episodes", s.episodes},
      {"success_rate", s.success_rate()},
      {"mean_return", s.return_sum / n},
      {"mean_decisions", s.decision_sum / n},
      // the share of the task's sub-goals reached (VecEnv::progress); null for
      // a scene that does not measure it
      {"progress_mean",
       std::isnan(s.progress_sum) ? nlohmann::json() : nlohmann::json(s.progress_mean())},
      {"seed", o.seed}};
  if (o.policy == "oracle") row["epsilon"] = o.epsilon;
  if (o.policy == "checkpoint") {
    row["checkpoint"] = o.checkpoint;
    row["greedy"] = o.greedy;
    row["method"] = run.method;
    row["trained_variant"] = run.variant;
    row["train_env_steps"] = run.env_steps;
    row["scene_args"] = args;  // the run's scene flags with the given ones over them
  }
  // The scene's own fields (ROMAN: case, noises, arm, perception), and where the failed episodes
  // stuck for a scene that says.
  const SceneInfo& info = scene_info(scene);
  if (info.run_fields) row.update(info.run_fields(*env));
  if (info.stuck_at) row["failed_at"] = s.failed_at;
  if (o.json)
    print_json_line(row.dump());
  else
    std::printf(
        "%s %s %s%s: success %.3f, mean return %.3f, mean decisions %.1f, progress %.3f over "
        "%d episodes\n",
        scene.c_str(), env->task().variant.c_str(), o.policy.c_str(),
        o.policy == "checkpoint" ? (o.greedy ? " (greedy)" : " (sampled)") : "", s.success_rate(),
        s.return_sum / n, s.decision_sum / n, s.progress_mean(), s.episodes);
}

CommandRegistrar reg("eval", [](CLI::App& app) {
  auto o = std::make_shared<EvalOptions>();
  auto* cmd = app.add_subcommand(
      "eval",
      "Run a policy for --episodes episodes and print success_rate, mean_return, mean_decisions, "
      "progress_mean. "
      "Policies: oracle (the scene's optimal play from its true state: ROMAN's next skill the "
      "case needs, DeepSea's moves along the diagonal), random "
      "(uniform actions) and checkpoint (the model of an `ige train --out DIR` run, sampled from "
      "its softmax, or argmax with --greedy; on the run's scene and scene flags, which given "
      "flags override).");
  o->scene.add_to(cmd);  // the default scene, as every command
  cmd->add_option("--policy", o->policy, "oracle, random or checkpoint")->capture_default_str();
  cmd->add_option("--checkpoint", o->checkpoint,
                  "--policy checkpoint: the run folder (DIR/checkpoint/policy.json)");
  cmd->add_flag("--greedy", o->greedy, "--policy checkpoint: argmax actions instead of sampling");
  cmd->add_option("--epsilon", o->epsilon,
                  "--policy oracle: the share of decisions that take a uniformly random action "
                  "instead (how well the skills recover from a learning policy's stray choices)")
      ->capture_default_str();
  cmd->add_option("--episodes", o->episodes, "Episodes to run")->capture_default_str();
  cmd->add_option("--envs", o->envs,
                  "Env instances run side by side (default: one per episode, up to 64)");
  cmd->add_option("--threads", o->threads, "Threads")->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed")->capture_default_str();
  cmd->add_flag("--json", o->json, "One JSON row");
  cmd->add_flag("--quiet", o->quiet, "no progress output (a bar with an ETA on a terminal)");
  cmd->callback([o, cmd] {
    o->envs_given = cmd->count("--envs") > 0;
    run_eval(*o);
  });
});

}  // namespace
}  // namespace ige::app
