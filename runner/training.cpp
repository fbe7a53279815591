#include "runner/training.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "engine/distributed_env.hpp"
#include "engine/durable_file.hpp"
#include "engine/error.hpp"
#include "engine/snapshot.hpp"
#include "runner/film.hpp"
#include "runner/record.hpp"
#include "runner/version.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/dictionary.hpp"
#include "trainers/checkpoint.hpp"
#include "trainers/intrinsic.hpp"
#include "trainers/llm_policy.hpp"
#include "trainers/ratings.hpp"

namespace ige::run {
namespace fs = std::filesystem;

namespace {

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

std::string slurp_config(const fs::path& dir) {
  std::string text;
  if (!read_whole_file(dir / "config.json", text))
    throw UsageError("--resume: '" + (dir / "config.json").string() + "' cannot be read");
  return text;
}

// The run's stop at an update boundary (RunCallbacks::stop_requested).
struct Stopped {};

nlohmann::json config_json(const RunSpec& s, const TaskInfo& task, const std::string& dict,
                           int ranks) {
  nlohmann::json j{{"scene", s.scene},
                   {"scene_revision", scene_info(s.scene).revision},
                   {"scene_args", s.args},
                   {"task",
                    {{"scene", task.scene},
                     {"variant", task.variant},
                     {"goal", task.goal},
                     {"action_names", task.action_names},
                     {"max_episode_steps", task.max_episode_steps}}},
                   {"policy", policy_name(s.policy)},
                   {"dictionary", dict},
                   {"train", train::to_json(s.config)},
                   {"ige", provenance()}};
  if (ranks > 1) j["mpi_ranks"] = ranks;
  return j;
}

nlohmann::json llm_counts(const llm::RatingService* r) {
  return {{"llm_queries", r ? r->counters().queries : 0},
          {"llm_failures", r ? r->counters().failures : 0},
          {"llm_misses", r ? r->counters().misses : 0},
          {"dictionary_states", r ? r->size() : 0},
          {"dictionary_entries", r ? r->size() * r->num_actions() : 0}};
}

// A measured number, or null for NaN (not measured).
nlohmann::json nan_null(double v) {
  return std::isnan(v) ? nlohmann::json() : nlohmann::json(v);
}

// The summary of an LLM policy's evaluation.
nlohmann::json summarize_llm(const RunSpec& s, const train::EvalResult& e, double wall,
                             const AssembledRun& a) {
  nlohmann::json j{{"completed", true},
                   {"method", policy_name(s.policy)},
                   {"final_eval_return", e.mean_return},
                   {"final_eval_success", e.success},
                   {"final_eval_return_sample", e.mean_return},
                   {"final_eval_success_sample", e.success},
                   {"final_eval_progress", nan_null(e.progress)},
                   {"env_steps", 0},
                   {"sps_mean", 0},
                   {"wall_s", wall}};
  j.update(llm_counts(a.ratings.get()));
  j["dictionary"] = a.dictionary;
  return j;
}

// The summary of a PPO run from its trainer (finished or stopped at a boundary).
nlohmann::json summarize_ppo(const RunSpec& s, const AssembledRun& a, const fs::path& dir,
                             bool completed) {
  const train::TrainConfig& c = s.config;
  const train::PpoTrainer& trainer = *a.trainer;
  const auto& h = trainer.history();
  const auto& t = trainer.times();
  const double sum = t.total > 0 ? t.total : 1;
  auto sample = [&](double v) {
    return h.empty() || !c.eval_sample ? nlohmann::json() : nlohmann::json(v);
  };
  nlohmann::json j{
      {"completed", completed},
      {"method", c.intrinsic.method},
      {"final_eval_return", h.empty() ? 0.0 : h.back().eval_return},
      {"final_eval_success", h.empty() ? 0.0 : h.back().eval_success},
      {"final_eval_return_sample", sample(h.empty() ? 0 : h.back().eval_return_sample)},
      {"final_eval_success_sample", sample(h.empty() ? 0 : h.back().eval_success_sample)},
      {"final_eval_progress", h.empty() ? nlohmann::json() : nan_null(h.back().eval_progress)},
      {"env_steps", trainer.env_steps()},
      {"sps_mean", t.total > 0 ? static_cast<double>(trainer.env_steps()) / t.total : 0},
      {"wall_s", t.total},
      {"time_share",
       {{"env", t.env / sum},
        {"inference", t.inference / sum},
        {"update", t.update / sum},
        {"llm", t.llm / sum},
        {"intrinsic", t.intrinsic / sum},
        {"eval", t.eval / sum}}}};
  j.update(llm_counts(a.ratings.get()));
  j["dictionary"] = a.ratings ? a.dictionary : "";
  j["checkpoint"] = (dir / "checkpoint" / "policy.json").string();
  return j;
}

void add_mpi_stats(nlohmann::json& summary, Comm& comm) {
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

// A dictionary holds one scene's ratings: another scene's file is refused rather than mixed.
void check_dictionary_scene(const std::string& path, const std::string& scene) {
  if (!fs::exists(path)) return;
  std::vector<std::string> others;
  {
    llm::Dictionary d(path, /*read_only=*/false);  // UsageError when it is not a dictionary
    for (const std::string& s : d.scenes())
      if (s.substr(0, s.find('/')) != scene) others.push_back(s);
  }
  if (others.empty()) return;
  std::string list;
  for (const auto& o : others) list += (list.empty() ? "" : ", ") + o;
  throw UsageError("--dictionary: '" + path + "' holds ratings of " + list + ", not of --scene " +
                   scene + "; give each scene its own --dictionary");
}

}  // namespace

AssembledRun assemble(const RunSpec& s, bool with_eval) {
  const train::TrainConfig& c = s.config;
  train::validate(c);
  Comm& comm = s.comm ? *s.comm : Comm::self();
  AssembledRun a;
  a.exec = std::make_unique<Executor>(c.threads);
  a.env = make_split_env(s.scene, s.args, c.ppo.num_envs, *a.exec, comm, "--envs");
  if (with_eval)
    a.eval_env = make_split_env(s.scene, s.args, c.eval_envs, *a.exec, comm, "--eval-envs");
  const bool uses_llm = train::method_uses_llm(c.intrinsic.method);
  if (uses_llm) {
    if (comm.root() && !s.out.empty()) {  // the default dictionary lives in the run folder
      std::error_code ec;
      fs::create_directories(s.out, ec);
      if (ec) throw UsageError("--out: cannot create '" + s.out + "': " + ec.message());
    }
    a.dictionary = c.llm.dictionary.empty() ? (fs::path(s.out) / "dictionary.sqlite").string()
                                            : c.llm.dictionary;
    if (comm.root()) check_dictionary_scene(a.dictionary, a.env->task().scene);
    a.ratings =
        train::make_rating_service(c.llm, a.env->task(), scene_rules(s.scene, s.args), a.dictionary,
                                   c.llm.cot, c.seed, comm.size() > 1 ? &comm : nullptr);
  }
  if (s.policy == Policy::Ppo) {
    auto modules = train::make_modules(c, static_cast<int>(a.env->obs_dim()),
                                       a.env->action_space().n, a.ratings.get());
    a.trainer = std::make_unique<train::PpoTrainer>(*a.env, a.eval_env.get(), c, *a.exec,
                                                    std::move(modules), a.ratings.get());
    if (comm.size() > 1) a.trainer->split_updates_over(comm);
  }
  return a;
}

std::string resume_command(const std::string& dir, int ranks) {
  return (ranks > 1 ? "mpirun -np " + std::to_string(ranks) + " " : std::string()) +
         "ige train --resume " + dir;
}

nlohmann::json run_training(const RunSpec& s, const RunCallbacks& cb) {
  const train::TrainConfig& c = s.config;
  train::validate(c);
  Comm& comm = s.comm ? *s.comm : Comm::self();
  const bool split = comm.size() > 1;
  const bool writer = comm.root();  // rank 0 writes every output; the others none
  auto say = [&](const std::string& m) {
    if (cb.on_message && writer) cb.on_message(m);
  };
  // Everything that can reject the input happens before the first file is written.
  AssembledRun a = assemble(s);
  const TaskInfo& task = a.env->task();
  RunRecord rec(s.out, writer, &comm);  // a split run: every rank keeps its own state
  std::string resume_bytes;
  if (s.resume && s.extend && !rec.read_resume(resume_bytes, true))
    throw UsageError("--resume: '" + rec.final_file().string() +
                     "' does not exist (a run finished by an older ige, or one whose env has no "
                     "snapshot); it cannot be extended");
  if (s.resume && !s.extend && !rec.read_resume(resume_bytes))
    throw UsageError("--resume: '" + rec.resume_file().string() +
                     "' does not exist (the run wrote no resume file: it stopped before its "
                     "first --checkpoint-every updates, or ran with --checkpoint-every 0); "
                     "train it again without --resume");
  rec.open();
  if (!s.resume) rec.write_config(config_json(s, task, a.dictionary, comm.size()));
  if (s.resume && writer) {
    // A new budget (--resume --env-steps) is the run's config from now on; what it had before
    // is recorded.
    nlohmann::json cfg = nlohmann::json::parse(slurp_config(rec.dir()), nullptr, false);
    const int64_t before =
        cfg.is_object() && cfg.contains("train") ? cfg["train"].value("env_steps", int64_t{0}) : 0;
    if (cfg.is_object() && before != c.env_steps) {
      nlohmann::json t = train::to_json(c);
      t["threads"] = cfg["train"].value("threads", c.threads);  // the thread count as started
      cfg["train"] = t;
      cfg["budgets_before"].push_back(before);
      rec.write_config(cfg);
    }
  }

  nlohmann::json summary{{"completed", false}, {"method", c.intrinsic.method}};
  try {
    if (s.policy != Policy::Ppo) {
      rec.start_metrics({});
      const auto t0 = std::chrono::steady_clock::now();
      train::EvalResult e =
          train::evaluate_llm_argmax(*a.eval_env, *a.ratings, c.seed + 1000003, *a.exec);
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      train::MetricsRow r;
      r.wall_s = wall;
      r.eval_return = e.mean_return;
      r.eval_success = e.success;
      // The LLM policy is the argmax of its ratings (ties at random): it samples nothing else.
      r.eval_return_sample = e.mean_return;
      r.eval_success_sample = e.success;
      r.eval_progress = r.eval_progress_sample = e.progress;
      r.llm_queries = a.ratings->counters().queries;
      r.dict_hits = a.ratings->counters().hits;
      r.dict_size = a.ratings->size();
      rec.add_metrics(r);
      if (cb.on_eval && writer) cb.on_eval(r);
      summary = summarize_llm(s, e, wall, a);
    } else {
      train::PpoTrainer& trainer = *a.trainer;
      train::CheckpointInfo info{task.scene, task.variant, task.action_names, 0,
                                 c.intrinsic.method};
      int evals_seen = 0;
      const std::string no_snapshot = trainer.snapshot_unsupported();
      if (s.resume) {
        if (!no_snapshot.empty()) throw UsageError("--resume: " + no_snapshot);
        ByteReader r(resume_bytes, "--resume: '" + rec.resume_file().string() + "'");
        trainer.load_state(r);
        evals_seen = static_cast<int>(trainer.history().size());
        rec.start_metrics(trainer.history());
        rec.start_updates(true, trainer.env_steps());
        say("resumed at " + std::to_string(trainer.env_steps()) + " env steps");
      } else {
        rec.start_metrics({});
        rec.start_updates(false, 0);
        if (c.checkpoint_every > 0 && !no_snapshot.empty()) say("no resume file: " + no_snapshot);
      }
      auto save_resume = [&] {
        ByteWriter w;
        trainer.save_state(w);
        rec.save_resume(w.data());
      };
      train::PpoTrainer::Hooks hooks;
      hooks.on_boundary = [&](int64_t u) {
        if (cb.stop_requested && cb.stop_requested()) {
          if (no_snapshot.empty()) save_resume();
          throw Stopped{};
        }
        if (c.checkpoint_every > 0 && no_snapshot.empty() && u % c.checkpoint_every == 0)
          save_resume();
      };
      hooks.on_update = [&](int64_t d, int64_t t) {
        if (cb.on_progress && writer) cb.on_progress(d, t);
      };
      hooks.on_update_stats = [&](const train::UpdateStats& u) {
        if (!writer) return;
        rec.add_update(u);
        if (cb.on_update) cb.on_update(u);
      };
      hooks.on_eval = [&](const train::MetricsRow& r) {
        if (!writer) return;
        rec.add_metrics(r);
        if (cb.on_eval) cb.on_eval(r);
        ++evals_seen;
        const bool film = s.video_every > 0 && evals_seen % s.video_every == 0;
        if (evals_seen % std::max(1, c.checkpoint_evals) == 0 || film) {
          info.env_steps = r.env_steps;
          rec.save_checkpoint(trainer.model(), info);
        }
        if (film) {
          // The checkpoint just saved, on an env of its own (the run's envs are not touched).
          const fs::path dir = rec.dir() / "videos";
          fs::create_directories(dir);
          char name[64];
          std::snprintf(name, sizeof name, "eval_%012lld.mp4", static_cast<long long>(r.env_steps));
          film_checkpoint(rec.dir().string(), s.scene, s.args, (dir / name).string(), c.seed);
          if (cb.on_message) cb.on_message("video of the greedy policy: " + (dir / name).string());
        }
      };
      try {
        trainer.train(hooks);
      } catch (const Stopped&) {
        info.env_steps = trainer.env_steps();
        rec.save_checkpoint(trainer.model(), info);
        summary = summarize_ppo(s, a, rec.dir(), false);
        summary["interrupted"] = true;
        if (no_snapshot.empty()) {
          summary["resume"] = resume_command(s.out, comm.size());
        } else {
          summary["resume"] = nullptr;
          summary["resume_unsupported"] = no_snapshot;
        }
        if (split) add_mpi_stats(summary, comm);
        summary["ige"] = provenance();
        rec.write_summary(summary);
        return summary;
      }
      info.env_steps = trainer.env_steps();
      rec.save_checkpoint(trainer.model(), info);
      if (no_snapshot.empty()) {  // finished: its last state kept to extend it
        ByteWriter w;
        trainer.save_state(w);
        rec.save_final(w.data());
      } else {
        rec.remove_resume();
      }
      summary = summarize_ppo(s, a, rec.dir(), true);
    }
  } catch (const std::exception& e) {
    summary["completed"] = false;
    summary["error"] = e.what();
    summary["ige"] = provenance();
    rec.write_summary(summary);
    throw;
  }
  if (split) add_mpi_stats(summary, comm);
  summary["ige"] = provenance();
  rec.write_summary(summary);
  return summary;
}

RunSpec resume_spec(const std::string& dir, int threads, int64_t env_steps) {
  const fs::path cfg = fs::path(dir) / "config.json";
  std::ifstream in(cfg);
  if (!in)
    throw UsageError("--resume: '" + cfg.string() +
                     "' does not exist; give the folder of an `ige train` run");
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    throw UsageError("--resume: '" + cfg.string() + "' is not valid JSON");
  RunSpec o;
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
  if (run_completed(dir)) {
    const int64_t done = read_summary(dir).value("env_steps", int64_t{0});
    if (env_steps <= 0)
      throw UsageError("--resume: the run in '" + dir + "' has finished (summary.json, " +
                       std::to_string(done) +
                       " env steps); give --env-steps above that to extend it");
    if (env_steps <= done)
      throw UsageError("--env-steps: the run in '" + dir + "' has done " + std::to_string(done) +
                       " env steps; give more to extend it");
    o.extend = true;
  }
  if (env_steps > 0) {
    o.config.env_steps = env_steps;
    train::validate(o.config);
  }
  if (threads > 0) o.config.threads = threads;
  o.out = dir;
  o.resume = true;
  return o;
}

}  // namespace ige::run
