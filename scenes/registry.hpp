#pragma once
/// The scenes this build has, each as its SceneInfo (scenes/scene_info.hpp): the one place the
/// layers above look scenes up, by name.
#include <memory>
#include <string>
#include <vector>

#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "scenes/scene_args.hpp"
#include "scenes/scene_info.hpp"

namespace ige {

/// Every scene of this build, in a fixed order (DeepSea first when built).
const std::vector<const SceneInfo*>& scenes();

/// The scenes' names, e.g. {"deepsea", "roman"}.
std::vector<std::string> scene_names();

/// Scene `name`, or null when this build has none of that name.
const SceneInfo* find_scene(const std::string& name);

/// Scene `name`; throws UsageError naming --scene and the allowed names.
const SceneInfo& scene_info(const std::string& name);

/// Throws UsageError when a given flag is not one of scene `info`'s (naming the flag, the scenes
/// it belongs to and the scene's own flags): every scene refuses a foreign flag the same way.
void check_scene_args(const SceneInfo& info, const SceneArgs& args);

/// A vector env of `num_envs` instances of scene `name` (flags checked as above); throws
/// UsageError naming the flag on a bad value (unknown scene, variant, size ...).
std::unique_ptr<VecEnv> make_env(const std::string& name, const SceneArgs& args, int num_envs,
                                 Executor& exec);

/// Scene `name`'s offline rater for a run with `args` (SceneInfo::rules), empty when the scene
/// has none.
llm::TaskRules scene_rules(const std::string& name, const SceneArgs& args);

}  // namespace ige
