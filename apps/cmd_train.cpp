// `ige train`: one batched PPO run (or an untrained LLM policy) through the run library
// (runner/training.hpp), with DIR/config.json, DIR/metrics.csv, DIR/updates.csv,
// DIR/checkpoint/policy.json (+ policy.npz) and DIR/summary.json.
#include <cstdio>

#include "apps/interrupt.hpp"
#include "apps/train_flags.hpp"
#include "engine/comm.hpp"
#include "engine/error.hpp"
#include "runner/progress.hpp"
#include "runner/record.hpp"
#include "runner/training.hpp"

namespace ige::app {
namespace {

void report(const run::RunSpec& spec, const nlohmann::json& s) {
  if (!Comm::world().root()) return;  // rank 0 reports
  if (s.value("llm_misses", int64_t{0}) > 0)
    std::fprintf(stderr,
                 "train: %lld look-ups found no rating in the dictionary (rated 0, not "
                 "invented); see llm_misses in summary.json\n",
                 static_cast<long long>(s["llm_misses"].get<int64_t>()));
  std::printf("%s\n", s.dump().c_str());
  if (s.value("interrupted", false) && s["resume"].is_string())
    std::fprintf(stderr, "train: stopped at %lld env steps; resume with: %s%s train --resume %s\n",
                 static_cast<long long>(s.value("env_steps", int64_t{0})),
                 Comm::world().size() > 1
                     ? ("mpirun -np " + std::to_string(Comm::world().size()) + " ").c_str()
                     : "",
                 program_name().c_str(), spec.out.c_str());
  else if (s.value("interrupted", false))
    std::fprintf(stderr, "train: stopped at %lld env steps; this run cannot be resumed (%s)\n",
                 static_cast<long long>(s.value("env_steps", int64_t{0})),
                 s.value("resume_unsupported", std::string("?")).c_str());
  else
    std::fprintf(stderr, "train: results in %s (summary.json, metrics.csv, config.json%s)\n",
                 spec.out.c_str(), s.contains("checkpoint") ? ", updates.csv, checkpoint/" : "");
}

CommandRegistrar reg("train", [](CLI::App& app) {
  auto f = std::make_shared<TrainFlags>();
  auto* cmd = app.add_subcommand(
      "train",
      "Train PPO with an intrinsic reward (rl, count, icm, rnd, ige, ige+count, ige+icm, ige+rnd) "
      "or evaluate the LLM as the policy (llm-argmax, llm-cot-argmax). Writes DIR/config.json, "
      "DIR/metrics.csv (per evaluation), DIR/updates.csv (per PPO update: losses, entropy, KL, "
      "clip fraction, explained variance), DIR/checkpoint/policy.json and policy.npz, "
      "DIR/summary.json. --llm rules is an offline task-knowledge rater, not a language model.");
  f->add_to(cmd);
  auto force = std::make_shared<bool>(false);
  cmd->add_flag("--force", *force,
                "train into an --out that holds another run, deleting it (without: refused)");
  auto video_every = std::make_shared<int>(0);
  cmd->add_option("--video-every", *video_every,
                  "film one greedy episode of the policy every K evaluations into "
                  "DIR/videos/eval_STEPS.mp4 (320x240, with the HUD; own envs, no result changes; "
                  "0: none)")
      ->capture_default_str();
  auto resume = std::make_shared<std::string>();
  cmd->add_option("--resume", *resume,
                  "go on with the run in DIR from its last resume file (DIR/checkpoint/"
                  "resume.bin, see --checkpoint-every) with the config it was started with; "
                  "the finished run's metrics.csv and weights equal an unbroken run's. With "
                  "--env-steps N: a new budget; a finished run is extended from its final state "
                  "(the LR annealing and w_i follow the new budget from there on, so both step "
                  "back up; the updates before stay as trained). A run split over R MPI ranks "
                  "keeps one state file per rank and resumes under mpirun -np R");
  cmd->callback([f, resume, force, cmd, video_every] {
    if (*video_every < 0)
      throw UsageError("--video-every must be 0 (none) or more, got " +
                       std::to_string(*video_every));
    run::RunSpec spec;
    if (!resume->empty()) {
      // The run's own config.json decides; only what changes no result may be given beside it.
      for (const CLI::Option* opt : cmd->get_options())
        if (opt->count() > 0 && opt->get_name() != "--resume" && opt->get_name() != "--threads" &&
            opt->get_name() != "--quiet" && opt->get_name() != "--env-steps")
          throw UsageError("--resume takes the run's config from DIR/config.json; " +
                           opt->get_name() +
                           " cannot be given with it (only --env-steps, --threads, --quiet)");
      // --threads parsed and range-checked as every flag is (the rest of resolving is unused).
      const bool steps = f->given("env-steps");
      const train::TrainConfig given =
          (f->given("threads") || steps) ? f->resolve() : train::TrainConfig{};
      spec = run::resume_spec(*resume, f->given("threads") ? given.threads : 0,
                              steps ? given.env_steps : 0);
    } else {
      spec = run::resolve(f->request());
      // The default folder is new for every run; an explicit one must not hold another run.
      spec.out =
          f->out.empty() ? run::unique_run_folder(run::default_out(spec, f->method)) : f->out;
      if (Comm::world().root()) run::claim_run_folder(spec.out, *force);
    }
    spec.video_every = *video_every;
    spec.comm = &Comm::world();  // under mpirun: split over its ranks
    run::TerminalProgress progress(!f->quiet && Comm::world().root(), "");
    run::RunCallbacks cb = progress.callbacks();
    // Ctrl-C / SIGTERM: the run stops at its next update boundary, resumable. Under mpirun the
    // launcher ends every rank, which no single rank's flag could stop in step.
    std::unique_ptr<InterruptGuard> guard;
    if (Comm::world().size() == 1) {
      guard = std::make_unique<InterruptGuard>();
      cb.stop_requested = [] { return InterruptGuard::requested(); };
    }
    const nlohmann::json s = run::run_training(spec, cb);
    progress.close();
    report(spec, s);
    if (s.value("interrupted", false)) throw ExitWith(InterruptGuard::exit_code());
  });
});

}  // namespace
}  // namespace ige::app
