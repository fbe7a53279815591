// `ige llm stats|dump|prefill`: the rating dictionary from the command line.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <unordered_set>
#include <vector>

#include "apps/train_flags.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "runner/evaluation.hpp"
#include "runner/progress.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/dictionary.hpp"
#include "systems/llm/prefill.hpp"
#include "trainers/ratings.hpp"

namespace ige::app {
namespace {

struct LlmOptions {
  std::string dictionary;
  bool json = false;
  TrainFlags prefill;
  long long max_states = 1000000;
  // agreement: 0 walks prefill's breadth-first states; > 0 the states `episodes` episodes of the
  // epsilon-oracle visit (a scene whose states a walk over action prefixes does not reach).
  int episodes = 0;
  double epsilon = 0.3;
  int envs = 0;
  bool cot = false;  // agreement: the chain-of-thought prompts (llm-cot-argmax's)
};

// The states `o.episodes` episodes of the scene's oracle, taking a uniformly random action with
// probability o.epsilon, visit: each new state key looked up (so rated into the dictionary) and
// given to `visit` with its phi(s) text, in (step, env) order. Episode k of env u draws from its
// own stream, so the states do not depend on the thread count.
llm::PrefillResult walk_episodes(const LlmOptions& o, const std::string& scene,
                                 const SceneArgs& args, uint64_t seed, Executor& exec,
                                 llm::RatingService& svc, const llm::StateVisitor& visit) {
  run::check_epsilon(o.epsilon, /*oracle=*/true);
  const int n = run::eval_env_count(o.envs, o.episodes);
  auto env = make_env(scene, args, n, exec);
  const auto& oracle = run::scene_oracle(*env);
  const size_t un = static_cast<size_t>(n), a = static_cast<size_t>(svc.num_actions());
  std::vector<Pcg32> rng(un);
  for (size_t u = 0; u < un; ++u) rng[u] = run::eval_policy_stream(seed, u);
  std::vector<uint64_t> keys(un);
  std::vector<float> ratings(un * a);
  std::vector<uint8_t> found(un);
  std::vector<int32_t> act(un);
  std::unordered_set<uint64_t> seen;
  llm::PrefillResult r;
  const StateKeys& states = require<StateKeys>(*env, "ige llm's episodes");
  const StateTexts& texts = require<StateTexts>(*env, "ige llm's episodes");
  env->reset(seed);
  int finished = 0, started = n;
  while (finished < o.episodes) {
    states.state_keys(keys);
    const int64_t before = svc.size();
    svc.lookup(*env, keys, exec, ratings, found);
    r.states_rated += svc.size() - before;
    for (size_t u = 0; u < un; ++u)
      if (seen.insert(keys[u]).second) visit(keys[u], texts.state_text(static_cast<int>(u)));
    if (static_cast<int64_t>(seen.size()) >= o.max_states) {
      r.truncated = true;
      break;
    }
    for (size_t u = 0; u < un; ++u)
      act[u] = run::oracle_choice(oracle, *env, static_cast<int>(u), o.epsilon, rng[u]);
    env->step(act);
    ++r.depth;
    for (size_t u = 0; u < un; ++u)
      if (env->terminated()[u] | env->truncated()[u]) {
        ++finished;
        rng[u] = run::eval_policy_stream(seed, static_cast<uint64_t>(started++));
      }
  }
  r.states_found = static_cast<int64_t>(seen.size());
  return r;
}

void need_file(const std::string& path) {
  if (path.empty()) throw UsageError("--dictionary: give the dictionary file");
  if (!std::filesystem::exists(path)) throw UsageError("--dictionary: no such file '" + path + "'");
}

void stats(const LlmOptions& o) {
  need_file(o.dictionary);
  llm::Dictionary d(o.dictionary, /*read_only=*/true);
  llm::DictStats s = d.stats();
  nlohmann::json j{{"file", o.dictionary},
                   {"states", s.states},
                   {"entries", s.entries},
                   {"contexts", s.contexts},
                   {"backends", s.backends}};
  if (o.json)
    print_json_line(j.dump());
  else
    std::printf("%s: %lld states, %lld entries, %lld contexts\n", o.dictionary.c_str(),
                static_cast<long long>(s.states), static_cast<long long>(s.entries),
                static_cast<long long>(s.contexts));
}

void dump(const LlmOptions& o) {
  need_file(o.dictionary);
  llm::Dictionary d(o.dictionary, /*read_only=*/true);
  d.dump([&](const llm::DictRow& r) {
    if (o.json)
      print_json_line(nlohmann::json{
          {"scene", r.scene},
          {"context", r.context},
          {"prompt_version", r.prompt_version},
          {"state_key", r.state_key},
          {"state", r.state},
          {"action", r.action},
          {"rating", r.rating},
          {"backend", r.backend},
          {"model", r.model},
          {"created_at",
           r.created_at}}.dump());
    else
      std::printf("%s\t%llu\t%s\t%.3f\t%s\n", r.scene.c_str(),
                  static_cast<unsigned long long>(r.state_key), r.action.c_str(), r.rating,
                  r.state.c_str());
  });
}

void prefill(const LlmOptions& o) {
  if (o.dictionary.empty()) throw UsageError("--dictionary: give the dictionary file to fill");
  if (o.max_states < 1) throw UsageError("--max-states: must be >= 1");
  train::TrainConfig c = o.prefill.resolve();
  if (c.llm.backend == "replay")
    throw UsageError("--llm: prefill needs a rater (rules or openai), not replay");
  Executor exec(c.threads);
  const std::string scene = o.prefill.scene.scene();
  const SceneArgs args = o.prefill.scene.args();
  auto probe = make_env(scene, args, 1, exec);
  auto svc = train::make_rating_service(c.llm, probe->task(), scene_rules(scene, args),
                                        o.dictionary, c.llm.cot, c.seed);
  const auto t0 = std::chrono::steady_clock::now();
  auto r = llm::prefill(
      [&](int n) { return make_env(scene, args, n, exec); }, *svc, c.seed, o.max_states,
      [&](const llm::PrefillResult& p) {
        if (o.prefill.quiet) return;
        const double s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::fprintf(stderr, "llm prefill: depth %d, %lld states found, %lld newly rated, %s\n",
                     p.depth, static_cast<long long>(p.states_found),
                     static_cast<long long>(p.states_rated), run::duration_text(s).c_str());
      });
  nlohmann::json j{{"dictionary", o.dictionary},
                   {"states_found", r.states_found},
                   {"states_rated", r.states_rated},
                   {"depth", r.depth},
                   {"truncated", r.truncated},
                   {"llm_queries", svc->counters().queries},
                   {"llm_failures", svc->counters().failures}};
  print_json_line(j.dump());
}

// `ige llm agreement`: prefill's walk over the reachable states (the same dictionary written, so
// training can reuse it), then every state's ratings against the scene's rules.
void agreement(const LlmOptions& o) {
  if (o.dictionary.empty()) throw UsageError("--dictionary: give the dictionary file to fill");
  if (o.max_states < 1) throw UsageError("--max-states: must be >= 1");
  train::TrainConfig c = o.prefill.resolve();
  c.llm.cot = o.cot;
  Executor exec(c.threads);
  const std::string scene = o.prefill.scene.scene();
  const SceneArgs args = o.prefill.scene.args();
  auto probe = make_env(scene, args, 1, exec);
  const TaskInfo task = probe->task();
  llm::TaskRules rules = scene_rules(scene, args);
  if (!rules)
    throw UsageError("--scene " + scene + ": the scene has no rules to measure agreement with");
  auto svc = train::make_rating_service(c.llm, task, rules, o.dictionary, c.llm.cot, c.seed);
  llm::AgreementCounter count(*svc, rules, task.action_names);
  const auto t0 = std::chrono::steady_clock::now();
  auto add = [&](uint64_t key, const std::string& text) { count.add(key, text); };
  if (o.episodes < 0) throw UsageError("--episodes: must be >= 0 (0: prefill's walk)");
  auto r =
      o.episodes > 0
          ? walk_episodes(o, scene, args, c.seed, exec, *svc, add)
          : llm::prefill(
                [&](int n) { return make_env(scene, args, n, exec); }, *svc, c.seed, o.max_states,
                [&](const llm::PrefillResult& p) {
                  if (o.prefill.quiet) return;
                  const double s =
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                  std::fprintf(stderr,
                               "llm agreement: depth %d, %lld states found, %lld newly "
                               "rated, %s\n",
                               p.depth, static_cast<long long>(p.states_found),
                               static_cast<long long>(p.states_rated),
                               run::duration_text(s).c_str());
                },
                add);
  const llm::Agreement a = count.result();
  nlohmann::json groups = nlohmann::json::array();
  for (const auto& g : a.groups)
    groups.push_back({{a.feature, g.value},
                      {"states", g.states},
                      {"argmax_agreement", g.argmax},
                      {"mean_abs_error", g.abs_error},
                      {"states_differing", g.differing}});
  std::string rater = svc->backend();
  if (c.llm.backend == "openai") rater += "/" + c.llm.model;
  nlohmann::json j{
      {"scene", scene},
      {"variant", task.variant},
      {"rater", rater},
      {"error_model", c.llm.backend != "rules" ? std::string()
                      : c.llm.error_rate > 0   ? c.llm.error_model
                                               : std::string("none")},
      {"error_rate", c.llm.backend == "rules" ? c.llm.error_rate : 0.0},
      {"cot", c.llm.cot},
      {"seed", c.seed},
      {"dictionary", o.dictionary},
      {"states", a.states},
      {"states_found", r.states_found},
      {"walk", o.episodes > 0 ? "episodes" : "prefill"},
      {"states_unrated", a.unrated},
      {"truncated", r.truncated},
      {"argmax_agreement", a.argmax_agreement},
      {"mean_abs_error", a.mean_abs_error},
      {"states_differing", a.differing},
      {"share_differing",
       a.states ? static_cast<double>(a.differing) / static_cast<double>(a.states) : 0.0},
      {"by", a.feature},
      {"groups", groups},
      {"llm_queries", svc->counters().queries},
      {"llm_failures", svc->counters().failures}};
  if (o.json) {
    print_json_line(j.dump());
    return;
  }
  std::printf(
      "%s %s, rater %s: %lld states, argmax agreement %.4f, mean absolute error %.4f, "
      "%lld states differ from the rules\n",
      scene.c_str(), task.variant.c_str(), rater.c_str(), static_cast<long long>(a.states),
      a.argmax_agreement, a.mean_abs_error, static_cast<long long>(a.differing));
  for (const auto& g : a.groups)
    std::printf("  %s %d: %lld states, argmax agreement %.4f, mean absolute error %.4f\n",
                a.feature.c_str(), g.value, static_cast<long long>(g.states), g.argmax,
                g.abs_error);
}

CommandRegistrar reg("llm", [](CLI::App& app) {
  auto o = std::make_shared<LlmOptions>();
  auto* cmd =
      app.add_subcommand("llm", "The LLM rating dictionary: stats, dump, prefill, agreement");
  cmd->require_subcommand(1);
  auto* s = cmd->add_subcommand("stats", "Counts of the dictionary: states, entries, contexts");
  s->add_option("--dictionary", o->dictionary, "the SQLite dictionary")->required();
  s->add_flag("--json", o->json, "one JSON line");
  s->callback([o] { stats(*o); });
  auto* d = cmd->add_subcommand("dump", "Every entry: state, action, rating, provenance");
  d->add_option("--dictionary", o->dictionary, "the SQLite dictionary")->required();
  d->add_flag("--json", o->json, "one JSON line per entry");
  d->callback([o] { dump(*o); });
  auto* p = cmd->add_subcommand(
      "prefill",
      "Rate every reachable state up front (breadth first over action prefixes from reset; exact "
      "for deterministic scenes such as DeepSea)");
  o->prefill.add_to(p, false, "", /*llm_only=*/true);
  p->get_option("--dictionary")->required();
  p->add_option("--max-states", o->max_states, "stop after this many states")
      ->capture_default_str();
  p->callback([o] {
    o->dictionary = o->prefill.value("dictionary");
    prefill(*o);
  });
  // Its own options: a subcommand's flags bind to one TrainFlags each.
  auto ag = std::make_shared<LlmOptions>();
  auto* g = cmd->add_subcommand(
      "agreement",
      "Rate every reachable state as prefill does (into --dictionary, which training reuses) and "
      "report how the rater agrees with the scene's rules, an exact oracle: states, "
      "argmax_agreement (the share of the rater's best-rated actions the rules rate best), "
      "mean_abs_error (per action), states_differing, and the same by a state feature (DeepSea: "
      "row, ROMAN: subtasks_done). Any rater: openai, replay (the dictionary alone), rules with "
      "an error model");
  ag->prefill.add_to(g, false, "", /*llm_only=*/true);
  g->get_option("--dictionary")->required();
  g->add_option("--max-states", ag->max_states, "stop after this many states")
      ->capture_default_str();
  g->add_flag("--json", ag->json, "one JSON line");
  g->add_option("--episodes", ag->episodes,
                "0: the states prefill's walk over action prefixes reaches (exact for DeepSea); N: "
                "the states N episodes of the scene's oracle visit, with --epsilon random "
                "decisions (ROMAN, whose walk stops where one decision leaves the state key as "
                "it was)")
      ->capture_default_str();
  g->add_option("--epsilon", ag->epsilon,
                "--episodes: the share of the oracle's decisions taken uniformly at random")
      ->capture_default_str();
  g->add_flag("--cot", ag->cot,
              "rate with the chain-of-thought prompts (llm-cot-argmax's; another context of the "
              "dictionary)");
  g->add_option("--envs", ag->envs, "--episodes: envs playing them (0: one per episode, up to 64)")
      ->capture_default_str();
  g->callback([ag] {
    ag->dictionary = ag->prefill.value("dictionary");
    agreement(*ag);
  });
});

}  // namespace
}  // namespace ige::app
