#include "bench/deepsea_bench.hpp"

#include <algorithm>
#include <chrono>
#include <vector>

#include "engine/executor.hpp"
#include "engine/rng.hpp"

namespace ige::bench {
namespace {

using Clock = std::chrono::steady_clock;

// The raw twin of DeepSeaEnv (deterministic variants): structure-of-arrays, one fused loop per
// env range, no ECS, no schedule. The tightest code for the same work.
struct RawDeepSea {
  int n, envs;
  bool paper;
  float move_cost;
  std::vector<int32_t> row, col, hot;
  std::vector<uint8_t> right_action, bad, term;
  std::vector<float> obs, final_obs, reward;

  RawDeepSea(const deepsea::Config& c, int e)
      : n(c.size),
        envs(e),
        paper(c.variant == deepsea::Variant::kPaper),
        move_cost(static_cast<float>(c.unscaled_move_cost / c.size)) {
    size_t u = static_cast<size_t>(e);
    size_t od = paper ? 4 : static_cast<size_t>(n) * static_cast<size_t>(n);
    row.assign(u, 0), col.assign(u, 0), hot.assign(u, 0), bad.assign(u, 0), term.assign(u, 0);
    obs.assign(u * od, 0.0f), final_obs.assign(u * od, 0.0f), reward.assign(u, 0.0f);
    right_action.assign(static_cast<size_t>(n) * static_cast<size_t>(n), 1);
    if (!paper && c.randomize_actions)
      right_action = deepsea::bsuite_action_mapping(n, c.mapping_seed);
    for (int i = 0; i < e; ++i) reset_one(i);
  }
  size_t od() const { return paper ? 4 : static_cast<size_t>(n) * static_cast<size_t>(n); }
  void reset_one(int i) {
    row[i] = 0, col[i] = 0, bad[i] = 0;
    float* o = &obs[od() * static_cast<size_t>(i)];
    if (paper) {
      o[0] = 0, o[1] = 0, o[2] = n > 1 ? 1.0f : 0.0f, o[3] = n > 1 ? 1.0f : 0.0f;
    } else {
      if (hot[i] >= 0) o[hot[i]] = 0.0f;
      hot[i] = 0;
      o[0] = 1.0f;
    }
  }
  void step(const int32_t* act, int b, int e) {
    const float inv = n > 1 ? 1.0f / static_cast<float>(n - 1) : 0.0f;
    const size_t d = od();
    for (int i = b; i < e; ++i) {
      float* o = &obs[d * static_cast<size_t>(i)];
      bool done;
      if (paper) {
        row[i] = std::min(row[i] + 1, n - 1);
        col[i] = std::min(col[i] + act[i], n - 1);
        done = row[i] == n - 1;
        reward[i] = done ? (col[i] == n - 1 ? 1.0f : -1.0f) : 0.0f;
        o[0] = static_cast<float>(col[i]) * inv;
        o[1] = static_cast<float>(row[i]) * inv;
      } else {
        bool right = act[i] == right_action[static_cast<size_t>(row[i] * n + col[i])];
        float r = (col[i] == n - 1 && right) ? 1.0f : 0.0f;
        if (right) {
          col[i] = std::min(col[i] + 1, n - 1);
          r -= move_cost;
        } else {
          if (row[i] == col[i]) bad[i] = 1;
          col[i] = std::max(col[i] - 1, 0);
        }
        row[i] += 1;
        reward[i] = r;
        done = row[i] == n;
        if (hot[i] >= 0) o[hot[i]] = 0.0f;
        hot[i] = done ? -1 : row[i] * n + col[i];
        if (hot[i] >= 0) o[hot[i]] = 1.0f;
      }
      term[i] = static_cast<uint8_t>(done);
      if (done) {
        std::copy(o, o + d, &final_obs[d * static_cast<size_t>(i)]);
        reset_one(i);
      }
    }
  }
};

// Pre-drawn action batches, cycled, so neither side pays for drawing actions.
std::vector<int32_t> action_pool(int envs, int batches) {
  std::vector<int32_t> a(static_cast<size_t>(envs) * static_cast<size_t>(batches));
  Pcg32 rng = Pcg32::from(12345, 0);
  for (auto& x : a) x = static_cast<int32_t>(rng.next_u32() & 1u);
  return a;
}

}  // namespace

DeepSeaBenchResult bench_deepsea(const deepsea::Config& cfg, int envs, int threads, int steps,
                                 int repeats) {
  DeepSeaBenchResult r;
  r.envs = envs, r.threads = threads;
  r.steps = steps > 0 ? steps : std::max(200, static_cast<int>(5e7 / envs));
  constexpr int kBatches = 61;  // prime, so the pool does not line up with episode lengths
  auto pool = action_pool(envs, kBatches);
  auto batch = [&](int s) {
    return std::span<const int32_t>(pool).subspan(
        static_cast<size_t>(s % kBatches) * static_cast<size_t>(envs), static_cast<size_t>(envs));
  };
  Executor exec(threads);
  deepsea::DeepSeaEnv env(cfg, envs, exec);
  RawDeepSea raw(cfg, envs);
  const int grain = cfg.grain;  // the same chunking as the engine
  double best_env = 1e300, best_raw = 1e300;
  for (int rep = 0; rep < repeats; ++rep) {
    env.reset(0);
    auto t0 = Clock::now();
    for (int s = 0; s < r.steps; ++s) env.step(batch(s));
    auto t1 = Clock::now();
    best_env = std::min(best_env, std::chrono::duration<double>(t1 - t0).count());

    raw = RawDeepSea(cfg, envs);
    t0 = Clock::now();
    for (int s = 0; s < r.steps; ++s) {
      const int32_t* a = batch(s).data();
      exec.parallel_for(envs, grain, [&](int b, int e) { raw.step(a, b, e); });
    }
    t1 = Clock::now();
    best_raw = std::min(best_raw, std::chrono::duration<double>(t1 - t0).count());
  }
  double total = static_cast<double>(r.steps) * envs;
  r.env_steps_per_s = total / best_env;
  r.baseline_steps_per_s = total / best_raw;
  r.ratio = r.env_steps_per_s / r.baseline_steps_per_s;
  r.bytes_per_env = env.bytes_per_env();
  r.hash = env.state_hash();
  auto obs = env.observations();
  auto rew = env.rewards();
  r.baseline_match = std::equal(obs.begin(), obs.end(), raw.obs.begin()) &&
                     std::equal(rew.begin(), rew.end(), raw.reward.begin());
  return r;
}

}  // namespace ige::bench
