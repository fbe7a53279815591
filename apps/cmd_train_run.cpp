#include "apps/cmd_train_run.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/checkpoint.hpp"
#include "trainers/intrinsic.hpp"
#include "trainers/llm_policy.hpp"
#include "trainers/ppo.hpp"
#include "trainers/ratings.hpp"

namespace ige::app {
namespace fs = std::filesystem;

void TrainFlags::add_to(CLI::App* c, bool with_out) {
  cmd = c;
  scene.add_to(c);
  // Every default shown is the one resolve() applies for the scene help is about: the trainer's
  // own (trainers/config.hpp) under the scene's train_defaults.
  train::TrainConfig d;
  if (const SceneInfo* s = find_scene(scene.help_scene())) train::from_json(s->train_defaults, d);
  method = d.intrinsic.method;
  lambda = d.intrinsic.lambda_ige;
  lambda_count = d.intrinsic.lambda_count;
  lambda_icm = d.intrinsic.lambda_icm;
  lambda_rnd = d.intrinsic.lambda_rnd;
  decay_fraction = d.intrinsic.decay_fraction;
  llm = d.llm.backend;
  llm_error_rate = d.llm.error_rate;
  llm_model = d.llm.model;
  llm_timeout = d.llm.timeout_s;
  llm_retries = d.llm.retries;
  llm_max_in_flight = d.llm.max_in_flight;
  llm_backoff = d.llm.backoff_s;
  seed = d.seed;
  env_steps = d.env_steps;
  envs = d.ppo.num_envs;
  threads = d.threads;
  eval_envs = d.eval_envs;
  evals = d.evals;
  rollout_steps = d.ppo.rollout_steps;
  epochs = d.ppo.epochs;
  minibatches = d.ppo.minibatches;
  lr = d.ppo.lr;
  c->add_option("--method", method,
                "rl, count, icm, rnd, ige, ige+count, ige+icm, ige+rnd, or the untrained LLM "
                "policies llm-argmax, llm-cot-argmax")
      ->capture_default_str();
  c->add_option("--lambda", lambda,
                "lambda of the method's intrinsic term (IGE-LLM's lambda_i; for count/icm/rnd "
                "their scale)")
      ->capture_default_str();
  c->add_option("--lambda-count", lambda_count, "count-based scale in ige+count")
      ->capture_default_str();
  c->add_option("--lambda-icm", lambda_icm, "ICM scale in ige+icm")->capture_default_str();
  c->add_option("--lambda-rnd", lambda_rnd, "RND scale in ige+rnd")->capture_default_str();
  c->add_option("--decay-fraction", decay_fraction,
                "share of the run over which w_i falls linearly from 1 to 0")
      ->capture_default_str();
  c->add_option("--llm", llm,
                "rater: rules (offline task-knowledge rater in this process, not an LLM), openai "
                "(OpenAI-compatible endpoint), replay (the dictionary alone)")
      ->capture_default_str();
  c->add_option("--llm-error-rate", llm_error_rate,
                "rules: share of states the rater answers wrongly (seeded)")
      ->capture_default_str();
  c->add_option("--llm-url", llm_url, "openai: base URL; posts to BASE/chat/completions");
  c->add_option("--llm-model", llm_model, "openai: model name")->capture_default_str();
  c->add_option("--llm-timeout", llm_timeout, "openai: seconds per request")->capture_default_str();
  c->add_option("--llm-retries", llm_retries, "openai: retries on 429, 5xx, timeouts, bad replies")
      ->capture_default_str();
  c->add_option("--llm-max-in-flight", llm_max_in_flight, "openai: requests at once")
      ->capture_default_str();
  c->add_option("--llm-backoff", llm_backoff,
                "openai: first retry delay in s, doubled per retry (429 honours Retry-After)")
      ->capture_default_str();
  c->add_flag("--llm-cot", llm_cot, "chain-of-thought prompts for ige (llm-cot-argmax always)");
  c->add_option(
      "--dictionary", dictionary,
      "the rating dictionary (SQLite) to share or reuse (default: DIR/dictionary.sqlite)");
  c->add_option("--seed", seed, "seed of the run")->capture_default_str();
  c->add_option("--env-steps", env_steps, "env steps to train for")->capture_default_str();
  c->add_option("--envs", envs, "env instances")->capture_default_str();
  c->add_option("--threads", threads, "threads")->capture_default_str();
  c->add_option("--eval-envs", eval_envs, "separate evaluation envs, one episode each")
      ->capture_default_str();
  c->add_option("--evals", evals, "evaluations over the run (rows of metrics.csv)")
      ->capture_default_str();
  c->add_option("--rollout-steps", rollout_steps, "PPO steps per env per update")
      ->capture_default_str();
  c->add_option("--epochs", epochs, "PPO epochs per update")->capture_default_str();
  c->add_option("--minibatches", minibatches, "PPO minibatches per epoch")->capture_default_str();
  c->add_option("--lr", lr, "Adam learning rate, annealed to 0")->capture_default_str();
  c->add_option("--config", config_file, "JSON file with any keys of DIR/config.json's \"train\"");
  if (with_out) c->add_option("--out", out, "run folder (default runs/SCENE-METHOD-seedN)");
  c->add_flag("--quiet", quiet, "no progress output");
}

bool TrainFlags::given(const std::string& name) const {
  auto* o = cmd->get_option_no_throw("--" + name);
  return o && o->count() > 0;
}

train::TrainConfig TrainFlags::resolve() const {
  train::TrainConfig c;
  train::from_json(scene_info(scene.scene()).train_defaults, c);
  if (!config_file.empty()) {
    std::ifstream in(config_file);
    if (!in) throw UsageError("--config: cannot read '" + config_file + "'");
    nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_discarded()) throw UsageError("--config: '" + config_file + "' is not valid JSON");
    if (j.contains("train")) j = j["train"];  // a run's config.json works as a config file
    train::from_json(j, c);
  }
  std::string m = method;
  if (m == "llm-argmax" || m == "llm-cot-argmax") m = "ige";  // same rating service, no PPO
  if (given("method") || config_file.empty()) c.intrinsic.method = m;
  if (given("lambda")) {
    if (m.rfind("ige", 0) == 0)
      c.intrinsic.lambda_ige = lambda;
    else
      c.intrinsic.lambda_count = c.intrinsic.lambda_icm = c.intrinsic.lambda_rnd = lambda;
  }
  if (given("lambda-count")) c.intrinsic.lambda_count = lambda_count;
  if (given("lambda-icm")) c.intrinsic.lambda_icm = lambda_icm;
  if (given("lambda-rnd")) c.intrinsic.lambda_rnd = lambda_rnd;
  if (given("decay-fraction")) c.intrinsic.decay_fraction = decay_fraction;
  if (given("llm")) c.llm.backend = llm;
  if (given("llm-error-rate")) c.llm.error_rate = llm_error_rate;
  if (given("llm-url")) c.llm.url = llm_url;
  if (given("llm-model")) c.llm.model = llm_model;
  if (given("llm-timeout")) c.llm.timeout_s = llm_timeout;
  if (given("llm-retries")) c.llm.retries = llm_retries;
  if (given("llm-backoff")) c.llm.backoff_s = llm_backoff;
  if (given("llm-max-in-flight")) c.llm.max_in_flight = llm_max_in_flight;
  if (llm_cot || method == "llm-cot-argmax") c.llm.cot = true;
  if (given("dictionary")) c.llm.dictionary = dictionary;
  if (given("seed")) c.seed = seed;
  if (given("env-steps")) c.env_steps = env_steps;
  if (given("envs")) c.ppo.num_envs = envs;
  if (given("threads")) c.threads = threads;
  if (given("eval-envs")) c.eval_envs = eval_envs;
  if (given("evals")) c.evals = evals;
  if (given("rollout-steps")) c.ppo.rollout_steps = rollout_steps;
  if (given("epochs")) c.ppo.epochs = epochs;
  if (given("minibatches")) c.ppo.minibatches = minibatches;
  if (given("lr")) c.ppo.lr = lr;
  train::validate(c);
  return c;
}

