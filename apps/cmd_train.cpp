// `ige train`: one batched PPO run (or an untrained LLM policy) with DIR/config.json,
// DIR/metrics.csv, DIR/checkpoint/policy.json and DIR/summary.json.
#include <cstdio>

#include "apps/cmd_train_run.hpp"
#include "engine/comm.hpp"
#include "engine/error.hpp"

namespace ige::app {
namespace {

CommandRegistrar reg("train", [](CLI::App& app) {
  auto f = std::make_shared<TrainFlags>();
  auto* cmd = app.add_subcommand(
      "train",
      "Train PPO with an intrinsic reward (rl, count, icm, rnd, ige, ige+count, ige+icm, ige+rnd) "
      "or evaluate the LLM as the policy (llm-argmax, llm-cot-argmax). Writes DIR/config.json, "
      "DIR/metrics.csv, DIR/checkpoint/policy.json, DIR/summary.json. --llm rules is an offline "
      "task-knowledge rater, not a language model.");
  f->add_to(cmd);
  auto resume = std::make_shared<std::string>();
  cmd->add_option("--resume", *resume,
                  "go on with the run in DIR from its last resume file (DIR/checkpoint/"
                  "resume.bin, see --checkpoint-every) with the config it was started with; "
                  "the finished run's metrics.csv and weights equal an unbroken run's");
  cmd->callback([f, resume, cmd] {
    RunOptions o;
    if (!resume->empty()) {
      if (Comm::world().size() > 1)
        throw UsageError(
            "--resume: a run split over MPI ranks writes no resume file; run "
            "--resume without mpirun, for a run trained without it");
      // The run's own config.json decides; only what changes no result may be given beside it.
      for (const CLI::Option* opt : cmd->get_options())
        if (opt->count() > 0 && opt->get_name() != "--resume" && opt->get_name() != "--threads" &&
            opt->get_name() != "--quiet")
          throw UsageError("--resume takes the run's config from DIR/config.json; " +
                           opt->get_name() + " cannot be given with it (only --threads, --quiet)");
      // --threads parsed and range-checked as every flag is (the rest of resolve() is unused).
      o = resume_options(*resume, f->given("threads") ? f->resolve().threads : 0);
      o.progress = !f->quiet;
      o.comm = &Comm::world();  // refused when split: such a run has no resume file
      nlohmann::json s = run_training(o);
      std::printf("%s\n", s.dump().c_str());
      std::fprintf(stderr, "train: results in %s\n", o.out.c_str());
      return;
    }
    o.scene = f->scene.scene();
    o.args = f->scene.args();
    o.config = f->resolve();
    o.policy = (f->method == "llm-argmax" || f->method == "llm-cot-argmax") ? f->method : "";
    o.out = f->out.empty()
                ? "runs/" + o.scene + "-" + f->method + "-seed" + std::to_string(o.config.seed)
                : f->out;
    o.progress = !f->quiet;
    o.comm = &Comm::world();  // under mpirun: split over its ranks
    nlohmann::json s = run_training(o);
    if (!Comm::world().root()) return;  // rank 0 reports
    if (s.value("llm_misses", int64_t{0}) > 0)
      std::fprintf(stderr,
                   "train: %lld look-ups found no rating in the dictionary (rated 0, not "
                   "invented); see llm_misses in summary.json\n",
                   static_cast<long long>(s["llm_misses"].get<int64_t>()));
    std::printf("%s\n", s.dump().c_str());
    std::fprintf(stderr, "train: results in %s (summary.json, metrics.csv, config.json%s)\n",
                 o.out.c_str(), s.contains("checkpoint") ? ", checkpoint/" : "");
  });
});

}  // namespace
}  // namespace ige::app
