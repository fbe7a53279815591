#include "bench/train_bench.hpp"

#include <unistd.h>

#include <chrono>
#include <filesystem>

#include "engine/rng.hpp"
#include "runner/training.hpp"

namespace ige::bench {

TrainBenchResult bench_train(const std::string& scene, const SceneArgs& args,
                             const train::TrainConfig& c) {
  namespace fs = std::filesystem;
  TrainBenchResult r;
  // The run as every face assembles it (runner/training.hpp), without eval envs or a run folder;
  // the dictionary in a temporary file, removed after.
  fs::path dict =
      fs::temp_directory_path() / ("ige-bench-train-" + std::to_string(::getpid()) + ".sqlite");
  run::RunSpec spec;
  spec.scene = scene;
  spec.args = args;
  spec.config = c;
  spec.config.evals = 1;
  if (spec.config.llm.dictionary.empty()) spec.config.llm.dictionary = dict.string();
  run::AssembledRun a = run::assemble(spec, /*with_eval=*/false);
  VecEnv* env = a.env.get();
  train::PpoTrainer& trainer = *a.trainer;
  std::unique_ptr<llm::RatingService>& ratings = a.ratings;
  trainer.train({});
  const auto& t = trainer.times();
  r.env_steps = trainer.env_steps();
  r.wall_s = t.total;
  r.env_steps_per_s = static_cast<double>(r.env_steps) / t.total;
  r.share_env = t.env / t.total;
  r.share_inference = t.inference / t.total;
  r.share_update = t.update / t.total;
  r.share_llm = t.llm / t.total;
  r.share_intrinsic = t.intrinsic / t.total;
  r.share_other = std::max(0.0, 1.0 - r.share_env - r.share_inference - r.share_update -
                                    r.share_llm - r.share_intrinsic);
  if (ratings) {
    r.llm_queries = ratings->counters().queries;
    r.dict_size = ratings->size();
  }
  ratings.reset();
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(dict.string() + suffix, ec);

  // The baseline: the same env, random actions drawn up front, for as many env steps.
  const int n = c.ppo.num_envs;
  std::vector<int32_t> pool(static_cast<size_t>(n) * 61);
  Pcg32 rng = Pcg32::from(c.seed, 7);
  for (auto& act : pool)
    act = static_cast<int32_t>(rng.below(static_cast<uint32_t>(env->action_space().n)));
  const long long steps = r.env_steps / n;
  env->reset(c.seed);
  auto t0 = std::chrono::steady_clock::now();
  for (long long s = 0; s < steps; ++s)
    env->step(std::span<const int32_t>(pool).subspan(static_cast<size_t>(s % 61) * n,
                                                     static_cast<size_t>(n)));
  double env_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.env_only_steps_per_s = static_cast<double>(steps * n) / env_s;
  r.ratio = r.env_steps_per_s / r.env_only_steps_per_s;
  return r;
}

}  // namespace ige::bench