namespace {

void write_atomic(const fs::path& path, const std::string& text) {
  fs::path tmp = path;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) throw RuntimeFailure("cannot write " + tmp.string());
    out << text;
    out.flush();
    if (!out) throw RuntimeFailure("cannot write " + tmp.string());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw RuntimeFailure("cannot rename " + tmp.string() + ": " + ec.message());
}

constexpr const char* kMetricsHeader =
    "env_steps,wall_s,sps,eval_return,eval_success,train_return,intrinsic_mean,w_i,llm_queries,"
    "dict_hits,dict_size\n";

std::string csv_row(const train::MetricsRow& r) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "%lld,%.3f,%.1f,%.6f,%.6f,%.6f,%.6g,%.6f,%lld,%lld,%lld\n",
                static_cast<long long>(r.env_steps), r.wall_s, r.sps, r.eval_return, r.eval_success,
                r.train_return, r.intrinsic_mean, r.w_i, static_cast<long long>(r.llm_queries),
                static_cast<long long>(r.dict_hits), static_cast<long long>(r.dict_size));
  return buf;
}

// Progress on stderr: a bar that redraws on a terminal, one plain line per evaluation otherwise.
struct Progress {
  bool on, tty;
  std::string label;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  double last_draw = -1;
  double last_eval = -1;
  void update(int64_t done, int64_t total) {
    if (!on || !tty) return;
    double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (t - last_draw < 0.2 && done < total) return;
    last_draw = t;
    const int width = 30;
    int fill = static_cast<int>(width * static_cast<double>(done) / static_cast<double>(total));
    std::string bar(static_cast<size_t>(fill), '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s[%s] %5.1f%% %lld/%lld steps %.0f steps/s eval %s   ", label.c_str(),
                 bar.c_str(), 100.0 * static_cast<double>(done) / static_cast<double>(total),
                 static_cast<long long>(done), static_cast<long long>(total),
                 t > 0 ? static_cast<double>(done) / t : 0.0,
                 last_eval < 0 ? "-" : std::to_string(last_eval).substr(0, 5).c_str());
    if (done >= total) std::fputc('\n', stderr);
  }
  void eval(const train::MetricsRow& r) {
    last_eval = r.eval_return;
    if (!on || tty) return;
    std::fprintf(stderr,
                 "%ssteps=%lld wall_s=%.1f sps=%.0f eval_return=%.3f eval_success=%.3f "
                 "train_return=%.3f w_i=%.3f llm_queries=%lld dict_size=%lld\n",
                 label.c_str(), static_cast<long long>(r.env_steps), r.wall_s, r.sps, r.eval_return,
                 r.eval_success, r.train_return, r.w_i, static_cast<long long>(r.llm_queries),
                 static_cast<long long>(r.dict_size));
  }
};

}  // namespace

