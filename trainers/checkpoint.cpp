#include "trainers/checkpoint.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <utility>
#include <vector>

#include "engine/durable_file.hpp"
#include "engine/error.hpp"

namespace ige::train {
namespace fs = std::filesystem;

namespace {
constexpr const char* kFormat = "ige-actor-critic-v1";
}  // namespace

std::string checkpoint_path(const std::string& dir) {
  fs::path p(dir);
  if (fs::is_regular_file(p)) return p.string();
  if (fs::is_regular_file(p / "policy.json")) return (p / "policy.json").string();
  if (fs::is_regular_file(p / "checkpoint" / "policy.json"))
    return (p / "checkpoint" / "policy.json").string();
  throw UsageError("--checkpoint: no checkpoint in '" + dir +
                   "' (expected DIR/checkpoint/policy.json written by `ige train`)");
}

void save_checkpoint(const std::string& dir, const ActorCritic& ac, const CheckpointInfo& info) {
  nlohmann::json j{
      {"format", kFormat},
      {"scene", info.scene},
      {"variant", info.variant},
      {"method", info.method},
      {"action_names", info.action_names},
      {"env_steps", info.env_steps},
      {"obs_dim", ac.obs_dim},
      {"num_actions", ac.num_actions},
      {"actor_sizes", ac.actor.sizes()},
      {"critic_sizes", ac.critic.sizes()},
      {"norm_obs", ac.norm_obs},
      {"obs_clip", ac.obs_clip},
      {"obs_mean", ac.obs_rms.mean()},
      {"obs_var", ac.obs_rms.var()},
      {"obs_count", ac.obs_rms.count()},
      {"actor", std::vector<float>(ac.actor.params().begin(), ac.actor.params().end())},
      {"critic", std::vector<float>(ac.critic.params().begin(), ac.critic.params().end())}};
  fs::path d = fs::path(dir) / "checkpoint";
  std::error_code ec;
  fs::create_directories(d, ec);
  write_file_durably(d / "policy.json", j.dump());
}

ActorCritic load_checkpoint(const std::string& dir, CheckpointInfo* info) {
  const std::string path = checkpoint_path(dir);
  std::string text;
  read_whole_file(path, text);  // unreadable: empty, refused below as not a checkpoint
  return parse_checkpoint(text, path, info);
}

ActorCritic parse_checkpoint(const std::string& text, const std::string& path,
                             CheckpointInfo* info) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("format") || j["format"] != kFormat)
    throw UsageError("--checkpoint: '" + path + "' is not an ige checkpoint (" + kFormat + ")");
  try {
    // Sizes are checked before anything is allocated from them (fuzz_checkpoint found a
    // negative size reaching std::vector).
    auto bad = [&](const std::string& what) {
      return UsageError("--checkpoint: '" + path + "': " + what);
    };
    auto size_of = [&](const nlohmann::json& v, const char* what) {
      if (!v.is_number_integer() || v.get<int64_t>() < 1 || v.get<int64_t>() > (1 << 20))
        throw bad(std::string(what) + " must be a whole number from 1 to 1048576");
      return static_cast<int>(v.get<int64_t>());
    };
    auto sizes_of = [&](const char* key) {
      const nlohmann::json& v = j.at(key);
      if (!v.is_array() || v.size() < 2 || v.size() > 16)
        throw bad(std::string(key) + " must list 2 to 16 layer sizes");
      std::vector<int> out;
      for (const auto& e : v) out.push_back(size_of(e, key));
      return out;
    };
    const auto as = sizes_of("actor_sizes");
    const int od = size_of(j.at("obs_dim"), "obs_dim"),
              na = size_of(j.at("num_actions"), "num_actions");
    if (as.front() != od || as.back() != na)
      throw bad("actor_sizes do not run from obs_dim to num_actions");
    std::vector<int> hidden(as.begin() + 1, as.end() - 1);
    const auto cs = sizes_of("critic_sizes");
    if (!j.at("obs_clip").is_number() || !(std::fabs(j.at("obs_clip").get<double>()) < 1e30))
      throw bad("obs_clip must be a number");
    const int heads = cs.empty() ? 0 : cs.back();
    if (heads != 1 && heads != 2)
      throw UsageError("--checkpoint: '" + path + "': the critic has " + std::to_string(heads) +
                       " value heads (1 or 2 expected)");
    ActorCritic ac(od, na, hidden, j.at("norm_obs").get<bool>(), j.at("obs_clip").get<float>(),
                   heads);
    if (ac.critic.sizes() != cs)
      throw UsageError("--checkpoint: '" + path + "': critic sizes do not match the actor's");
    auto a = j.at("actor").get<std::vector<float>>();
    auto c = j.at("critic").get<std::vector<float>>();
    if (a.size() != ac.actor.num_params() || c.size() != ac.critic.num_params())
      throw UsageError("--checkpoint: '" + path + "': parameter count does not match its sizes");
    std::copy(a.begin(), a.end(), ac.actor.params().begin());
    std::copy(c.begin(), c.end(), ac.critic.params().begin());
    // Both the mean and the variance (fuzz_checkpoint: a shorter obs_var was read past its end).
    auto mean = j.at("obs_mean").get<std::vector<double>>();
    auto var = j.at("obs_var").get<std::vector<double>>();
    if (mean.size() != static_cast<size_t>(od) || var.size() != static_cast<size_t>(od))
      throw UsageError("--checkpoint: '" + path + "': normaliser size differs from obs_dim");
    ac.obs_rms.set(std::move(mean), std::move(var), j.at("obs_count").get<double>());
    if (info) {
      info->scene = j.value("scene", "");
      info->variant = j.value("variant", "");
      info->method = j.value("method", "");
      info->action_names = j.value("action_names", std::vector<std::string>{});
      info->env_steps = j.value("env_steps", int64_t{0});
    }
    return ac;
  } catch (const nlohmann::json::exception& e) {
    throw UsageError("--checkpoint: '" + path + "' is damaged: " + e.what());
  }
}

