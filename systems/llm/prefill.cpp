#include "systems/llm/prefill.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_set>
#include <vector>

namespace ige::llm {

PrefillResult prefill(const EnvFactory& make, RatingService& ratings, uint64_t seed,
                      int64_t max_states, const std::function<void(const PrefillResult&)>& on_depth,
                      const StateVisitor& on_state) {
  PrefillResult r;
  std::unordered_set<uint64_t> seen;
  std::vector<std::vector<int32_t>> frontier;
  {
    auto env = make(1);
    env->reset(seed);
    std::vector<uint64_t> k(1);
    require<StateKeys>(*env, "prefill").state_keys(k);
    seen.insert(k[0]);
    const std::string text = require<StateTexts>(*env, "prefill").state_text(0);
    r.states_rated += ratings.rate_states(k, {text});
    if (on_state) on_state(k[0], text);
    frontier.push_back({});
  }
  const int a = static_cast<int>(ratings.num_actions());
  while (!frontier.empty() && static_cast<int64_t>(seen.size()) < max_states) {
    const int depth = static_cast<int>(frontier.front().size());
    const int n = static_cast<int>(frontier.size()) * a;
    auto env = make(n);
    env->reset(seed);
    std::vector<int32_t> act(static_cast<size_t>(n));
    for (int t = 0; t < depth; ++t) {
      for (int j = 0; j < n; ++j)
        act[static_cast<size_t>(j)] = frontier[static_cast<size_t>(j / a)][static_cast<size_t>(t)];
      env->step(act);
    }
    for (int j = 0; j < n; ++j) act[static_cast<size_t>(j)] = j % a;
    env->step(act);
    std::vector<uint64_t> keys(static_cast<size_t>(n));
    require<StateKeys>(*env, "prefill").state_keys(keys);
    auto term = env->terminated();
    auto trunc = env->truncated();
    std::vector<std::vector<int32_t>> next;
    std::vector<uint64_t> new_keys;
    std::vector<std::string> texts;
    for (int j = 0; j < n; ++j) {
      if (term[static_cast<size_t>(j)] || trunc[static_cast<size_t>(j)]) continue;  // an end
      if (!seen.insert(keys[static_cast<size_t>(j)]).second) continue;
      auto p = frontier[static_cast<size_t>(j / a)];
      p.push_back(j % a);
      next.push_back(std::move(p));
      new_keys.push_back(keys[static_cast<size_t>(j)]);
      texts.push_back(env->capability<StateTexts>()->state_text(j));
      if (static_cast<int64_t>(seen.size()) >= max_states) {
        r.truncated = true;
        break;
      }
    }
    r.states_rated += ratings.rate_states(new_keys, texts);
    if (on_state)
      for (size_t j = 0; j < new_keys.size(); ++j) on_state(new_keys[j], texts[j]);
    frontier = std::move(next);
    r.depth = depth + 1;
    if (on_depth) {
      r.states_found = static_cast<int64_t>(seen.size());
      on_depth(r);
    }
  }
  r.states_found = static_cast<int64_t>(seen.size());
  return r;
}

void AgreementCounter::add(uint64_t key, const std::string& text) {
  const size_t a = actions_.size();
  std::vector<float> got(a);
  if (!ratings_.ratings_of(key, got)) {
    ++sum_.unrated;
    return;
  }
  const RuleAnswer want = rules_ ? rules_(text, actions_) : RuleAnswer{};
  if (!want.error.empty() || want.ratings.size() != a) {
    ++sum_.unrated;  // the rules cannot answer it: nothing to compare with
    return;
  }
  const float best_got = *std::max_element(got.begin(), got.end());
  const float best_want = *std::max_element(want.ratings.begin(), want.ratings.end());
  int ties = 0, agree = 0;
  double err = 0;
  bool differs = false;
  for (size_t k = 0; k < a; ++k) {
    const double d = std::abs(static_cast<double>(got[k]) - want.ratings[k]);
    err += d;
    differs = differs || d > 0.005;  // the reply format's two decimals
    if (got[k] == best_got) {
      ++ties;
      agree += want.ratings[k] == best_want ? 1 : 0;
    }
  }
  const double arg = static_cast<double>(agree) / ties;
  err /= static_cast<double>(a);
  sum_.feature = want.feature_name;
  AgreementGroup& g = by_[want.feature_value];
  g.value = want.feature_value;
  ++g.states;
  g.argmax += arg;
  g.abs_error += err;
  g.differing += differs ? 1 : 0;
  ++sum_.states;
  sum_.argmax_agreement += arg;
  sum_.mean_abs_error += err;
  sum_.differing += differs ? 1 : 0;
}

Agreement AgreementCounter::result() const {
  Agreement r = sum_;
  if (r.states > 0) {
    r.argmax_agreement /= static_cast<double>(r.states);
    r.mean_abs_error /= static_cast<double>(r.states);
  }
  for (const auto& [v, g] : by_) {
    AgreementGroup m = g;
    m.argmax /= static_cast<double>(g.states);
    m.abs_error /= static_cast<double>(g.states);
    r.groups.push_back(m);
  }
  return r;
}

}  // namespace ige::llm
