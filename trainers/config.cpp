#include "trainers/config.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>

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

namespace {

// A JSON number outside what the field's type holds (nlohmann's get<int> on 1e48 is undefined
// behaviour: found by tests/fuzz/fuzz_config.cpp).
struct OutOfRange {};

template <class T>
T checked(const nlohmann::json& j) {
  if constexpr (std::is_same_v<T, bool> || std::is_same_v<T, std::string>) {
    return j.get<T>();
  } else if constexpr (std::is_integral_v<T>) {
    if (j.is_number_unsigned()) {
      const auto v = j.get<uint64_t>();
      if (v > static_cast<uint64_t>(std::numeric_limits<T>::max())) throw OutOfRange{};
      return static_cast<T>(v);
    }
    if (j.is_number_integer()) {
      const auto v = j.get<int64_t>();
      if constexpr (std::is_unsigned_v<T>) {
        if (v < 0) throw OutOfRange{};
        if (static_cast<uint64_t>(v) > static_cast<uint64_t>(std::numeric_limits<T>::max()))
          throw OutOfRange{};
      } else if (v < static_cast<int64_t>(std::numeric_limits<T>::min()) ||
                 v > static_cast<int64_t>(std::numeric_limits<T>::max())) {
        throw OutOfRange{};
      }
      return static_cast<T>(v);
    }
    // 1e6 for a count: a whole number in range is taken.
    const double d = j.get<double>();
    if (!(d == std::floor(d)) || !(d >= static_cast<double>(std::numeric_limits<T>::min())) ||
        !(d < std::ldexp(1.0, std::numeric_limits<T>::digits)))
      throw OutOfRange{};
    return static_cast<T>(d);
  } else if constexpr (std::is_floating_point_v<T>) {
    // Every JSON number fits a double; a float field would need a range check here.
    static_assert(std::is_same_v<T, double>, "config fields are double, not float");
    return j.get<double>();
  } else {                                 // std::vector<U>
    if (!j.is_array()) return j.get<T>();  // throws nlohmann's type error
    T out;
    for (const auto& e : j) out.push_back(checked<typename T::value_type>(e));
    return out;
  }
}

// A field two levels down (c.ppo.lr) or at the top (c.seed).
template <class S, class T>
ConfigField field(const char* section, const char* key, const char* flag, const char* help,
                  S TrainConfig::*sec, T S::*mem) {
  ConfigField f{section, key, flag, help, {}, {}};
  f.get = [sec, mem](const TrainConfig& c) { return nlohmann::json((c.*sec).*mem); };
  f.set = [sec, mem](TrainConfig& c, const nlohmann::json& j) { (c.*sec).*mem = checked<T>(j); };
  return f;
}
template <class T>
ConfigField top(const char* key, const char* flag, const char* help, T TrainConfig::*mem) {
  ConfigField f{"", key, flag, help, {}, {}};
  f.get = [mem](const TrainConfig& c) { return nlohmann::json(c.*mem); };
  f.set = [mem](TrainConfig& c, const nlohmann::json& j) { c.*mem = checked<T>(j); };
  return f;
}

}  // namespace

