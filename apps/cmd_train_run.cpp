#include "apps/cmd_train_run.hpp"

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/distributed_env.hpp"
#include "engine/durable_file.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/snapshot.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/checkpoint.hpp"
#include "trainers/intrinsic.hpp"
#include "trainers/llm_policy.hpp"
#include "trainers/ppo.hpp"
#include "trainers/ratings.hpp"

namespace ige::app {
namespace fs = std::filesystem;

namespace {

// How help names a field's type, from its default's JSON type.
const char* type_name(const nlohmann::json& v) {
  if (v.is_number_integer()) return "INT";
  if (v.is_number_float()) return "FLOAT";
  if (v.is_boolean()) return "BOOL";
  return "TEXT";
}

std::string default_text(const nlohmann::json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_float()) {
    std::ostringstream o;
    o << v.get<double>();
    return o.str();
  }
  return v.dump();
}

// A flag's text as a JSON value of the field's type (from its default's), or UsageError.
nlohmann::json parse_flag(const std::string& flag, const std::string& text,
                          const nlohmann::json& like) {
  if (like.is_string()) return text;
  char* end = nullptr;
  errno = 0;
  if (like.is_number_unsigned()) {
    const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno == ERANGE || text[0] == '-')
      throw UsageError("--" + flag + ": '" + text + "' is not a non-negative integer");
    return static_cast<uint64_t>(v);
  }
  if (like.is_number_integer()) {
    const long long v = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno == ERANGE)
      throw UsageError("--" + flag + ": '" + text + "' is not an integer");
    return v;
  }
  if (like.is_number_float()) {
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || errno == ERANGE)
      throw UsageError("--" + flag + ": '" + text + "' is not a number");
    return v;
  }
  if (like.is_boolean()) {
    if (text == "true" || text == "1") return true;
    if (text == "false" || text == "0") return false;
    throw UsageError("--" + flag + ": '" + text + "' is not a boolean; allowed: true, false");
  }
  throw UsageError("--" + flag + ": this field takes a config file");
}

train::TrainConfig help_defaults(const std::string& scene) {
  // Every default shown is the one resolve() applies for the scene help is about: the trainer's
  // own (trainers/config.hpp) under the scene's train_defaults.
  train::TrainConfig d;
  if (const SceneInfo* s = find_scene(scene)) train::from_json(s->train_defaults, d);
  return d;
}

}  // namespace

void TrainFlags::add_to(CLI::App* c, bool with_out) {
  cmd = c;
  scene.add_to(c);
  const train::TrainConfig d = help_defaults(scene.help_scene());
  method = d.intrinsic.method;
  lambda = d.intrinsic.lambda_ige;
  c->add_option("--method", method,
                "rl, count, icm, rnd, ige, ige+count, ige+icm, ige+rnd, or the untrained LLM "
                "policies llm-argmax, llm-cot-argmax")
      ->capture_default_str();
  c->add_option("--lambda", lambda,
                "lambda of the method's intrinsic term (IGE-LLM's lambda_i; for count/icm/rnd "
                "their scale)")
      ->capture_default_str();
  const auto& fields = train::config_fields();
  values_.assign(fields.size(), "");
  for (size_t i = 0; i < fields.size(); ++i) {
    const train::ConfigField& f = fields[i];
    if (f.flag.empty()) continue;
    const nlohmann::json v = f.get(d);
    const std::string def = default_text(v);
    auto* o = c->add_option("--" + f.flag, values_[i], f.help)->type_name(type_name(v));
    if (!def.empty()) o->default_str(def);
  }
  c->add_flag("--llm-cot", llm_cot, "chain-of-thought prompts for ige (llm-cot-argmax always)");
  c->add_option("--config", config_file, "JSON file with any keys of DIR/config.json's \"train\"");
  if (with_out) c->add_option("--out", out, "run folder (default runs/SCENE-METHOD-seedN)");
  c->add_flag("--quiet", quiet, "no progress output");
}

bool TrainFlags::given(const std::string& name) const {
  auto* o = cmd->get_option_no_throw("--" + name);
  return o && o->count() > 0;
}

std::string TrainFlags::value(const std::string& name) const {
  const auto& fields = train::config_fields();
  for (size_t i = 0; i < fields.size(); ++i)
    if (fields[i].flag == name && given(name)) return values_[i];
  return "";
}

