// `ige robustness`: the robustness grid's flags (runner/robustness.hpp does the work).
#include "apps/command.hpp"
#include "apps/interrupt.hpp"
#include "engine/comm.hpp"
#include "runner/robustness.hpp"

namespace ige::app {
namespace {

struct RobustnessFlags {
  SceneFlags scene;  // without --scene, --case and --noise-cm, which the grid sets
  run::RobustnessSpec spec;
};

CommandRegistrar reg("robustness", [](CLI::App& app) {
  auto o = std::make_shared<RobustnessFlags>();
  auto* cmd = app.add_subcommand(
      "robustness",
      "ROMAN: every model over task cases x gating-observation noise. Writes DIR/robustness.csv "
      "(run, method, seed, case, noise, episodes, successes, success_rate, ci_low, ci_high: the "
      "rate's 95 % Wilson interval, mean_decisions, progress, rater) and "
      "DIR/robustness.png (one heatmap per model). Resumable: finished cells are kept in "
      "DIR/robustness.cells.jsonl and a rerun computes only the missing ones.");
  cmd->add_option("--runs", o->spec.runs,
                  "`ige train --scene roman --out DIR` run folders; `oracle` and `random` name "
                  "those fixed policies")
      ->expected(1, -1);
  cmd->add_option("--cases", o->spec.cases, "task cases, e.g. 1-7 or 2,4,7")->capture_default_str();
  cmd->add_option("--noise-cm", o->spec.noise,
                  "gating-observation noise levels in cm (std on the observation's object "
                  "positions), 0 to 2")
      ->capture_default_str();
  cmd->add_option("--episodes", o->spec.episodes, "episodes per cell")->capture_default_str();
  cmd->add_option("--envs", o->spec.envs,
                  "env instances per cell (default: one per episode, up to 64)");
  cmd->add_option("--threads", o->spec.threads, "threads")->capture_default_str();
  cmd->add_option("--seed", o->spec.seed, "evaluation seed")->capture_default_str();
  cmd->add_flag("--greedy", o->spec.greedy, "trained runs: argmax actions instead of sampling");
  cmd->add_option("--out", o->spec.out, "output folder")->capture_default_str();
  cmd->add_option("--plot-script", o->spec.plot_script, "the plotting script (default: found)");
  cmd->add_option("--python", o->spec.python, "the Python with matplotlib")->capture_default_str();
  cmd->add_flag("--quiet", o->spec.quiet, "no progress output");
  // The runs' own scene flags apply; these override them for every model.
  o->scene.add_to(cmd, run::kRobustnessScene, {"scene", "case", "noise-cm"});
  cmd->callback([o] {
    o->spec.scene_args = o->scene.args();
    std::unique_ptr<InterruptGuard> guard;  // under mpirun the launcher ends the ranks
    if (Comm::world().size() == 1) {
      guard = std::make_unique<InterruptGuard>();
      o->spec.stop_requested = [] { return InterruptGuard::requested(); };
    }
    const nlohmann::json r = run::run_robustness(o->spec);
    if (r.is_null()) return;
    print_json_line(r.dump());
    if (r.value("interrupted", false)) {
      std::fprintf(stderr,
                   "robustness: stopped with %lld cells left; every finished cell is in the "
                   "journal: run the same command again to compute the rest\n",
                   r["left"].get<long long>());
      throw ExitWith(InterruptGuard::exit_code());
    }
  });
});

}  // namespace
}  // namespace ige::app
