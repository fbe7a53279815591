#pragma once
/// Prefill: rate every reachable state up front. States are found breadth first by replaying
/// action prefixes from reset (a vector env of frontier x actions instances per depth), with
/// states told apart by their StateKeys; exact for scenes whose reset and steps are
/// deterministic (DeepSea), a sample of what is reachable otherwise.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "engine/vecenv.hpp"
#include "systems/llm/rating_service.hpp"

namespace ige::llm {

struct PrefillResult {
  int64_t states_found = 0;  ///< distinct reachable states visited
  int64_t states_rated = 0;  ///< of them, new in the dictionary
  int depth = 0;             ///< deepest level explored
  bool truncated = false;    ///< stopped at max_states
};

using EnvFactory = std::function<std::unique_ptr<VecEnv>(int num_envs)>;

/// Called once per distinct state found, after it was rated: its key and phi(s) text.
using StateVisitor = std::function<void(uint64_t key, const std::string& text)>;

/// `on_depth` (optional): called after every depth level with the counts so far (progress).
/// `on_state` (optional): called for every state found, in the order found.
PrefillResult prefill(const EnvFactory& make, RatingService& ratings, uint64_t seed,
                      int64_t max_states,
                      const std::function<void(const PrefillResult&)>& on_depth = nullptr,
                      const StateVisitor& on_state = nullptr);

/// How a rater's ratings agree with the scene's rules (SceneInfo::rules, the exact oracle) over
/// a set of states.
struct AgreementGroup {
  int value = 0;          ///< the state feature's value (RuleAnswer::feature_value)
  int64_t states = 0;     ///< states with both a rating and the rules' answer
  double argmax = 0;      ///< their mean argmax agreement
  double abs_error = 0;   ///< their mean absolute error per action
  int64_t differing = 0;  ///< of them, states whose ratings differ from the rules' (> 0.005)
};
struct Agreement {
  int64_t states = 0;   ///< states compared (rated, and the rules could answer)
  int64_t unrated = 0;  ///< states found without a rating (a failed reply, a replay miss)
  /// Mean over the states of the share of the rater's best-rated actions (its ties) that the
  /// rules also rate best: the chance that the argmax policy (ties at random) plays a move the
  /// rules call best.
  double argmax_agreement = 0;
  double mean_abs_error = 0;  ///< mean |rating - rules' rating| over states and actions
  int64_t differing = 0;      ///< states whose ratings differ from the rules' in some action
  std::string feature;        ///< RuleAnswer::feature_name, "" when the rules give none
  std::vector<AgreementGroup> groups;  ///< by feature value, ascending
};

/// Adds up the agreement of `ratings`' answers with `rules` over the states (key, text) given
/// by add(); result() gives the totals.
class AgreementCounter {
 public:
  AgreementCounter(const RatingService& ratings, TaskRules rules, std::vector<std::string> actions)
      : ratings_(ratings), rules_(std::move(rules)), actions_(std::move(actions)) {}
  void add(uint64_t key, const std::string& text);
  Agreement result() const;

 private:
  const RatingService& ratings_;
  TaskRules rules_;
  std::vector<std::string> actions_;
  Agreement sum_;
  std::map<int, AgreementGroup> by_;
};

}  // namespace ige::llm