train::TrainConfig TrainFlags::resolve() const {
  train::TrainConfig c;
  train::from_json(scene_info(scene.scene()).train_defaults, c);
  // The method: --method (or the command's choice, or the default without a config file), else
  // the config file's; its own defaults go under the file and the flags.
  const bool flag_method = given("method") || method_chosen || config_file.empty();
  std::string m = method;
  if (m == "llm-argmax" || m == "llm-cot-argmax") m = "ige";  // same rating service, no PPO
  nlohmann::json file;
  if (!config_file.empty()) {
    std::ifstream in(config_file);
    if (!in) throw UsageError("--config: cannot read '" + config_file + "'");
    file = nlohmann::json::parse(in, nullptr, false);
    if (file.is_discarded()) throw UsageError("--config: '" + config_file + "' is not valid JSON");
    // A run's config.json works as a config file, read as that run was trained.
    if (file.contains("train")) file = train::upgrade_run_config(file["train"]);
  }
  std::string defaults_of = flag_method ? m : "";
  if (!flag_method && file.contains("intrinsic") && file["intrinsic"].contains("method") &&
      file["intrinsic"]["method"].is_string())  // a wrong type is refused by from_json below
    defaults_of = file["intrinsic"]["method"].get<std::string>();
  train::from_json(train::method_train_defaults(defaults_of), c);
  if (!config_file.empty()) train::from_json(file, c);
  if (flag_method) c.intrinsic.method = m;
  if (given("lambda")) {
    if (m.rfind("ige", 0) == 0)
      c.intrinsic.lambda_ige = lambda;
    else
      c.intrinsic.lambda_count = c.intrinsic.lambda_icm = c.intrinsic.lambda_rnd = lambda;
  }
  const auto& fields = train::config_fields();
  for (size_t i = 0; i < fields.size(); ++i) {
    const train::ConfigField& f = fields[i];
    if (f.flag.empty() || !given(f.flag)) continue;
    const nlohmann::json v = parse_flag(f.flag, values_[i], f.get(c));
    f.set(c, v);
    if (f.get(c) != v) throw UsageError("--" + f.flag + ": " + values_[i] + " is out of range");
  }
  if (llm_cot || method == "llm-cot-argmax") c.llm.cot = true;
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
    "dict_hits,dict_size,eval_return_sample,eval_success_sample\n";

std::string csv_row(const train::MetricsRow& r) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "%lld,%.3f,%.1f,%.6f,%.6f,%.6f,%.6g,%.6f,%lld,%lld,%lld,",
                static_cast<long long>(r.env_steps), r.wall_s, r.sps, r.eval_return, r.eval_success,
                r.train_return, r.intrinsic_mean, r.w_i, static_cast<long long>(r.llm_queries),
                static_cast<long long>(r.dict_hits), static_cast<long long>(r.dict_size));
  std::string row = buf;
  if (std::isnan(r.eval_return_sample)) {
    row.append(",\n");  // not evaluated (--eval-sample false): empty fields
  } else {
    std::snprintf(buf, sizeof buf, "%.6f,%.6f\n", r.eval_return_sample, r.eval_success_sample);
    row.append(buf);
  }
  return row;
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
                 "eval_success_sample=%.3f train_return=%.3f w_i=%.3f llm_queries=%lld "
                 "dict_size=%lld\n",
                 label.c_str(), static_cast<long long>(r.env_steps), r.wall_s, r.sps, r.eval_return,
                 r.eval_success, r.eval_success_sample, r.train_return, r.w_i,
                 static_cast<long long>(r.llm_queries), static_cast<long long>(r.dict_size));
  }
};

// `n` envs of the scene: here alone, or this rank's share of them in a DistributedVecEnv.
std::unique_ptr<VecEnv> make_split_env(const std::string& scene, const SceneArgs& args, int n,
                                       Executor& exec, Comm& comm, const char* flag) {
  if (comm.size() == 1) return make_env(scene, args, n, exec);
  if (n < comm.size())
    throw UsageError(std::string(flag) + ": " + std::to_string(n) + " envs cannot be split over " +
                     std::to_string(comm.size()) + " MPI ranks; give at least one per rank");
  const int share = comm.first(comm.rank() + 1, n) - comm.first(comm.rank(), n);
  return std::make_unique<DistributedVecEnv>(make_env(scene, args, share, exec), n, comm);
}

}  // namespace

