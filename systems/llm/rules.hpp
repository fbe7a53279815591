#pragma once
/// A task's own knowledge of good play, for the offline rater (`--llm rules`, rater.hpp's
/// make_rules_rater) and `ige llm agreement`: a scene gives its TaskRules through its SceneInfo
/// (scenes/scene_info.hpp, `rules`).
#include <functional>
#include <string>
#include <vector>

namespace ige::llm {

/// The offline rater's answer for one state: a rating in [0, 1] per action, in the order asked,
/// a sentence of reasoning (for chain-of-thought replies), or an error saying why the state
/// cannot be rated.
struct RuleAnswer {
  std::vector<float> ratings;
  std::string reasoning;
  std::string error;
  /// Actions (indices into the ones asked) a language model could plausibly rate best here by
  /// mistake: the llm-like error model picks among them.
  std::vector<int> plausible_wrong;
  /// For the systematic error model (RuleErrors), from the scene's own features: `key`, the
  /// state's task features as text (the same for every state of one dictionary key, so the
  /// model's draws are fixed per (seed, key)); `position`, the state's place in [0, 1) along the
  /// scene's feature order, states that share a feature side by side (DeepSea: its rank among the
  /// reachable cells, row by row; ROMAN: the case's next sub-task), -1 for none; and `misread`,
  /// the action (index into the ones asked) the scene's misconception rates best in this state
  /// (DeepSea: the other move; ROMAN: the skill of the sub-task after the next, as if the next
  /// were done), -1 for none (the state is never misrated).
  std::string key;
  double position = -1;
  int misread = -1;
  /// The state feature `ige llm agreement` groups its states by (DeepSea: "row", ROMAN:
  /// "subtasks_done", the case's own) and its value here.
  std::string feature_name;
  int feature_value = 0;
};

/// The rules as the rater asks for them: the state as phi(s) text (the scene's StateTexts) and
/// the action names to rate.
using TaskRules =
    std::function<RuleAnswer(const std::string& state_text, const std::vector<std::string>&)>;

}  // namespace ige::llm
