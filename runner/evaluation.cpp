#include "runner/evaluation.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "engine/durable_file.hpp"
#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "runner/spec.hpp"
#include "scenes/registry.hpp"
#include "trainers/config.hpp"

namespace ige::run {
namespace fs = std::filesystem;

namespace {

std::string hex_fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// Messages from the checkpoint loader name --checkpoint; `ige robustness` takes runs by --runs.
[[noreturn]] void rethrow_as(const UsageError& e, const std::string& flag) {
  std::string m = e.what();
  const std::string from = "--checkpoint";
  if (flag != from && m.rfind(from, 0) == 0) m = flag + m.substr(from.size());
  throw UsageError(m);
}

}  // namespace

TrainedRun load_run(const std::string& dir, const std::string& flag) {
  TrainedRun r;
  r.dir = dir;
  train::CheckpointInfo info;
  std::string path;
  try {
    path = train::checkpoint_path(dir);
    r.policy = std::make_shared<train::CheckpointPolicy>(train::CheckpointPolicy::load(path));
  } catch (const UsageError& e) {
    rethrow_as(e, flag);
  }
  info = r.policy->info();
  r.scene = info.scene;
  r.variant = info.variant;
  r.method = info.method;
  r.env_steps = info.env_steps;
  {
    std::string bytes;
    read_whole_file(path, bytes);
    r.model_id = hex_fnv1a(bytes);
  }
  // DIR/checkpoint/policy.json -> DIR/config.json, written by the same `ige train`.
  fs::path cfg = fs::path(path).parent_path().parent_path() / "config.json";
  if (fs::is_regular_file(cfg)) {
    std::ifstream in(cfg);
    nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.is_object())
      throw UsageError(flag + ": '" + cfg.string() + "' is not valid JSON");
    try {
      if (j.contains("scene") && j["scene"].get<std::string>() != r.scene)
        throw UsageError(flag + ": '" + cfg.string() + "' names scene " +
                         j["scene"].get<std::string>() + " but its checkpoint " + r.scene);
      if (j.contains("scene_args"))
        r.scene_args = j["scene_args"].get<std::map<std::string, std::string>>();
      r.scene_revision = j.value("scene_revision", "");
      if (j.contains("train") && j["train"].contains("seed"))
        r.seed = std::to_string(j["train"]["seed"].get<uint64_t>());
      if (j.contains("train") && j["train"].contains("intrinsic"))
        r.method = j["train"]["intrinsic"].value("method", r.method);
      if (j.contains("train") && j["train"].is_object()) {
        train::TrainConfig c;
        const nlohmann::json& l = j["train"].value("llm", nlohmann::json::object());
        c.llm.backend = l.value("backend", c.llm.backend);
        c.llm.error_rate = l.value("error_rate", c.llm.error_rate);
        c.llm.error_model = l.value("error_model", c.llm.error_model);
        c.llm.model = l.value("model", c.llm.model);
        r.rater = rater_label(c, r.method);
      }
    } catch (const nlohmann::json::exception& e) {
      throw UsageError(flag + ": '" + cfg.string() + "' is damaged: " + e.what());
    }
  }
  return r;
}

SceneArgs run_scene_args(const TrainedRun& run, const std::string& scene, const SceneArgs& given) {
  if (!scene.empty() && !run.scene.empty() && scene != run.scene)
    throw UsageError("--scene " + scene + ": the checkpoint in '" + run.dir +
                     "' was trained on --scene " + run.scene + " (" + run.scene + "/" +
                     run.variant + ", " + std::to_string(run.policy->obs_dim()) +
                     " observation values, " + std::to_string(run.policy->num_actions()) +
                     " actions); evaluate it with --scene " + run.scene);
  SceneArgs a = run.scene_args;
  if (!run.scene.empty()) {
    const SceneInfo& info = scene_info(run.scene);
    if (info.args_of_revision) a = info.args_of_revision(run.scene_revision, std::move(a));
  }
  for (const auto& [k, v] : given) a[k] = v;
  return a;
}

int eval_env_count(int envs, int episodes) {
  if (envs < 0) throw UsageError("--envs must be at least 1 (0: one per episode, up to 64)");
  return envs > 0 ? std::min(envs, episodes) : std::min(episodes, 64);
}

