#pragma once
/// What the layers above the scenes know of one scene, as data (EnvPool's spec, Gymnasium's
/// registration): its name, its flags with help and defaults, its training defaults and how to
/// make it. Each scene defines its own (e.g. deepsea::scene_info()); scenes/registry.hpp lists
/// them, and apps/ build their flags, help and run configs from there, so no other layer names
/// a scene.
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "scenes/scene_args.hpp"
#include "systems/llm/rules.hpp"

namespace ige {

namespace vision {
class VisionSystem;
}

/// One scene flag: name without dashes ("size"), help, and the default the scene applies
/// when the flag is not given ("" when there is none, e.g. no time limit).
struct SceneFlag {
  std::string name;
  std::string help;
  std::string default_value;
  /// What help shows as the value's type: INT, FLOAT, BOOL, PATH, "WxH", "{a,b}" for one of a
  /// list, TEXT otherwise.
  std::string type = "TEXT";
};

/// How films of the scene (runner/film.hpp: `ige render`, `ige train --video-every`) keep time.
/// A scene with a clock is filmed inside its steps, through the schedule's substep observer.
struct SceneClock {
  int per_step = 1;  ///< clock steps per env step (ROMAN: the physics steps of a decision)
  double hz = 0;     ///< clock steps per second; 0: the scene has no time
};

/// The scene's own lines of a film's HUD.
struct SceneHud {
  std::string title;                   ///< the first line's start, e.g. "ROMAN case 3"
  std::string action_word = "action";  ///< what the second line calls an action ("skill")
  /// Named flags shown as marks, e.g. ROMAN's OI states: (label, on).
  std::vector<std::pair<std::string, bool>> marks;
};

struct SceneInfo {
  std::string name;     ///< --scene value
  std::string summary;  ///< one line for help
  std::vector<SceneFlag> flags;
  /// Training defaults over the trainer's own: any subset of the keys of DIR/config.json's
  /// "train" (trainers/config.hpp from_json), e.g. {"ppo": {"rollout_steps": 64}}.
  nlohmann::json train_defaults = nlohmann::json::object();
  /// A vector env of `num_envs` instances from flag values (the registry has checked that every
  /// given flag is one of `flags`); throws UsageError naming the flag on a bad value.
  std::function<std::unique_ptr<VecEnv>(const SceneArgs&, int num_envs, Executor&)> make;
  /// The scene's oracle, or null: the optimal action in env `i`'s current state, from its true
  /// state (`env` made by `make`).
  std::function<int32_t(const VecEnv& env, int i)> oracle;
  /// For an episode of env `i` that ended in the last step without success: where it stuck, by
  /// name (ROMAN: the skill of the first sub-task its last state had not done), or null.
  std::function<std::string(const VecEnv& env, int i)> stuck_at;
  /// How many seeds the paper ran for a run with these flags (`ige experiment --seeds paper`);
  /// null: 1.
  std::function<int(const SceneArgs&)> paper_seeds;
  /// The scene model's revision, written into every run's config.json (`scene_revision`):
  /// `ige experiment` keeps a finished run only when it matches. Change it whenever a change to
  /// the scene changes what the same flags and seed compute (physics, skills, rewards); runs from
  /// before revisions were recorded read as "".
  std::string revision;
  /// The flags that make a run recorded at an older `revision` (config.json's `scene_revision`)
  /// compute with the defaults it was trained with, where a later revision changed only a default:
  /// `args` (the run's own flags) with those defaults written out. Null: the flags as they are.
  std::function<SceneArgs(const std::string& revision, SceneArgs args)> args_of_revision;
  /// The oldest revision (a number) whose runs compute exactly what this one computes once
  /// `args_of_revision` has written out their defaults: the later revisions changed only
  /// defaults. `ige experiment` keeps such a run when those flags are the ones asked for.
  /// Empty: only runs of `revision` itself are kept.
  std::string exact_since;

  /// The scene's own fields of env `i`'s last step, which `ige rollout` prints beside the generic
  /// ones (DeepSea: row, col; ROMAN: skill, OI states, what it perceives), read from the state
  /// the step ended in (before an auto-reset). Null: none.
  std::function<nlohmann::json(const VecEnv& env, int i)> step_fields;
  /// The scene's own fields of an evaluation, which `ige eval` prints beside the generic ones
  /// (ROMAN: its case, noises, arm model and perception as the env resolved them). Null: none.
  std::function<nlohmann::json(const VecEnv& env)> run_fields;

  /// The ray-cast camera system of env `env` (`ige render --vision-debug`, `--camera robot`), or
  /// null: this env perceives without one. Null hook: the scene has no vision camera.
  std::function<const vision::VisionSystem*(const VecEnv& env)> vision;

  /// The task's offline rater for a run with these flags (`--llm rules`, `ige llm agreement`;
  /// systems/llm/rules.hpp). Null: the scene has none.
  std::function<llm::TaskRules(const SceneArgs& args)> rules;

  /// Films: the clock of `env` (null: one clock step per env step, no time) and the HUD of its
  /// env 0, of the state the last step ended in (`after_step`, before an auto-reset) or of the
  /// state now (null: the generic HUD of scene, variant and step).
  std::function<SceneClock(const VecEnv& env)> film_clock;
  std::function<SceneHud(const VecEnv& env, bool after_step)> film_hud;

  /// run_fields(env)[key]; throws UsageError naming the scene and the field when the scene
  /// describes no such field.
  nlohmann::json run_field(const VecEnv& env, const std::string& key) const {
    const nlohmann::json f = run_fields ? run_fields(env) : nlohmann::json::object();
    if (!f.is_object() || !f.contains(key))
      throw UsageError("--scene " + name + " describes no field '" + key + "'" +
                       (f.empty() ? std::string(" (it describes none)") : ""));
    return f.at(key);
  }

  bool has_flag(const std::string& flag) const {
    for (const auto& f : flags)
      if (f.name == flag) return true;
    return false;
  }
};

/// `env` as scene `scene`'s own env type, inside that scene's SceneInfo hooks; throws
/// RuntimeFailure naming the scene when `env` is another scene's.
template <class Env>
const Env& scene_env(const VecEnv& env, const std::string& scene) {
  const auto* e = dynamic_cast<const Env*>(&env);
  if (!e)
    throw RuntimeFailure("a hook of --scene " + scene + " was given an env of --scene " +
                         env.task().scene);
  return *e;
}

}  // namespace ige
