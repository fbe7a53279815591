#pragma once
/// Training configuration: a struct of defaults, which a scene's defaults (its SceneInfo's
/// train_defaults, read by from_json), then a JSON config file, then command-line flags override
/// (in that order). `to_json` is what DIR/config.json
/// holds, and `from_json` reads the same keys back.
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace ige::train {

/// PPO hyper-parameters (defaults follow the usual well-tested implementations, with a large
/// env batch for throughput).
struct PpoConfig {
  int num_envs = 1024;     ///< env instances stepped together
  int rollout_steps = 16;  ///< steps per env per update
  int minibatches = 4;     ///< minibatches per epoch
  int epochs = 4;          ///< passes over each rollout
  double lr = 1e-3;        ///< Adam learning rate (annealed linearly to 0 if anneal_lr)
  bool anneal_lr = true;
  double gamma = 0.99;  ///< discount (of the extrinsic return when intrinsic_head)
  double gae_lambda = 0.95;
  /// A second value head for the intrinsic return (Burda et al. 2018): the extrinsic reward's
  /// return uses gamma and ends with the episode; the intrinsic reward's (sum of lambda w b) uses
  /// gamma_intrinsic and ends with the episode only if intrinsic_episodic; the advantage is
  /// adv_coef_extrinsic A_e + adv_coef_intrinsic A_i. Off: one head for the summed reward.
  bool intrinsic_head = false;
  double gamma_intrinsic = 0.99;
  bool intrinsic_episodic = true;
  double adv_coef_extrinsic = 1.0, adv_coef_intrinsic = 1.0;
  double clip = 0.2;       ///< surrogate clipping
  bool clip_value = true;  ///< value clipping with the same range
  double ent_coef = 0.01;
  double vf_coef = 0.5;
  double max_grad_norm = 0.5;
  bool norm_adv = true;  ///< per minibatch
  bool norm_obs = true;  ///< running mean / std of observations
  double obs_clip = 5.0;
  std::vector<int> hidden = {64, 64};  ///< tanh hidden layers of actor and critic
  int chunk_rows = 256;                ///< rows per fixed GEMM chunk (threads take whole chunks)
  /// An env whose observations are one-hot rows (bsuite DeepSea's grid) is trained from each
  /// row's column instead of its N x N floats (the same sums in another order; the rows x
  /// inputs passes become rows + inputs). false: the dense rows, as any other env's.
  bool one_hot_rows = true;
  /// Staggered starts: before training, every env takes this many uniformly random actions and
  /// restarts after a random one of them, so that envs whose episodes all last the same number
  /// of steps (DeepSea's) do not run in lock-step, where every rollout would hold one band of
  /// an episode's steps only. These steps are outside env_steps and no learner sees them.
  /// 0: off; -1: the task's longest episode (TaskInfo::max_episode_steps).
  int stagger_steps = 0;
};

/// The intrinsic reward: which modules, and each one's lambda.
struct IntrinsicConfig {
  std::string method = "rl";  ///< rl, count, icm, rnd, ige, ige+count, ige+icm, ige+rnd
  double lambda_ige = 0.1;    ///< IGE-LLM scale lambda_i
  double lambda_count = 0.1;
  double lambda_icm = 0.1;
  double lambda_rnd = 0.1;
  double decay_fraction = 1.0;  ///< w_i falls linearly from 1 to 0 over this share of the run
  double icm_beta = 0.2;        ///< ICM forward-loss weight
  double intrinsic_lr = 1e-3;   ///< ICM / RND learning rate
  int feature_dim = 32;         ///< ICM features and RND embedding size
  /// Count: what identifies a visited state s_{t+1}: "exact" (its observation's bytes: a grid's
  /// cells) or "simhash" (Tang et al. 2017: sign(A s), A a fixed k x D Gaussian matrix, k =
  /// count_bits; for continuous observations).
  std::string count_hash = "exact";
  int count_bits = 32;
  /// RND (Burda et al. 2018, Table 5): the share of a rollout's samples, drawn at random, that
  /// train the predictor (0.25 there); 1 trains it on all of them.
  double rnd_update_proportion = 0.25;
  /// RND: its first rollouts only fit the observation normaliser (bonus 0, predictor untouched),
  /// Burda et al.'s initialisation of the normaliser before optimisation. Here the untrained
  /// policy's own first rollouts (near uniform), within the run's budget, not extra random-agent
  /// steps.
  int rnd_warmup_rollouts = 1;
  /// Which weights decay linearly to 0 over the run: "ige" (IGE-LLM's w_i only, the paper's
  /// method; count, ICM and RND keep their constant scale, as their papers do) or "all".
  std::string decay = "ige";
};

/// The LLM side of IGE-LLM and of the LLM policies.
struct LlmConfig {
  std::string backend = "rules";         ///< rules, openai, replay
  double error_rate = 0;                 ///< rules: share of states answered wrongly
  std::string error_model = "llm-like";  ///< rules: llm-like or flip (systems/llm RuleErrors)
  double jitter = 0;                     ///< rules: std of the noise on every rating
  std::string url;                       ///< openai: base URL
  std::string ca_file;                   ///< openai: CA certificates (PEM) to trust for https
  std::string model = "gpt-4";
  double temperature = 0.7;  ///< openai: sampling temperature (an LLM's own variety)
  double timeout_s = 30;
  int retries = 5;
  int max_in_flight = 8;
  double backoff_s = 0.5;  ///< first retry delay, doubled per retry
  bool cot = false;        ///< chain-of-thought prompts
  std::string dictionary;  ///< file; empty: DIR/dictionary.sqlite
};

struct TrainConfig {
  PpoConfig ppo;
  IntrinsicConfig intrinsic;
  LlmConfig llm;
  int64_t env_steps = 2000000;
  uint64_t seed = 1;
  int threads = 2;
  int eval_envs = 32;        ///< separate env instances, seeded apart; one episode each
  int evals = 20;            ///< evaluations over the run (metrics.csv rows)
  int checkpoint_evals = 1;  ///< write a checkpoint every this many evaluations
  /// Write the resume file (DIR/checkpoint/resume.bin) every this many updates; 0: never.
  /// Does not change what the run computes.
  int checkpoint_every = 10;
  bool eval_sample = true;  ///< also evaluate the sampling policy (eval_return_sample)
};

/// One field of TrainConfig, declared once (config.cpp's table): its place in DIR/config.json's
/// "train" object (`section`.`key`; section "" for the top level), its `ige train` flag without
/// dashes ("" when only a config file sets it) and the flag's help. to_json, from_json, the
/// flags with their help and defaults, and resolving given flags all come from this list.
struct ConfigField {
  std::string section, key, flag, help;
  std::function<nlohmann::json(const TrainConfig&)> get;
  /// Sets the field from a JSON value of its type; throws nlohmann::json::exception otherwise.
  std::function<void(TrainConfig&, const nlohmann::json&)> set;
};
const std::vector<ConfigField>& config_fields();

nlohmann::json to_json(const TrainConfig& c);
/// Reads any subset of to_json's keys; throws UsageError naming an unknown key or bad value.
void from_json(const nlohmann::json& j, TrainConfig& c);
/// A finished run's "train" object as to_json writes it today: a run written before
/// llm.error_model existed had flip errors (or none), so that is filled in; every other missing
/// key takes its default. Throws UsageError as from_json.
nlohmann::json upgrade_run_config(const nlohmann::json& train);
/// A "train" object without the keys its method never reads (the count's hash unless it counts,
/// the intrinsic head's settings without the head),
/// so two runs equal under it compute the same numbers.
nlohmann::json without_unread_keys(const nlohmann::json& train);
/// A method's own defaults, over the scene's and under a config file's and the flags: rnd and
/// ige+rnd get Burda et al. 2018's set-up (two value heads, the intrinsic return non-episodic,
/// advantages 2 : 1); both gammas stay the scene's (PpoConfig's gamma_intrinsic, 0.99, is
/// theirs), the same for every method. Empty for the others.
nlohmann::json method_train_defaults(const std::string& method);
/// Throws UsageError naming the flag when a value is out of range.
void validate(const TrainConfig& c);

/// The methods `ige train --method` knows, for messages.
const std::vector<std::string>& method_names();
bool method_uses_llm(const std::string& method);

}  // namespace ige::train