void check_epsilon(double epsilon, bool oracle) {
  if (!(epsilon >= 0 && epsilon <= 1)) throw UsageError("--epsilon must be in [0, 1]");
  if (epsilon > 0 && !oracle) throw UsageError("--epsilon: only with --policy oracle");
}

const std::function<int32_t(const VecEnv&, int)>& scene_oracle(const VecEnv& env) {
  const SceneInfo& info = scene_info(env.task().scene);
  if (!info.oracle) {
    std::string with;
    for (const SceneInfo* s : scenes())
      if (s->oracle) with += (with.empty() ? "" : ", ") + s->name;
    throw UsageError("--policy oracle: --scene " + info.name +
                     " has no oracle (scenes with one: " + with + ")");
  }
  return info.oracle;
}

int32_t oracle_choice(const std::function<int32_t(const VecEnv&, int)>& oracle, const VecEnv& env,
                      int i, double epsilon, Pcg32& rng) {
  if (epsilon > 0 && rng.uniform_double() < epsilon)
    return static_cast<int32_t>(rng.below(static_cast<uint32_t>(env.action_space().n)));
  return oracle(env, i);
}

EvalStats run_episodes(VecEnv& env, const EvalSpec& o) {
  if (o.episodes < 1) throw UsageError("--episodes must be at least 1");
  const SceneInfo& info = scene_info(env.task().scene);
  std::function<int32_t(const VecEnv&, int)> oracle;
  if (o.policy == "oracle") oracle = scene_oracle(env);
  if (o.policy == "checkpoint") {
    IGE_ASSERT(o.checkpoint != nullptr, "policy checkpoint needs a checkpoint");
    o.checkpoint->check_env(env, /*any_variant=*/true);
  } else if (o.policy != "oracle" && o.policy != "random") {
    throw UsageError("--policy: unknown policy '" + o.policy +
                     "'; allowed: oracle, random, checkpoint");
  }
  check_epsilon(o.epsilon, o.policy == "oracle");
  const int envs = env.num_envs();
  const size_t n = static_cast<size_t>(envs);
  const uint32_t num_actions = static_cast<uint32_t>(env.action_space().n);

  // Every env plays episodes back to back (the env's own reset after each one); episode k is
  // the k-th to start, in (step, env index) order, and its policy draws from stream k. An env
  // whose episode ends once all `episodes` have started idles: it is stepped with the others and
  // nothing it does counts. Which episodes are played, and each one's course, depend on the seed
  // and the env count but not on the thread count; the sums run in episode order. Each episode
  // counts whatever its outcome (the set is fixed by start times, not by how they end).
  const int total = o.episodes;
  EvalStats s;
  std::vector<int32_t> actions(n);
  std::vector<Pcg32> policy_rng(n);
  std::vector<int> episode_of(n, -1);  // the episode env u plays, -1: idle
  std::vector<double> ret(n);
  std::vector<int> len(n);
  std::vector<uint8_t> ep_success(static_cast<size_t>(total));
  std::vector<double> ep_return(static_cast<size_t>(total));
  std::vector<int> ep_len(static_cast<size_t>(total));
  std::vector<double> ep_progress(static_cast<size_t>(total));
  int started = 0, finished = 0;
  auto start = [&](size_t u) {
    if (started >= total) {
      episode_of[u] = -1;
      return;
    }
    episode_of[u] = started;
    policy_rng[u] = eval_policy_stream(o.seed, static_cast<uint64_t>(started));
    ret[u] = 0;
    len[u] = 0;
    ++started;
  };
  env.reset(o.seed);
  for (size_t u = 0; u < n; ++u) start(u);
  while (finished < total) {
    if (o.policy == "checkpoint") {
      if (o.greedy)
        o.checkpoint->act(env.observations(), envs, actions);
      else
        o.checkpoint->sample(env.observations(), envs, policy_rng, actions);
    } else {
      for (size_t u = 0; u < n; ++u)
        actions[u] = o.policy == "oracle"
                         ? oracle_choice(oracle, env, static_cast<int>(u), o.epsilon, policy_rng[u])
                         : static_cast<int32_t>(policy_rng[u].below(num_actions));
    }
    env.step(actions);
    for (size_t u = 0; u < n; ++u) {
      const int k = episode_of[u];
      if (k < 0) continue;
      ret[u] += env.rewards()[u];
      ++len[u];
      if (!env.terminated()[u] && !env.truncated()[u]) continue;
      const int i = static_cast<int>(u);
      // Judged now: the scene may look at the state the episode ended in.
      const bool ok = env.is_success(i, ret[u]);
      const size_t kk = static_cast<size_t>(k);
      ep_success[kk] = ok ? 1 : 0;
      ep_return[kk] = ret[u];
      ep_len[kk] = len[u];
      ep_progress[kk] = env.progress(i);
      // Where a failed episode stuck, for a scene that says (ROMAN: the first sub-task its last
      // state had not done).
      if (info.stuck_at && !ok) ++s.failed_at[info.stuck_at(env, i)];
      ++finished;
      if (o.progress) o.progress(finished, total);
      start(u);  // the env has reset itself in this step: its next episode begins
    }
  }
  for (size_t k = 0; k < static_cast<size_t>(total); ++k) {
    s.successes += ep_success[k];
    s.return_sum += ep_return[k];
    s.decision_sum += ep_len[k];
    s.progress_sum += ep_progress[k];
  }
  s.episodes = total;
  return s;
}

