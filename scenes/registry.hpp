#pragma once
/// Making a scene by name from flag values: the one place apps look scenes up.
#include <memory>
#include <string>
#include <vector>

#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "scenes/scene_args.hpp"

namespace ige {

/// The scenes this build has, e.g. {"deepsea", "roman"}.
std::vector<std::string> scene_names();

/// A vector env of `num_envs` instances of scene `name`; throws UsageError naming the flag on a
/// bad value (unknown scene, variant, size ...).
std::unique_ptr<VecEnv> make_env(const std::string& name, const SceneArgs& args, int num_envs,
                                 Executor& exec);

}  // namespace ige