const std::vector<ConfigField>& config_fields() {
  using C = TrainConfig;
  using P = PpoConfig;
  using I = IntrinsicConfig;
  using L = LlmConfig;
  static const std::vector<ConfigField> fields = {
      field("ppo", "num_envs", "envs", "env instances", &C::ppo, &P::num_envs),
      field("ppo", "rollout_steps", "rollout-steps", "PPO steps per env per update", &C::ppo,
            &P::rollout_steps),
      field("ppo", "minibatches", "minibatches", "PPO minibatches per epoch", &C::ppo,
            &P::minibatches),
      field("ppo", "epochs", "epochs", "PPO epochs per update", &C::ppo, &P::epochs),
      field("ppo", "lr", "lr", "Adam learning rate, annealed to 0", &C::ppo, &P::lr),
      field("ppo", "anneal_lr", "", "", &C::ppo, &P::anneal_lr),
      field("ppo", "gamma", "gamma",
            "discount (of the extrinsic return with --intrinsic-head true)", &C::ppo, &P::gamma),
      field("ppo", "intrinsic_head", "intrinsic-head",
            "a second value head for the intrinsic return, with its own discount "
            "(--gamma-intrinsic; Burda et al. 2018; true by default for rnd and ige+rnd, with a "
            "non-episodic intrinsic return and advantages 2 : 1; with rl its return is 0)",
            &C::ppo, &P::intrinsic_head),
      field("ppo", "gamma_intrinsic", "gamma-intrinsic",
            "with --intrinsic-head true: the intrinsic return's discount", &C::ppo,
            &P::gamma_intrinsic),
      field("ppo", "intrinsic_episodic", "intrinsic-episodic",
            "with --intrinsic-head true: the intrinsic return ends with the episode (false: it "
            "runs on across episodes, as RND's)",
            &C::ppo, &P::intrinsic_episodic),
      field("ppo", "adv_coef_extrinsic", "", "", &C::ppo, &P::adv_coef_extrinsic),
      field("ppo", "adv_coef_intrinsic", "", "", &C::ppo, &P::adv_coef_intrinsic),
      field("ppo", "gae_lambda", "", "", &C::ppo, &P::gae_lambda),
      field("ppo", "clip", "", "", &C::ppo, &P::clip),
      field("ppo", "clip_value", "", "", &C::ppo, &P::clip_value),
      field("ppo", "ent_coef", "", "", &C::ppo, &P::ent_coef),
      field("ppo", "vf_coef", "", "", &C::ppo, &P::vf_coef),
      field("ppo", "max_grad_norm", "", "", &C::ppo, &P::max_grad_norm),
      field("ppo", "norm_adv", "", "", &C::ppo, &P::norm_adv),
      field("ppo", "norm_obs", "", "", &C::ppo, &P::norm_obs),
      field("ppo", "obs_clip", "", "", &C::ppo, &P::obs_clip),
      field("ppo", "hidden", "", "", &C::ppo, &P::hidden),
      field("ppo", "chunk_rows", "", "", &C::ppo, &P::chunk_rows),
      field("ppo", "one_hot_rows", "", "", &C::ppo, &P::one_hot_rows),
      field("ppo", "stagger_steps", "stagger-steps",
            "before training, every env takes this many random actions and restarts after a "
            "random one of them, so that episodes of one length do not run in lock-step "
            "(outside the budget, unseen by the learner; 0: off; -1: the task's longest episode, "
            "DeepSea's default)",
            &C::ppo, &P::stagger_steps),
      // --method and --lambda are resolved by the command (llm-argmax trains nothing; --lambda
      // is IGE's lambda_i or the scale of count / icm / rnd alone).
      field("intrinsic", "method", "", "", &C::intrinsic, &I::method),
      field("intrinsic", "lambda_ige", "", "", &C::intrinsic, &I::lambda_ige),
      field("intrinsic", "lambda_count", "lambda-count", "count-based scale in ige+count",
            &C::intrinsic, &I::lambda_count),
      field("intrinsic", "lambda_icm", "lambda-icm", "ICM scale in ige+icm", &C::intrinsic,
            &I::lambda_icm),
      field("intrinsic", "lambda_rnd", "lambda-rnd", "RND scale in ige+rnd", &C::intrinsic,
            &I::lambda_rnd),
      field("intrinsic", "decay_fraction", "decay-fraction",
            "share of the run over which w_i falls linearly from 1 to 0", &C::intrinsic,
            &I::decay_fraction),
      field("intrinsic", "decay", "decay-intrinsic",
            "which intrinsic weights decay over the run: ige (IGE-LLM's w_i only, the paper's; "
            "count, icm, rnd keep their scale) or all",
            &C::intrinsic, &I::decay),
      field("intrinsic", "rnd_update_proportion", "rnd-update-proportion",
            "rnd: share of each rollout's samples that train the predictor (Burda et al.: 0.25)",
            &C::intrinsic, &I::rnd_update_proportion),
      field("intrinsic", "rnd_warmup_rollouts", "rnd-warmup-rollouts",
            "rnd: first rollouts that only fit its observation normaliser (bonus 0)", &C::intrinsic,
            &I::rnd_warmup_rollouts),
      field("intrinsic", "icm_beta", "", "", &C::intrinsic, &I::icm_beta),
      field("intrinsic", "intrinsic_lr", "", "", &C::intrinsic, &I::intrinsic_lr),
      field("intrinsic", "feature_dim", "", "", &C::intrinsic, &I::feature_dim),
      field("intrinsic", "count_hash", "count-hash",
            "count: how a visited state is identified: exact (its observation) or simhash (Tang "
            "et al. 2017, for continuous observations)",
            &C::intrinsic, &I::count_hash),
      field("intrinsic", "count_bits", "count-bits", "count: SimHash code bits (1 to 64)",
            &C::intrinsic, &I::count_bits),
      // The API key is never part of the config: it stays in OPENAI_API_KEY.
      field("llm", "backend", "llm",
            "rater: rules (offline task-knowledge rater in this process, not an LLM), openai "
            "(OpenAI-compatible endpoint), replay (the dictionary alone)",
            &C::llm, &L::backend),
      field("llm", "error_rate", "llm-error-rate",
            "rules: share of states the rater answers wrongly (seeded per state; llm-like: of the "
            "states that have a plausible wrong action)",
            &C::llm, &L::error_rate),
      field("llm", "error_model", "llm-error-model",
            "rules: llm-like (a wrong answer rates a plausible wrong action best: DeepSea's other "
            "move, ROMAN's later or visible skill), flip (every rating r -> 1 - r) or systematic "
            "(one misconception over a band of states, DeepSea's rows or ROMAN's next sub-task, "
            "graded with a confidence, fixed per seed and state key; chain-of-thought misrates "
            "half the band)",
            &C::llm, &L::error_model),
      field("llm", "jitter", "llm-jitter",
            "rules: std of the Gaussian noise on every rating (seeded per state)", &C::llm,
            &L::jitter),
      field("llm", "url", "llm-url", "openai: base URL; posts to BASE/chat/completions", &C::llm,
            &L::url),
      field("llm", "ca_file", "llm-ca-file",
            "openai: PEM file of the CA certificates to trust for an https --llm-url (default: "
            "the system's); the certificate and host name are always checked",
            &C::llm, &L::ca_file),
      field("llm", "model", "llm-model", "openai: model name", &C::llm, &L::model),
      field("llm", "temperature", "llm-temperature",
            "openai: sampling temperature (0 gives one answer per prompt; recorded with each "
            "rating)",
            &C::llm, &L::temperature),
      field("llm", "timeout_s", "llm-timeout", "openai: seconds per request", &C::llm,
            &L::timeout_s),
      field("llm", "retries", "llm-retries", "openai: retries on 429, 5xx, timeouts, bad replies",
            &C::llm, &L::retries),
      field("llm", "max_in_flight", "llm-max-in-flight", "openai: requests at once", &C::llm,
            &L::max_in_flight),
      field("llm", "backoff_s", "llm-backoff",
            "openai: first retry delay in s, doubled per retry (429 honours Retry-After)", &C::llm,
            &L::backoff_s),
      field("llm", "cot", "", "", &C::llm, &L::cot),
      field("llm", "dictionary", "dictionary",
            "the rating dictionary (SQLite) to share or reuse (empty: DIR/dictionary.sqlite)",
            &C::llm, &L::dictionary),
      top("env_steps", "env-steps", "env steps to train for", &C::env_steps),
      top("seed", "seed", "seed of the run", &C::seed),
      top("threads", "threads", "threads", &C::threads),
      top("eval_envs", "eval-envs", "separate evaluation envs, one episode each", &C::eval_envs),
      top("evals", "evals", "evaluations over the run (rows of metrics.csv)", &C::evals),
      top("checkpoint_evals", "", "", &C::checkpoint_evals),
      top("checkpoint_every", "checkpoint-every",
          "write DIR/checkpoint/resume.bin every N PPO updates (0: never), so `ige train "
          "--resume DIR` goes on from the last one after a crash or kill",
          &C::checkpoint_every),
      top("eval_sample", "eval-sample",
          "also evaluate the sampling policy on the same episodes (metrics.csv "
          "eval_return_sample, eval_success_sample; the paper's curves)",
          &C::eval_sample),
  };
  return fields;
}