nlohmann::json run_training(const RunOptions& o) {
  const train::TrainConfig& c = o.config;
  train::validate(c);
  Comm& comm = o.comm ? *o.comm : Comm::self();
  const bool split = comm.size() > 1;
  const bool writer = comm.root();  // rank 0 writes every output; the others none
  if (split && o.resume)
    throw UsageError(
        "--resume: a run split over MPI ranks writes no resume file; resume it "
        "without mpirun only if it was trained without");
  // Everything that can reject the input happens before the first file is written.
  Executor exec(c.threads);
  auto env = make_split_env(o.scene, o.args, c.ppo.num_envs, exec, comm, "--envs");
  auto eval_env = make_split_env(o.scene, o.args, c.eval_envs, exec, comm, "--eval-envs");
  const TaskInfo& task = env->task();
  fs::path dir(o.out);
  const bool uses_llm = train::method_uses_llm(c.intrinsic.method);
  std::string dict_path = c.llm.dictionary;
  if (uses_llm && dict_path.empty()) dict_path = (dir / "dictionary.sqlite").string();
  std::error_code ec;
  if (writer) fs::create_directories(dir, ec);
  if (ec) throw UsageError("--out: cannot create '" + dir.string() + "': " + ec.message());
  std::unique_ptr<llm::RatingService> ratings;
  if (uses_llm)
    ratings = train::make_rating_service(c.llm, task, dict_path, c.llm.cot, c.seed,
                                         split ? &comm : nullptr);
  const fs::path resume_file = dir / "checkpoint" / "resume.bin";
  std::string resume_bytes;
  if (o.resume && !read_whole_file(resume_file, resume_bytes))
    throw UsageError("--resume: '" + resume_file.string() +
                     "' does not exist (the run wrote no resume file: it stopped before its "
                     "first --checkpoint-every updates, or ran with --checkpoint-every 0); "
                     "train it again without --resume");
  if (writer) fs::remove(dir / "summary.json", ec);  // a stale summary must not speak for this run

  nlohmann::json cfg_json{{"scene", o.scene},
                          {"scene_revision", scene_info(o.scene).revision},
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
  if (split) cfg_json["mpi_ranks"] = comm.size();
  if (!o.resume && writer) write_atomic(dir / "config.json", cfg_json.dump(2) + "\n");

  std::ofstream metrics;
  auto open_metrics = [&](const std::vector<train::MetricsRow>& rows) {
    if (!writer) return;
    // The rows so far (none, or a resumed run's), written whole, then appended to row by row.
    std::string text = kMetricsHeader;
    for (const auto& r : rows) text += csv_row(r);
    write_file_durably(dir / "metrics.csv", text);
    metrics.open(dir / "metrics.csv", std::ios::app);
    if (!metrics) throw RuntimeFailure("cannot write " + (dir / "metrics.csv").string());
  };
  if (!o.resume) open_metrics({});

  nlohmann::json summary{{"completed", false}, {"method", c.intrinsic.method}};
  Progress prog{o.progress && writer, ::isatty(2) != 0, o.label};
  try {
    if (!o.policy.empty()) {
      auto t0 = std::chrono::steady_clock::now();
      train::EvalResult e = train::evaluate_llm_argmax(*eval_env, *ratings, c.seed + 1000003, exec);
      double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      train::MetricsRow r;
      r.wall_s = wall;
      r.eval_return = e.mean_return;
      r.eval_success = e.success;
      // The LLM policy is the argmax of its ratings (ties at random): it samples nothing else.
      r.eval_return_sample = e.mean_return;
      r.eval_success_sample = e.success;
      r.llm_queries = ratings->counters().queries;
      r.dict_hits = ratings->counters().hits;
      r.dict_size = ratings->size();
      if (writer) metrics << csv_row(r) << std::flush;
      prog.eval(r);
      summary = {{"completed", true},
                 {"method", o.policy},
                 {"final_eval_return", e.mean_return},
                 {"final_eval_success", e.success},
                 {"final_eval_return_sample", e.mean_return},
                 {"final_eval_success_sample", e.success},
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
      if (split) trainer.split_updates_over(comm);
      train::CheckpointInfo info{task.scene, task.variant, task.action_names, 0,
                                 c.intrinsic.method};
      int evals_seen = 0;
      const std::string no_snapshot = trainer.snapshot_unsupported();
      if (o.resume) {
        if (!no_snapshot.empty()) throw UsageError("--resume: " + no_snapshot);
        ByteReader r(resume_bytes, "--resume: '" + resume_file.string() + "'");
        trainer.load_state(r);
        evals_seen = static_cast<int>(trainer.history().size());
        open_metrics(trainer.history());
        if (o.progress)
          std::fprintf(stderr, "%sresumed at %lld env steps\n", o.label.c_str(),
                       static_cast<long long>(trainer.env_steps()));
      } else if (c.checkpoint_every > 0 && !no_snapshot.empty() && o.progress && writer) {
        std::fprintf(stderr, "%sno resume file: %s\n", o.label.c_str(), no_snapshot.c_str());
      }
      train::PpoTrainer::Hooks hooks;
      if (c.checkpoint_every > 0 && no_snapshot.empty() && writer)
        hooks.on_boundary = [&](int64_t u) {
          if (u % c.checkpoint_every != 0) return;
          ByteWriter w;
          trainer.save_state(w);
          fs::create_directories(resume_file.parent_path());
          write_file_durably(resume_file, w.data());
        };
      hooks.on_update = [&](int64_t d, int64_t t) { prog.update(d, t); };
      hooks.on_eval = [&](const train::MetricsRow& r) {
        if (!writer) return;
        metrics << csv_row(r) << std::flush;
        prog.eval(r);
        if (++evals_seen % std::max(1, c.checkpoint_evals) == 0) {
          info.env_steps = r.env_steps;
          train::save_checkpoint(dir.string(), trainer.model(), info);
        }
      };
      trainer.train(hooks);
      info.env_steps = trainer.env_steps();
      if (writer) train::save_checkpoint(dir.string(), trainer.model(), info);
      if (writer) fs::remove(resume_file, ec);  // finished: nothing left to resume
      const auto& h = trainer.history();
      const auto& t = trainer.times();
      double sum = t.total > 0 ? t.total : 1;
      summary = {{"completed", true},
                 {"method", c.intrinsic.method},
                 {"final_eval_return", h.empty() ? 0.0 : h.back().eval_return},
                 {"final_eval_success", h.empty() ? 0.0 : h.back().eval_success},
                 {"final_eval_return_sample", h.empty() || !c.eval_sample
                                                  ? nlohmann::json()
                                                  : nlohmann::json(h.back().eval_return_sample)},
                 {"final_eval_success_sample", h.empty() || !c.eval_sample
                                                   ? nlohmann::json()
                                                   : nlohmann::json(h.back().eval_success_sample)},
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
    if (writer) write_atomic(dir / "summary.json", summary.dump(2) + "\n");
    throw;
  }
  if (split) {
    const CommStats& st = comm.stats();
    summary["mpi"] = {{"ranks", comm.size()},
                      {"collectives", st.calls},
                      {"bytes_sent_rank0", st.bytes},
                      {"comm_s_rank0", st.seconds}};
    // By what they were for: env (the step outputs, keys, phi(s) texts), grad (the ordered
    // gradient sums, one per minibatch), ratings (the root's new ratings).
    for (const auto& [k, v] : comm.stats_by_kind())
      summary["mpi"]["by_kind"][k] = {
          {"calls", v.calls}, {"bytes_sent_rank0", v.bytes}, {"seconds_rank0", v.seconds}};
  }
  if (writer) write_atomic(dir / "summary.json", summary.dump(2) + "\n");
  return summary;
}

bool run_completed(const std::string& dir) {
  std::ifstream sf(fs::path(dir) / "summary.json");
  if (!sf) return false;
  nlohmann::json s = nlohmann::json::parse(sf, nullptr, false);
  return s.is_object() && s.contains("completed") && s["completed"] == true;
}

RunOptions resume_options(const std::string& dir, int threads) {
  const fs::path cfg = fs::path(dir) / "config.json";
  std::ifstream in(cfg);
  if (!in)
    throw UsageError("--resume: '" + cfg.string() +
                     "' does not exist; give the folder of an "
                     "`ige train` run");
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    throw UsageError("--resume: '" + cfg.string() + "' is not valid JSON");
  RunOptions o;
  try {
    o.scene = j.at("scene").get<std::string>();
    o.args = j.at("scene_args").get<SceneArgs>();
    if (j.value("policy", "ppo") != "ppo")
      throw UsageError("--resume: the run in '" + dir + "' is an untrained LLM policy (" +
                       j.value("policy", "") + "); there is nothing to resume");
    if (j.value("scene_revision", "") != scene_info(o.scene).revision)
      throw UsageError("--resume: the run in '" + dir + "' was trained on revision " +
                       j.value("scene_revision", "?") + " of scene " + o.scene +
                       ", this build has revision " + scene_info(o.scene).revision +
                       "; train it again");
    train::from_json(train::upgrade_run_config(j.at("train")), o.config);
  } catch (const nlohmann::json::exception& e) {
    throw UsageError("--resume: '" + cfg.string() + "' is damaged: " + e.what());
  }
  if (run_completed(dir))
    throw UsageError("--resume: the run in '" + dir + "' has finished (summary.json)");
  if (threads > 0) o.config.threads = threads;
  o.out = dir;
  o.resume = true;
  return o;
}

}  // namespace ige::app
