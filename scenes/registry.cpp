#include "scenes/registry.hpp"

#include "engine/error.hpp"
#ifdef IGE_HAVE_SCENE_deepsea
#include "scenes/deepsea/deepsea.hpp"
#endif
#ifdef IGE_HAVE_SCENE_roman
#include "scenes/roman/roman_env.hpp"
#endif

namespace ige {

const std::vector<const SceneInfo*>& scenes() {
  static const std::vector<const SceneInfo*> list = {
#ifdef IGE_HAVE_SCENE_deepsea
      &deepsea::scene_info(),
#endif
#ifdef IGE_HAVE_SCENE_roman
      &roman::scene_info(),
#endif
  };
  return list;
}

std::vector<std::string> scene_names() {
  std::vector<std::string> names;
  for (const SceneInfo* s : scenes()) names.push_back(s->name);
  return names;
}

const SceneInfo* find_scene(const std::string& name) {
  for (const SceneInfo* s : scenes())
    if (s->name == name) return s;
  return nullptr;
}

const SceneInfo& scene_info(const std::string& name) {
  if (const SceneInfo* s = find_scene(name)) return *s;
  std::string allowed;
  for (const auto& n : scene_names()) allowed += (allowed.empty() ? "" : ", ") + n;
  throw UsageError("--scene: unknown scene '" + name + "'; allowed: " + allowed);
}

void check_scene_args(const SceneInfo& info, const SceneArgs& args) {
  for (const auto& [flag, value] : args) {
    if (info.has_flag(flag)) continue;
    std::string owners;
    for (const SceneInfo* s : scenes())
      if (s->has_flag(flag)) owners += (owners.empty() ? "--scene " : " or --scene ") + s->name;
    std::string own;
    for (const auto& f : info.flags) own += (own.empty() ? "--" : ", --") + f.name;
    throw UsageError("--" + flag + " is not a flag of --scene " + info.name +
                     (owners.empty() ? "" : " (it belongs to " + owners + ")") + "; " + info.name +
                     " takes " + own);
  }
}

std::unique_ptr<VecEnv> make_env(const std::string& name, const SceneArgs& args, int num_envs,
                                 Executor& exec) {
  const SceneInfo& info = scene_info(name);
  check_scene_args(info, args);
  if (num_envs < 1) throw UsageError("--envs must be at least 1, got " + std::to_string(num_envs));
  return info.make(args, num_envs, exec);
}

llm::TaskRules scene_rules(const std::string& name, const SceneArgs& args) {
  const SceneInfo& info = scene_info(name);
  return info.rules ? info.rules(args) : llm::TaskRules{};
}

}  // namespace ige
