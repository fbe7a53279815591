// `ige bench train`: one JSON row of whole-training env-steps/s and its time shares.
#include <algorithm>
#include <nlohmann/json.hpp>
#include <thread>

#include "apps/train_flags.hpp"
#include "bench/train_bench.hpp"
#include "engine/error.hpp"

namespace ige::app {
namespace {

BenchRegistrar reg("train", [](CLI::App& bench) {
  auto f = std::make_shared<TrainFlags>();
  auto* cmd = bench.add_subcommand(
      "train",
      "Whole-training env-steps/s of batched PPO (env + inference + update + LLM look-up) and "
      "the share of time in each; the env alone with random actions as the baseline");
  f->add_to(cmd, false);
  auto json = std::make_shared<bool>(false);
  auto repeats = std::make_shared<int>(1);
  cmd->add_option("--repeats", *repeats, "timed runs, the fastest kept (the machine is shared)")
      ->capture_default_str();
  cmd->add_flag("--json", *json, "one JSON row (the output is always one JSON row)");
  auto dense = std::make_shared<bool>(false);
  cmd->add_flag("--against-dense", *dense,
                "also train with ppo.one_hot_rows false (a one-hot env's N x N floats), in the "
                "same process, after the timed runs: dense_steps_per_s and compact_over_dense");
  cmd->callback([f, json, repeats, dense] {
    train::TrainConfig c = f->resolve();
    if (!f->given("env-steps")) c.env_steps = 2000000;
    if (!f->given("evals")) c.evals = 1;
    if (*repeats < 1) throw UsageError("--repeats: must be >= 1");
    auto r = bench::bench_train(f->scene.scene(), f->scene.args(), c);
    for (int i = 1; i < *repeats; ++i) {
      auto again = bench::bench_train(f->scene.scene(), f->scene.args(), c);
      if (again.env_steps_per_s > r.env_steps_per_s) r = again;
    }
    double dense_sps = 0;
    if (*dense) {
      train::TrainConfig d = c;
      d.ppo.one_hot_rows = false;
      for (int i = 0; i < *repeats; ++i)
        dense_sps = std::max(
            dense_sps, bench::bench_train(f->scene.scene(), f->scene.args(), d).env_steps_per_s);
    }
    SceneArgs a = f->scene.args();
    nlohmann::json j{{"bench", "train"},
                     {"scene", f->scene.scene()},
                     {"scene_args", a},
                     {"method", c.intrinsic.method},
                     {"llm", train::method_uses_llm(c.intrinsic.method) ? c.llm.backend : ""},
                     {"envs", c.ppo.num_envs},
                     {"repeats", *repeats},
                     {"threads", c.threads},
                     {"rollout_steps", c.ppo.rollout_steps},
                     {"epochs", c.ppo.epochs},
                     {"minibatches", c.ppo.minibatches},
                     {"hidden", c.ppo.hidden},
                     {"one_hot_rows", c.ppo.one_hot_rows},
                     {"env_steps", r.env_steps},
                     {"wall_s", r.wall_s},
                     {"env_steps_per_s", r.env_steps_per_s},
                     {"env_only_steps_per_s", r.env_only_steps_per_s},
                     {"ratio", r.ratio},
                     {"share",
                      {{"env", r.share_env},
                       {"inference", r.share_inference},
                       {"update", r.share_update},
                       {"llm", r.share_llm},
                       {"intrinsic", r.share_intrinsic},
                       {"other", r.share_other}}},
                     {"llm_queries", r.llm_queries},
                     {"dict_size", r.dict_size},
                     {"hardware_threads", std::thread::hardware_concurrency()}};
    if (*dense) {
      j["dense_steps_per_s"] = dense_sps;
      j["compact_over_dense"] = r.env_steps_per_s / dense_sps;
    }
    print_json_line(j.dump());
  });
});

}  // namespace
}  // namespace ige::app
