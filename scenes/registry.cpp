#include "scenes/registry.hpp"

#include <cerrno>
#include <cstdlib>

#include "engine/error.hpp"
#ifdef IGE_HAVE_SCENE_deepsea
#include "scenes/deepsea/deepsea.hpp"
#endif
#ifdef IGE_HAVE_SCENE_roman
#include "scenes/roman/roman_env.hpp"
#endif

namespace ige {

std::vector<std::string> scene_names() {
  std::vector<std::string> names;
#ifdef IGE_HAVE_SCENE_deepsea
  names.push_back("deepsea");
#endif
#ifdef IGE_HAVE_SCENE_roman
  names.push_back("roman");
#endif
  return names;
}

std::unique_ptr<VecEnv> make_env(const std::string& name, const SceneArgs& args, int num_envs,
                                 Executor& exec) {
  if (num_envs < 1) throw UsageError("--envs must be at least 1, got " + std::to_string(num_envs));
#ifdef IGE_HAVE_SCENE_deepsea
  if (name == "deepsea")
    return std::make_unique<deepsea::DeepSeaEnv>(deepsea::parse_config(args), num_envs, exec);
#endif
#ifdef IGE_HAVE_SCENE_roman
  if (name == "roman") return make_roman_env(args, num_envs, exec);
#endif
  std::string allowed;
  for (const auto& n : scene_names()) allowed += (allowed.empty() ? "" : ", ") + n;
  throw UsageError("--scene: unknown scene '" + name + "'; allowed: " + allowed);
}

}  // namespace ige