nlohmann::json to_json(const TrainConfig& c) {
  nlohmann::json j = nlohmann::json::object();
  for (const ConfigField& f : config_fields()) {
    if (f.section.empty())
      j[f.key] = f.get(c);
    else
      j[f.section][f.key] = f.get(c);
  }
  return j;
}

void from_json(const nlohmann::json& j, TrainConfig& c) {
  if (!j.is_object()) throw UsageError("config file: the train config must be a JSON object");
  auto known = [](const std::string& section, const std::string& key) {
    for (const ConfigField& f : config_fields())
      if (f.section == section && f.key == key) return true;
    return false;
  };
  auto is_section = [](const std::string& key) {
    for (const ConfigField& f : config_fields())
      if (f.section == key) return true;
    return false;
  };
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (is_section(it.key())) {
      if (!it.value().is_object())
        throw UsageError("config file: " + it.key() + ". must be a JSON object");
      for (auto jt = it.value().begin(); jt != it.value().end(); ++jt)
        if (!known(it.key(), jt.key()))
          throw UsageError("config file: unknown key '" + it.key() + "." + jt.key() + "'");
    } else if (!known("", it.key())) {
      throw UsageError("config file: unknown key '" + it.key() + "'");
    }
  }
  for (const ConfigField& f : config_fields()) {
    const nlohmann::json* v = nullptr;
    if (f.section.empty()) {
      if (j.contains(f.key)) v = &j.at(f.key);
    } else if (j.contains(f.section) && j.at(f.section).contains(f.key)) {
      v = &j.at(f.section).at(f.key);
    }
    if (!v) continue;
    try {
      f.set(c, *v);
    } catch (const nlohmann::json::exception&) {
      throw UsageError("config file: " + (f.section.empty() ? "" : f.section + ".") + f.key +
                       " has the wrong type");
    } catch (const OutOfRange&) {
      throw UsageError("config file: " + (f.section.empty() ? "" : f.section + ".") + f.key +
                       " is out of range for its type (" + v->dump() + ")");
    }
  }
}

