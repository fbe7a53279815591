#include "trainers/config.hpp"

#include <algorithm>

#include "engine/error.hpp"

namespace ige::train {

const std::vector<std::string>& method_names() {
  static const std::vector<std::string> v = {"rl",  "count",     "icm",     "rnd",
                                             "ige", "ige+count", "ige+icm", "ige+rnd"};
  return v;
}

bool method_uses_llm(const std::string& m) {
  return m.rfind("ige", 0) == 0;
}

nlohmann::json to_json(const TrainConfig& c) {
  const PpoConfig& p = c.ppo;
  const IntrinsicConfig& i = c.intrinsic;
  const LlmConfig& l = c.llm;
  return nlohmann::json{{"ppo",
                         {{"num_envs", p.num_envs},
                          {"rollout_steps", p.rollout_steps},
                          {"minibatches", p.minibatches},
                          {"epochs", p.epochs},
                          {"lr", p.lr},
                          {"anneal_lr", p.anneal_lr},
                          {"gamma", p.gamma},
                          {"gae_lambda", p.gae_lambda},
                          {"clip", p.clip},
                          {"clip_value", p.clip_value},
                          {"ent_coef", p.ent_coef},
                          {"vf_coef", p.vf_coef},
                          {"max_grad_norm", p.max_grad_norm},
                          {"norm_adv", p.norm_adv},
                          {"norm_obs", p.norm_obs},
                          {"obs_clip", p.obs_clip},
                          {"hidden", p.hidden},
                          {"chunk_rows", p.chunk_rows}}},
                        {"intrinsic",
                         {{"method", i.method},
                          {"lambda_ige", i.lambda_ige},
                          {"lambda_count", i.lambda_count},
                          {"lambda_icm", i.lambda_icm},
                          {"lambda_rnd", i.lambda_rnd},
                          {"decay_fraction", i.decay_fraction},
                          {"icm_beta", i.icm_beta},
                          {"intrinsic_lr", i.intrinsic_lr},
                          {"feature_dim", i.feature_dim}}},
                        // The API key is never part of the config: it stays in OPENAI_API_KEY.
                        {"llm",
                         {{"backend", l.backend},
                          {"error_rate", l.error_rate},
                          {"url", l.url},
                          {"model", l.model},
                          {"timeout_s", l.timeout_s},
                          {"retries", l.retries},
                          {"max_in_flight", l.max_in_flight},
                          {"backoff_s", l.backoff_s},
                          {"cot", l.cot},
                          {"dictionary", l.dictionary}}},
                        {"env_steps", c.env_steps},
                        {"seed", c.seed},
                        {"threads", c.threads},
                        {"eval_envs", c.eval_envs},
                        {"evals", c.evals},
                        {"checkpoint_evals", c.checkpoint_evals}};
}

namespace {

template <class T>
void take(const nlohmann::json& j, const char* section, const char* key, T& out) {
  if (!j.contains(key)) return;
  try {
    out = j.at(key).get<T>();
  } catch (const std::exception&) {
    throw UsageError(std::string("config file: ") + section + key + " has the wrong type");
  }
}

void check_keys(const nlohmann::json& j, const nlohmann::json& ref, const std::string& where) {
  if (!j.is_object()) throw UsageError("config file: " + where + " must be a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!ref.contains(it.key()))
      throw UsageError("config file: unknown key '" + where + it.key() + "'");
}

}  // namespace

void from_json(const nlohmann::json& j, TrainConfig& c) {
  const nlohmann::json ref = to_json(TrainConfig{});
  check_keys(j, ref, "");
  if (j.contains("ppo")) {
    const auto& p = j["ppo"];
    check_keys(p, ref["ppo"], "ppo.");
    PpoConfig& o = c.ppo;
    take(p, "ppo.", "num_envs", o.num_envs), take(p, "ppo.", "rollout_steps", o.rollout_steps);
    take(p, "ppo.", "minibatches", o.minibatches), take(p, "ppo.", "epochs", o.epochs);
    take(p, "ppo.", "lr", o.lr), take(p, "ppo.", "anneal_lr", o.anneal_lr);
    take(p, "ppo.", "gamma", o.gamma), take(p, "ppo.", "gae_lambda", o.gae_lambda);
    take(p, "ppo.", "clip", o.clip), take(p, "ppo.", "clip_value", o.clip_value);
    take(p, "ppo.", "ent_coef", o.ent_coef), take(p, "ppo.", "vf_coef", o.vf_coef);
    take(p, "ppo.", "max_grad_norm", o.max_grad_norm), take(p, "ppo.", "norm_adv", o.norm_adv);
    take(p, "ppo.", "norm_obs", o.norm_obs), take(p, "ppo.", "obs_clip", o.obs_clip);
    take(p, "ppo.", "hidden", o.hidden), take(p, "ppo.", "chunk_rows", o.chunk_rows);
  }
  if (j.contains("intrinsic")) {
    const auto& p = j["intrinsic"];
    check_keys(p, ref["intrinsic"], "intrinsic.");
    IntrinsicConfig& o = c.intrinsic;
    take(p, "intrinsic.", "method", o.method), take(p, "intrinsic.", "lambda_ige", o.lambda_ige);
    take(p, "intrinsic.", "lambda_count", o.lambda_count);
    take(p, "intrinsic.", "lambda_icm", o.lambda_icm);
    take(p, "intrinsic.", "lambda_rnd", o.lambda_rnd);
    take(p, "intrinsic.", "decay_fraction", o.decay_fraction);
    take(p, "intrinsic.", "icm_beta", o.icm_beta);
    take(p, "intrinsic.", "intrinsic_lr", o.intrinsic_lr);
    take(p, "intrinsic.", "feature_dim", o.feature_dim);
  }
  if (j.contains("llm")) {
    const auto& p = j["llm"];
    check_keys(p, ref["llm"], "llm.");
    LlmConfig& o = c.llm;
    take(p, "llm.", "backend", o.backend), take(p, "llm.", "error_rate", o.error_rate);
    take(p, "llm.", "url", o.url), take(p, "llm.", "model", o.model);
    take(p, "llm.", "timeout_s", o.timeout_s), take(p, "llm.", "retries", o.retries);
    take(p, "llm.", "max_in_flight", o.max_in_flight), take(p, "llm.", "backoff_s", o.backoff_s),
        take(p, "llm.", "cot", o.cot);
    take(p, "llm.", "dictionary", o.dictionary);
  }
  take(j, "", "env_steps", c.env_steps), take(j, "", "seed", c.seed);
  take(j, "", "threads", c.threads), take(j, "", "eval_envs", c.eval_envs);
  take(j, "", "evals", c.evals), take(j, "", "checkpoint_evals", c.checkpoint_evals);
}

void validate(const TrainConfig& c) {
  const auto& m = method_names();
  if (std::find(m.begin(), m.end(), c.intrinsic.method) == m.end())
    throw UsageError("--method: unknown method '" + c.intrinsic.method +
                     "'; allowed: rl, count, icm, rnd, ige, ige+count, ige+icm, ige+rnd, "
                     "llm-argmax, llm-cot-argmax");
  auto nonneg = [](double x, const char* flag) {
    if (!(x >= 0)) throw UsageError(std::string(flag) + ": must be >= 0");
  };
  nonneg(c.intrinsic.lambda_ige, "--lambda");
  nonneg(c.intrinsic.lambda_count, "--lambda-count");
  nonneg(c.intrinsic.lambda_icm, "--lambda-icm");
  nonneg(c.intrinsic.lambda_rnd, "--lambda-rnd");
  if (!(c.intrinsic.decay_fraction > 0 && c.intrinsic.decay_fraction <= 1))
    throw UsageError("--decay-fraction: must be in (0, 1]");
  if (c.env_steps <= 0) throw UsageError("--env-steps: must be a positive number of env steps");
  if (c.ppo.num_envs < 1 || c.ppo.num_envs > (1 << 20))
    throw UsageError("--envs: must be 1 to 1048576");
  if (c.threads < 1 || c.threads > 256) throw UsageError("--threads: must be 1 to 256");
  if (c.ppo.rollout_steps < 1) throw UsageError("--rollout-steps: must be >= 1");
  if (c.ppo.minibatches < 1 || c.ppo.minibatches > c.ppo.num_envs * c.ppo.rollout_steps)
    throw UsageError("--minibatches: must be 1 to envs x rollout steps");
  if (c.ppo.epochs < 1) throw UsageError("--epochs: must be >= 1");
  if (!(c.ppo.lr > 0)) throw UsageError("--lr: must be > 0");
  if (c.ppo.hidden.empty() || *std::min_element(c.ppo.hidden.begin(), c.ppo.hidden.end()) < 1)
    throw UsageError("config file: ppo.hidden must list one or more positive layer sizes");
  if (c.ppo.chunk_rows < 1) throw UsageError("config file: ppo.chunk_rows must be >= 1");
  if (c.eval_envs < 1) throw UsageError("--eval-envs: must be >= 1");
  if (c.evals < 1) throw UsageError("--evals: must be >= 1");
  if (!(c.llm.error_rate >= 0 && c.llm.error_rate <= 1))
    throw UsageError("--llm-error-rate: must be in [0, 1]");
  if (c.llm.backend != "rules" && c.llm.backend != "openai" && c.llm.backend != "replay")
    throw UsageError("--llm: unknown backend '" + c.llm.backend +
                     "'; allowed: rules, openai, replay");
  if (!(c.llm.timeout_s > 0)) throw UsageError("--llm-timeout: must be > 0 seconds");
  if (c.llm.retries < 0) throw UsageError("--llm-retries: must be >= 0");
  if (!(c.llm.backoff_s >= 0)) throw UsageError("--llm-backoff: must be >= 0 seconds");
  if (c.llm.max_in_flight < 1) throw UsageError("--llm-max-in-flight: must be >= 1");
}

}  // namespace ige::train
