#include "systems/llm/prefill.hpp"

#include <unordered_set>
#include <vector>

namespace ige::llm {

PrefillResult prefill(const EnvFactory& make, RatingService& ratings, uint64_t seed,
                      int64_t max_states,
                      const std::function<void(const PrefillResult&)>& on_depth) {
  PrefillResult r;
  std::unordered_set<uint64_t> seen;
  std::vector<std::vector<int32_t>> frontier;
  {
    auto env = make(1);
    env->reset(seed);
    std::vector<uint64_t> k(1);
    env->state_keys(k);
    seen.insert(k[0]);
    r.states_rated += ratings.rate_states(k, {env->state_text(0)});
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
    env->state_keys(keys);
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
      texts.push_back(env->state_text(j));
      if (static_cast<int64_t>(seen.size()) >= max_states) {
        r.truncated = true;
        break;
      }
    }
    r.states_rated += ratings.rate_states(new_keys, texts);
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

}  // namespace ige::llm
