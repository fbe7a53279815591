#pragma once
// What the LLM system's tests share: the scenes' action names and tasks with their offline rules,
// DeepSea prompts, ROMAN states as text, scratch files.
#include <unistd.h>

#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "engine/executor.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/prompt.hpp"
#include "systems/llm/rater.hpp"

namespace ige::llm::test {
namespace fs = std::filesystem;

inline const std::vector<std::string> kDeep = {"down", "down-right"};
inline const std::vector<std::string> kRoman = {"Pull",       "PickDrop", "RotateOpen", "PickPlace",
                                                "PickInsert", "Push",     "Button"};

inline std::string tmp_file(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("ige-test-" + std::to_string(::getpid()) + "-" + name);
  for (const char* s : {"", "-wal", "-shm"}) fs::remove(p.string() + s);
  return p.string();
}

/// A scene's task and its offline rules (SceneInfo::rules), as the rules rater is given them.
struct RatedTask : TaskInfo {
  TaskRules rules;
};

inline RatedTask deep_task(int n) {
  Executor exec(1);
  const SceneArgs args{{"size", std::to_string(n)}};
  auto env = make_env("deepsea", args, 1, exec);
  return RatedTask{env->task(), scene_rules("deepsea", args)};
}

/// The env's StateKeys into `out`.
inline void keys_of(const VecEnv& env, std::vector<uint64_t>& out) {
  require<StateKeys>(env, "the test").state_keys(out);
}

// One prompt per DeepSea cell the agent can stand on before the last row (x <= y < n - 1), row
// by row; `xy` (optional) gets the cells in the same order.
inline std::vector<RateRequest> deep_requests(const TaskInfo& t, int n,
                                              std::vector<std::pair<int, int>>* xy = nullptr) {
  std::vector<RateRequest> req;
  const std::string goal = std::to_string(n - 1);
  for (int y = 0; y < n - 1; ++y)
    for (int x = 0; x <= y; ++x) {
      if (xy) xy->emplace_back(x, y);
      req.push_back(
          {"", state_prompt(t,
                            "Agent position: x=" + std::to_string(x) + ", y=" + std::to_string(y) +
                                ". Goal position: x=" + goal + ", y=" + goal + ".",
                            PromptStyle::kDirect)});
    }
  return req;
}

// ROMAN's task (its rules rate within the case); made once per case: an env costs a Bullet world.
inline RatedTask roman_task(int case_id = 7) {
  static std::map<int, RatedTask> made;
  if (!made.count(case_id)) {
    Executor exec(1);
    const SceneArgs args{{"case", std::to_string(case_id)}, {"perception", "truth"}};
    made[case_id] = RatedTask{make_env("roman", args, 1, exec)->task(), scene_rules("roman", args)};
  }
  return made[case_id];
}

inline std::string roman_state(int done) {
  static const char* names[] = {"drawer_open",  "cover_removed",    "door_open",     "rack_placed",
                                "vial_in_rack", "rack_on_conveyor", "button_pressed"};
  std::string s = "Hand at (0.30, 0.10, 0.40) m. ";
  for (int k = 0; k < 7; ++k)
    s += std::string(names[k]) + "=" + (k < done ? "true" : "false") + " ";
  return s + "visible=drawer,box,door";
}

}  // namespace ige::llm::test