CheckpointPolicy CheckpointPolicy::load(const std::string& dir) {
  CheckpointPolicy p;
  p.ac_ = load_checkpoint(dir, &p.info_);
  return p;
}

void CheckpointPolicy::check_env(const VecEnv& env, bool any_variant) const {
  const TaskInfo& t = env.task();
  if (!info_.scene.empty() &&
      (t.scene != info_.scene || (!any_variant && t.variant != info_.variant)))
    throw UsageError("--checkpoint: trained on " + info_.scene + "/" + info_.variant +
                     ", but the env is " + t.scene + "/" + t.variant);
  if (env.obs_dim() != static_cast<size_t>(ac_.obs_dim))
    throw UsageError("--checkpoint: the policy takes " + std::to_string(ac_.obs_dim) +
                     " observation values, the env gives " + std::to_string(env.obs_dim()) +
                     " (check --size / --variant)");
  if (env.action_space().kind != Space::Kind::kDiscrete || env.action_space().n != ac_.num_actions)
    throw UsageError("--checkpoint: the policy has " + std::to_string(ac_.num_actions) +
                     " actions, the env " + std::to_string(env.action_space().n));
}

void CheckpointPolicy::logits(std::span<const float> obs, int rows) {
  norm_.resize(static_cast<size_t>(rows) * static_cast<size_t>(ac_.obs_dim));
  ac_.normalize(obs, static_cast<size_t>(rows), norm_);
  ac_.actor.forward(ConstMatMap(norm_.data(), rows, ac_.obs_dim), work_);
  const Mat& l = work_.h.back();
  logits_.assign(l.data(), l.data() + l.size());
}

void CheckpointPolicy::act(std::span<const float> obs, int rows, std::span<int32_t> actions) {
  logits(obs, rows);
  greedy_actions(logits_, rows, ac_.num_actions, actions);
}

void CheckpointPolicy::probabilities(std::span<const float> obs, int rows, std::span<float> out) {
  logits(obs, rows);
  const size_t a = static_cast<size_t>(ac_.num_actions);
  IGE_ASSERT(out.size() == static_cast<size_t>(rows) * a, "probabilities: rows x actions values");
  for (size_t i = 0; i < static_cast<size_t>(rows); ++i) {
    const float* l = logits_.data() + i * a;
    const float mx = *std::max_element(l, l + a);
    double sum = 0;
    for (size_t k = 0; k < a; ++k) sum += std::exp(static_cast<double>(l[k] - mx));
    for (size_t k = 0; k < a; ++k)
      out[i * a + k] = static_cast<float>(std::exp(static_cast<double>(l[k] - mx)) / sum);
  }
}

void CheckpointPolicy::sample(std::span<const float> obs, int rows, std::span<Pcg32> rngs,
                              std::span<int32_t> actions) {
  logits(obs, rows);
  const int a = ac_.num_actions;
  for (int i = 0; i < rows; ++i) {
    const size_t u = static_cast<size_t>(i);
    float logp = 0;
    actions[u] =
        sample_softmax(logits_.data() + u * static_cast<size_t>(a), a, rngs[u].uniform(), &logp);
  }
}

}  // namespace ige::train