nlohmann::json run_training(const RunOptions& o) {
  const train::TrainConfig& c = o.config;
  train::validate(c);
  // Everything that can reject the input happens before the first file is written.
  Executor exec(c.threads);
  auto env = make_env(o.scene, o.args, c.ppo.num_envs, exec);
  auto eval_env = make_env(o.scene, o.args, c.eval_envs, exec);
  const TaskInfo& task = env->task();
  fs::path dir(o.out);
  const bool uses_llm = train::method_uses_llm(c.intrinsic.method);
  std::string dict_path = c.llm.dictionary;
  if (uses_llm && dict_path.empty()) dict_path = (dir / "dictionary.sqlite").string();
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw UsageError("--out: cannot create '" + dir.string() + "': " + ec.message());
  std::unique_ptr<llm::RatingService> ratings;
  if (uses_llm) ratings = train::make_rating_service(c.llm, task, dict_path, c.llm.cot, c.seed);
  fs::remove(dir / "summary.json", ec);  // a stale summary must not speak for this run

  nlohmann::json cfg_json{{"scene", o.scene},
                          {"scene_args", o.args},
                          {"task",
                           {{"scene", task.scene},
                            {"variant", task.variant},
                            {"goal", task.goal},
                            {"action_names", task.action_names},
                            {"max_episode_steps", task.max_episode_steps}}},
                          {"policy", o.policy.empty() ? "ppo" : o.policy},
                          {"dictionary", dict_path},
                          {"train", train::to_json(c)}};
  write_atomic(dir / "config.json", cfg_json.dump(2) + "\n");

  std::ofstream metrics(dir / "metrics.csv", std::ios::trunc);
  if (!metrics) throw RuntimeFailure("cannot write " + (dir / "metrics.csv").string());
  metrics << kMetricsHeader << std::flush;

  nlohmann::json summary{{"completed", false}, {"method", c.intrinsic.method}};
  Progress prog{o.progress, ::isatty(2) != 0, o.label};
  try {
    if (!o.policy.empty()) {
      auto t0 = std::chrono::steady_clock::now();
      train::EvalResult e = train::evaluate_llm_argmax(*eval_env, *ratings, c.seed + 1000003, exec);
      double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      train::MetricsRow r;
      r.wall_s = wall;
      r.eval_return = e.mean_return;
      r.eval_success = e.success;
      r.llm_queries = ratings->counters().queries;
      r.dict_hits = ratings->counters().hits;
      r.dict_size = ratings->size();
      metrics << csv_row(r) << std::flush;
      prog.eval(r);
      summary = {{"completed", true},
                 {"method", o.policy},
                 {"final_eval_return", e.mean_return},
                 {"final_eval_success", e.success},
                 {"env_steps", 0},
                 {"sps_mean", 0},
                 {"wall_s", wall},
                 {"llm_queries", r.llm_queries},
                 {"llm_failures", ratings->counters().failures},
                 {"llm_misses", ratings->counters().misses},
                 {"dictionary_states", ratings->size()},
                 {"dictionary_entries", ratings->size() * ratings->num_actions()},
                 {"dictionary", dict_path}};
    } else {
      auto modules = train::make_modules(c, static_cast<int>(env->obs_dim()), env->action_space().n,
                                         ratings.get());
      train::PpoTrainer trainer(*env, eval_env.get(), c, exec, std::move(modules), ratings.get());
      train::CheckpointInfo info{task.scene, task.variant, task.action_names, 0,
                                 c.intrinsic.method};
      int evals_seen = 0;
      train::PpoTrainer::Hooks hooks;
      hooks.on_update = [&](int64_t d, int64_t t) { prog.update(d, t); };
      hooks.on_eval = [&](const train::MetricsRow& r) {
        metrics << csv_row(r) << std::flush;
        prog.eval(r);
        if (++evals_seen % std::max(1, c.checkpoint_evals) == 0) {
          info.env_steps = r.env_steps;
          train::save_checkpoint(dir.string(), trainer.model(), info);
        }
      };
      trainer.train(hooks);
      info.env_steps = trainer.env_steps();
      train::save_checkpoint(dir.string(), trainer.model(), info);
      const auto& h = trainer.history();
      const auto& t = trainer.times();
      double sum = t.total > 0 ? t.total : 1;
      summary = {{"completed", true},
                 {"method", c.intrinsic.method},
                 {"final_eval_return", h.empty() ? 0.0 : h.back().eval_return},
                 {"final_eval_success", h.empty() ? 0.0 : h.back().eval_success},
                 {"env_steps", trainer.env_steps()},
                 {"sps_mean", t.total > 0 ? static_cast<double>(trainer.env_steps()) / t.total : 0},
                 {"wall_s", t.total},
                 {"time_share",
                  {{"env", t.env / sum},
                   {"inference", t.inference / sum},
                   {"update", t.update / sum},
                   {"llm", t.llm / sum},
                   {"intrinsic", t.intrinsic / sum},
                   {"eval", t.eval / sum}}},
                 {"llm_queries", ratings ? ratings->counters().queries : 0},
                 {"llm_failures", ratings ? ratings->counters().failures : 0},
                 {"llm_misses", ratings ? ratings->counters().misses : 0},
                 {"dictionary_states", ratings ? ratings->size() : 0},
                 {"dictionary_entries", ratings ? ratings->size() * ratings->num_actions() : 0},
                 {"dictionary", uses_llm ? dict_path : ""},
                 {"checkpoint", (dir / "checkpoint" / "policy.json").string()}};
    }
  } catch (const std::exception& e) {
    summary["completed"] = false;
    summary["error"] = e.what();
    write_atomic(dir / "summary.json", summary.dump(2) + "\n");
    throw;
  }
  write_atomic(dir / "summary.json", summary.dump(2) + "\n");
  return summary;
}

}  // namespace ige::app