// The checkpoint records the scene and variant but not the scene's other settings (DeepSea's
// paper observation is normalised, so a size-8 policy would load on size 16). The run folder's
// config.json holds the task as the trainer saw it: its goal text is made from the full scene
// config, so a different one means the checkpoint is for another scene setup.
void check_run_task(const std::string& checkpoint, const VecEnv& env) {
  namespace fs = std::filesystem;
  fs::path p(checkpoint);
  if (fs::is_regular_file(p)) p = p.parent_path();
  for (const fs::path& dir : {p, p.parent_path()}) {
    std::ifstream in(dir / "config.json");
    if (!in) continue;
    nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    // (a config.json that is not a run's, or damaged, gives nothing to check against)
    if (j.is_discarded() || !j.is_object() || !j.contains("task") || !j["task"].is_object()) return;
    const nlohmann::json& t = j["task"];
    if (!t.contains("goal") || !t["goal"].is_string()) return;
    // (a missing or non-integer max_episode_steps differs from any task's)
    const bool steps_match = t.contains("max_episode_steps") &&
                             t["max_episode_steps"].is_number_integer() &&
                             t["max_episode_steps"].get<int64_t>() == env.task().max_episode_steps;
    if (t["goal"].get<std::string>() != env.task().goal || !steps_match)
      throw UsageError(
          "--checkpoint: trained on " +
          (j.contains("scene") && j["scene"].is_string() ? j["scene"].get<std::string>() : "?") +
          " with flags " + (j.contains("scene_args") ? j["scene_args"].dump() : std::string("{}")) +
          ", which is not the scene given here (pass the same scene flags)");
    return;
  }
}

EnvZeroPolicy::EnvZeroPolicy(const std::string& name, const VecEnv& env, uint64_t seed,
                             const std::string& checkpoint, double epsilon)
    : name_(name),
      env_(env),
      rng_(Pcg32::from(seed, 0x72656e646572ULL)),
      epsilon_(epsilon),
      oracle_rng_(eval_policy_stream(seed, 0)) {
  check_epsilon(epsilon, name_ == "oracle");
  if (name_ == "checkpoint") {
    // Loads and checks against the env's scene, variant and spaces (UsageError on a mismatch).
    trained_ = std::make_unique<train::CheckpointPolicy>(train::CheckpointPolicy::load(checkpoint));
    trained_->check_env(env);
    check_run_task(checkpoint, env);
  }
  if (name_ == "oracle") oracle_ = scene_oracle(env);
}

int32_t EnvZeroPolicy::act() {
  if (name_ == "random") return static_cast<int32_t>(rng_.below(env_.action_space().n));
  if (trained_) {
    int32_t a = 0;
    trained_->act(env_.observations().first(env_.obs_dim()), 1, std::span<int32_t>(&a, 1));
    return a;
  }
  return oracle_choice(oracle_, env_, 0, epsilon_, oracle_rng_);
}

}  // namespace ige::run