nlohmann::json upgrade_run_config(const nlohmann::json& train) {
  nlohmann::json j = train;
  // (Fields of the wrong type are read here as absent: from_json below names them.)
  auto number_of = [](const nlohmann::json& o, const char* k) {
    return o.contains(k) && o[k].is_number() ? o[k].get<double>() : 0.0;
  };
  auto text_of = [](const nlohmann::json& o, const char* k) {
    return o.contains(k) && o[k].is_string() ? o[k].get<std::string>() : std::string();
  };
  if (j.is_object() && j.contains("llm") && j["llm"].is_object() &&
      !j["llm"].contains("error_model"))
    j["llm"]["error_model"] = number_of(j["llm"], "error_rate") > 0 ? "flip" : "llm-like";
  // Runs from before llm.temperature asked the openai backend at temperature 0 (other backends
  // never read it: they get today's default, so `ige experiment` keeps their finished runs).
  if (j.is_object() && j.contains("llm") && j["llm"].is_object() &&
      !j["llm"].contains("temperature") && text_of(j["llm"], "backend") == "openai")
    j["llm"]["temperature"] = 0.0;
  // Runs from before the RND switches trained the predictor on every sample, without warm-up.
  if (j.is_object() && j.contains("intrinsic") && j["intrinsic"].is_object()) {
    nlohmann::json& in = j["intrinsic"];
    if (!in.contains("rnd_update_proportion")) in["rnd_update_proportion"] = 1.0;
    if (!in.contains("rnd_warmup_rollouts")) in["rnd_warmup_rollouts"] = 0;
  }
  // Runs from before staggered starts (21 December) started every env together.
  if (j.is_object() && j.contains("ppo") && j["ppo"].is_object() &&
      !j["ppo"].contains("stagger_steps"))
    j["ppo"]["stagger_steps"] = 0;
  TrainConfig c;
  from_json(j, c);
  return to_json(c);
}

nlohmann::json method_train_defaults(const std::string& method) {
  if (method == "rnd" || method == "ige+rnd")
    return {{"ppo",
             {{"intrinsic_head", true},
              {"intrinsic_episodic", false},
              {"adv_coef_extrinsic", 2.0},
              {"adv_coef_intrinsic", 1.0}}}};
  return nlohmann::json::object();
}

