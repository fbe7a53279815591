// `ige experiment`: the experiment grid's flags (runner/experiment.hpp does the work).
#include <cstdio>

#include "apps/interrupt.hpp"
#include "apps/train_flags.hpp"
#include "engine/comm.hpp"
#include "runner/experiment.hpp"

namespace ige::app {
namespace {

CommandRegistrar reg("experiment", [](CLI::App& app) {
  auto f = std::make_shared<TrainFlags>();
  auto o = std::make_shared<run::ExperimentSpec>();
  auto* cmd = app.add_subcommand(
      "experiment",
      "A grid of `ige train` runs and the paper's figures: DIR/returns.png (normalised eval "
      "return vs env steps, mean and std over seeds, one panel per DeepSea size or the ROMAN "
      "case) from DIR/curves.csv, DIR/lambda_sensitivity.png from DIR/final.csv when several "
      "--lambdas are given, DIR/summary.csv and .md (per cell: solved seeds, mean and std of "
      "the final return and success, median env steps to solve, solved = eval success >= 0.9 "
      "from an evaluation to the end; the rater, error model and rate; the 95 % bootstrap "
      "interval over seeds and the IQM of the final success; the final progress), "
      "DIR/summary.json (the cells, and Fisher's exact test of each method's solved seeds "
      "against rl's). Runs already finished with the same config are kept (resume)");
  f->add_to(cmd, true,
            "the grid's folder (default runs/experiment); a rerun keeps its finished runs and "
            "resumes a stopped one");
  cmd->add_option("--methods", o->methods, "comma-separated methods")->capture_default_str();
  cmd->add_option("--sizes", o->sizes, "comma-separated DeepSea sizes")->capture_default_str();
  cmd->add_option("--seeds", o->seeds,
                  "seeds per cell: paper (the paper's counts: DeepSea 5 up to size 64, 3 above; "
                  "ROMAN 5), N (seeds 1..N everywhere), or one count per --sizes entry (5,5,3,3)")
      ->capture_default_str();
  cmd->add_option("--size-steps", o->size_steps,
                  "env steps of each run, one count per --sizes entry (e.g. "
                  "2000000,10000000,30000000,30000000; instead of --env-steps)");
  cmd->add_option("--lambdas", o->lambdas, "comma-separated lambdas (default: --lambda)");
  cmd->add_option("--plot-script", o->plot_script, "the plotting script (default: found)");
  cmd->add_option("--python", o->python, "the Python with matplotlib")->capture_default_str();
  cmd->callback([f, o] {
    o->base = f->request();
    o->base.method.reset();  // the grid sets each run's
    o->sizes_given = f->given("sizes");
    o->env_steps_given = f->given("env-steps");
    if (!f->out.empty()) o->out = f->out;
    o->quiet = f->quiet;
    std::unique_ptr<InterruptGuard> guard;  // under mpirun the launcher ends the ranks
    if (Comm::world().size() == 1) {
      guard = std::make_unique<InterruptGuard>();
      o->stop_requested = [] { return InterruptGuard::requested(); };
    }
    const nlohmann::json r = run::run_experiment(*o);
    if (r.is_null()) return;  // not rank 0
    if (r.value("interrupted", false)) {
      std::fprintf(stderr,
                   "experiment: stopped in run %lld of %lld (%s, resumable); run the same command "
                   "again to go on: finished runs are kept, the stopped one resumes\n",
                   r["done"].get<long long>() + 1, r["runs"].get<long long>(),
                   r["stopped_run"].get<std::string>().c_str());
      print_json_line(r.dump());
      throw ExitWith(InterruptGuard::exit_code());
    }
    std::fprintf(stderr, "experiment: %lld runs (%lld kept from before); figures and CSVs in %s\n",
                 r["runs"].get<long long>(), r["kept"].get<long long>(),
                 r["out"].get<std::string>().c_str());
    print_json_line(r.dump());
  });
});

}  // namespace
}  // namespace ige::app
