// `ige rollout`: plays one env instance through a given action list, one JSON line per step.
#include <nlohmann/json.hpp>

#include "apps/actions_arg.hpp"
#include "apps/command.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "runner/evaluation.hpp"
#include "scenes/registry.hpp"
#include "trainers/checkpoint.hpp"

namespace ige::app {
using namespace ige::run;  // evaluation: runner/evaluation.hpp
namespace {

struct RolloutOptions {
  SceneFlags scene;
  std::string actions;
  std::string policy = "actions", checkpoint, probe;
  uint64_t seed = 0;
  bool json = false, greedy = false;
  double epsilon = 0;
};

void run_rollout(const RolloutOptions& o) {
  const bool oracle = o.policy == "oracle", model = o.policy == "checkpoint";
  // A checkpoint plays on its run's scene and scene flags unless flags say otherwise (as in eval).
  std::string scene = o.scene.scene();
  SceneArgs args = o.scene.args();
  TrainedRun run;
  if (model && !o.checkpoint.empty()) {
    run = load_run(o.checkpoint);
    args = run_scene_args(run, o.scene.scene_given() ? o.scene.scene() : "", args);
    scene = run.scene;
  }
  Executor exec(1);
  auto env = make_env(scene, args, 1, exec);
  const SceneInfo& info = scene_info(scene);
  check_epsilon(o.epsilon, oracle);
  if (!oracle && !model && o.policy != "actions")
    throw UsageError("--policy: unknown policy '" + o.policy +
                     "'; allowed: actions, oracle, checkpoint");
  std::function<int32_t(const VecEnv&, int)> oracle_fn;
  if (oracle) oracle_fn = scene_oracle(*env);
  if ((oracle || model) && !o.actions.empty())
    throw UsageError("--policy " + o.policy + " plays one episode by itself; drop --actions");
  if (!oracle && !model && o.actions.empty())
    throw UsageError("--actions is required (or --policy oracle|checkpoint)");
  if (model != !o.checkpoint.empty())
    throw UsageError(model ? "--policy checkpoint needs --checkpoint DIR"
                           : "--checkpoint goes with --policy checkpoint");
  train::CheckpointPolicy* net = run.policy.get();
  if (model) net->check_env(*env, true);
  // --probe: another trained model's probabilities on every decision's observation.
  TrainedRun probe;
  if (!o.probe.empty()) {
    probe = load_run(o.probe, "--probe");
    probe.policy->check_env(*env, true);
  }
  std::vector<float> probs(probe.policy ? static_cast<size_t>(env->action_space().n) : 0);
  Pcg32 policy_rng = eval_policy_stream(o.seed, 0);
  std::vector<int32_t> actions;
  if (!oracle && !model)
    actions = parse_actions(o.actions, env->action_space().n, env->task().action_names);
  env->reset(o.seed);
  int t = 0, episode = 0;
  for (size_t k = 0; (oracle || model) ? episode == 0 : k < actions.size(); ++k) {
    int32_t a = 0;
    if (probe.policy) probe.policy->probabilities(env->observations(), 1, probs);
    if (oracle) {
      a = oracle_choice(oracle_fn, *env, 0, o.epsilon, policy_rng);
    } else if (model) {
      if (o.greedy)
        net->act(env->observations(), 1, std::span<int32_t>(&a, 1));
      else
        net->sample(env->observations(), 1, std::span<Pcg32>(&policy_rng, 1),
                    std::span<int32_t>(&a, 1));
    } else {
      a = actions[k];
    }
    env->step(std::span<const int32_t>(&a, 1));
    ++t;
    nlohmann::json row;
    row["t"] = t;
    row["episode"] = episode;
    row["action"] = a;
    if (probe.policy) row["probe"] = probs;
    row["reward"] = env->rewards()[0];
    row["terminated"] = env->terminated()[0] != 0;
    row["truncated"] = env->truncated()[0] != 0;
    if (info.step_fields) row.update(info.step_fields(*env, 0));  // the scene's own fields
    if (o.json) {
      print_json_line(row.dump());
    } else {
      std::printf("t=%d reward=%g terminated=%d truncated=%d %s\n", t, env->rewards()[0],
                  env->terminated()[0], env->truncated()[0], row.dump().c_str());
    }
    if (env->terminated()[0] || env->truncated()[0]) {
      ++episode;
      t = 0;
    }
  }
}

CommandRegistrar reg("rollout", [](CLI::App& app) {
  auto o = std::make_shared<RolloutOptions>();
  auto* cmd = app.add_subcommand(
      "rollout",
      "Play one env instance through --actions and print one line per step: t (steps into the "
      "episode after this step), reward, terminated, truncated and the scene's state after the "
      "step (deepsea: row, col). A finished episode restarts and the list goes on. With --policy "
      "oracle the scene's oracle plays one episode instead, with --policy checkpoint "
      "--checkpoint DIR a trained model (sampled, or --greedy).");
  o->scene.add_to(cmd);
  cmd->add_option("--actions", o->actions, "Comma-separated action indices, e.g. 1,0,1");
  cmd->add_option(
         "--policy", o->policy,
         "actions (play --actions), oracle (the scene's optimal play from its true state, "
         "e.g. ROMAN's next skill the case needs, for one episode) or checkpoint (a trained run's "
         "model, for one episode)")
      ->capture_default_str();
  cmd->add_option("--checkpoint", o->checkpoint, "--policy checkpoint: the run folder");
  cmd->add_flag("--greedy", o->greedy, "--policy checkpoint: argmax actions instead of sampling");
  cmd->add_option("--probe", o->probe,
                  "a trained run folder whose model's action probabilities on each decision's "
                  "observation go into the row as `probe` (any --policy; e.g. a model's choices "
                  "along the oracle's path)");
  cmd->add_option("--epsilon", o->epsilon,
                  "--policy oracle: the share of decisions that take a uniformly random action")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed of the env's random stream")->capture_default_str();
  cmd->add_flag("--json", o->json, "One JSON object per line");
  cmd->callback([o] { run_rollout(*o); });
});

}  // namespace
}  // namespace ige::app