nlohmann::json without_unread_keys(const nlohmann::json& train) {
  nlohmann::json j = train;
  if (j.contains("intrinsic") && j["intrinsic"].is_object()) {
    nlohmann::json& in = j["intrinsic"];
    const std::string m = in.value("method", "");
    if (m != "count" && m != "ige+count") in.erase("count_hash"), in.erase("count_bits");
    if (m != "rnd" && m != "ige+rnd")
      in.erase("rnd_update_proportion"), in.erase("rnd_warmup_rollouts");
    // With no module or IGE's alone, "ige" and "all" decay the same weights.
    if (m == "rl" || m == "ige") in.erase("decay");
  }
  if (j.contains("ppo") && j["ppo"].is_object() && !j["ppo"].value("intrinsic_head", false)) {
    nlohmann::json& p = j["ppo"];
    for (const char* k :
         {"gamma_intrinsic", "intrinsic_episodic", "adv_coef_extrinsic", "adv_coef_intrinsic"})
      p.erase(k);
  }
  return j;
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
  if (c.intrinsic.count_hash != "exact" && c.intrinsic.count_hash != "simhash")
    throw UsageError("--count-hash: unknown '" + c.intrinsic.count_hash +
                     "'; allowed: exact, simhash");
  if (c.intrinsic.count_bits < 1 || c.intrinsic.count_bits > 64)
    throw UsageError("--count-bits: must be 1 to 64");
  if (!(c.intrinsic.decay_fraction > 0 && c.intrinsic.decay_fraction <= 1))
    throw UsageError("--decay-fraction: must be in (0, 1]");
  if (c.intrinsic.decay != "ige" && c.intrinsic.decay != "all")
    throw UsageError("--decay-intrinsic: unknown '" + c.intrinsic.decay + "'; allowed: ige, all");
  if (!(c.intrinsic.rnd_update_proportion > 0 && c.intrinsic.rnd_update_proportion <= 1))
    throw UsageError("--rnd-update-proportion: must be in (0, 1]");
  if (c.intrinsic.rnd_warmup_rollouts < 0) throw UsageError("--rnd-warmup-rollouts: must be >= 0");
  if (c.env_steps <= 0) throw UsageError("--env-steps: must be a positive number of env steps");
  if (c.ppo.num_envs < 1 || c.ppo.num_envs > (1 << 20))
    throw UsageError("--envs: must be 1 to 1048576");
  if (c.threads < 1 || c.threads > 256) throw UsageError("--threads: must be 1 to 256");
  if (c.ppo.rollout_steps < 1) throw UsageError("--rollout-steps: must be >= 1");
  if (c.ppo.stagger_steps < -1)
    throw UsageError("--stagger-steps: must be >= 0, or -1 for the task's longest episode");
  if (c.ppo.minibatches < 1 || c.ppo.minibatches > c.ppo.num_envs * c.ppo.rollout_steps)
    throw UsageError("--minibatches: must be 1 to envs x rollout steps");
  if (c.ppo.epochs < 1) throw UsageError("--epochs: must be >= 1");
  if (!(c.ppo.lr > 0)) throw UsageError("--lr: must be > 0");
  if (!(c.ppo.gamma >= 0 && c.ppo.gamma <= 1)) throw UsageError("--gamma: must be in [0, 1]");
  if (!(c.ppo.gamma_intrinsic >= 0 && c.ppo.gamma_intrinsic <= 1))
    throw UsageError("--gamma-intrinsic: must be in [0, 1]");
  if (!(c.ppo.adv_coef_extrinsic >= 0 && c.ppo.adv_coef_intrinsic >= 0 &&
        c.ppo.adv_coef_extrinsic + c.ppo.adv_coef_intrinsic > 0))
    throw UsageError(
        "config file: ppo.adv_coef_extrinsic and ppo.adv_coef_intrinsic must be >= 0, not both "
        "0");
  if (c.ppo.hidden.empty() || *std::min_element(c.ppo.hidden.begin(), c.ppo.hidden.end()) < 1)
    throw UsageError("config file: ppo.hidden must list one or more positive layer sizes");
  if (c.ppo.chunk_rows < 1) throw UsageError("config file: ppo.chunk_rows must be >= 1");
  if (c.eval_envs < 1) throw UsageError("--eval-envs: must be >= 1");
  if (c.evals < 1) throw UsageError("--evals: must be >= 1");
  if (c.checkpoint_every < 0) throw UsageError("--checkpoint-every: must be >= 0 (0: never)");
  if (!(c.llm.error_rate >= 0 && c.llm.error_rate <= 1))
    throw UsageError("--llm-error-rate: must be in [0, 1]");
  if (c.llm.error_model != "llm-like" && c.llm.error_model != "flip" &&
      c.llm.error_model != "systematic")
    throw UsageError("--llm-error-model: unknown model '" + c.llm.error_model +
                     "'; allowed: llm-like, flip, systematic");
  if (!(c.llm.jitter >= 0 && c.llm.jitter <= 1))
    throw UsageError("--llm-jitter: must be in [0, 1]");
  if (c.llm.backend != "rules" && c.llm.backend != "openai" && c.llm.backend != "replay")
    throw UsageError("--llm: unknown backend '" + c.llm.backend +
                     "'; allowed: rules, openai, replay");
  if (!(c.llm.timeout_s > 0)) throw UsageError("--llm-timeout: must be > 0 seconds");
  if (!(c.llm.temperature >= 0 && c.llm.temperature <= 2))
    throw UsageError("--llm-temperature: must be in [0, 2] (the OpenAI API's range)");
  if (c.llm.retries < 0) throw UsageError("--llm-retries: must be >= 0");
  if (!(c.llm.backoff_s >= 0)) throw UsageError("--llm-backoff: must be >= 0 seconds");
  if (c.llm.max_in_flight < 1) throw UsageError("--llm-max-in-flight: must be >= 1");
}

}  // namespace ige::train
