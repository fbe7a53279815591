// DeepSea, both variants, against hand-worked expectations.
#include <doctest/doctest.h>

#include <algorithm>
#include <memory>
#include <numeric>

#include "engine/comm.hpp"
#include "engine/distributed_env.hpp"
#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/rng.hpp"
#include "scenes/deepsea/deepsea.hpp"
#include "scenes/registry.hpp"

using namespace ige;
using deepsea::Config;
using deepsea::DeepSeaEnv;
using deepsea::Variant;

namespace {

Config bsuite(int n, bool randomize = false) {
  Config c;
  c.variant = Variant::kBsuite;
  c.size = n;
  c.randomize_actions = randomize;
  return c;
}
Config paper(int n) {
  Config c;
  c.variant = Variant::kPaper;
  c.size = n;
  return c;
}

struct Episode {
  double ret = 0;
  int length = 0;
  bool bad = false;
};

// Plays env 0 with `policy(row, col) -> action` until its first episode ends.
template <class Policy>
Episode play(DeepSeaEnv& env, Policy policy) {
  Episode ep;
  std::vector<int32_t> a(static_cast<size_t>(env.num_envs()), 0);
  for (int guard = 0; guard < 100000; ++guard) {
    auto p = env.positions()[0];
    a[0] = policy(p.row, p.col);
    env.step(a);
    ep.ret += env.rewards()[0];
    ++ep.length;
    if (env.terminated()[0] || env.truncated()[0]) {
      ep.bad = env.bad_episode_after_step(0);
      return ep;
    }
  }
  FAIL("episode did not end");
  return ep;
}

// The action that means "right" at (row, col) in a bsuite env.
int right_at(const DeepSeaEnv& env, int row, int col) {
  return env.cell(row, col).right_action;
}

}  // namespace

TEST_CASE("bsuite: always right returns 0.99 in exactly N steps, for every size") {
  Executor exec(1);
  for (int n : {1, 2, 3, 8, 10, 64}) {
    CAPTURE(n);
    DeepSeaEnv env(bsuite(n, true), 1, exec);
    env.reset(0);
    Episode ep = play(env, [&](int r, int c) { return right_at(env, r, c); });
    CHECK(ep.length == n);
    CHECK(ep.ret == doctest::Approx(0.99).epsilon(1e-6));
    CHECK_FALSE(ep.bad);
    CHECK(env.position_after_step(0).row == n);
    CHECK(env.position_after_step(0).col == n - 1);
    CHECK(env.normalized_return(ep.ret) == doctest::Approx(1.0));
    CHECK(env.optimal_return() == doctest::Approx(0.99));
  }
}

TEST_CASE("bsuite: always left returns 0, sets the bad-episode flag, and normalises to 0") {
  Executor exec(1);
  DeepSeaEnv env(bsuite(6), 1, exec);
  env.reset(0);
  Episode ep = play(env, [](int, int) { return 0; });
  CHECK(ep.length == 6);
  CHECK(ep.ret == 0.0);
  CHECK(ep.bad);                               // the first left move left the diagonal at (0, 0)
  CHECK(env.position_after_step(0).col == 0);  // left clamps at column 0
  // worst: N - 1 paid right moves and no treasure
  CHECK(env.worst_return() == doctest::Approx(-0.01 * 5 / 6));
  CHECK(env.normalized_return(env.worst_return()) == doctest::Approx(0.0));
}

TEST_CASE("bsuite: move cost 0.01/N per right move; a right then all lefts is bad at row 1") {
  Executor exec(1);
  DeepSeaEnv env(bsuite(4), 1, exec);
  env.reset(0);
  // R, L (at (1,1): on the diagonal -> bad), R, L
  std::vector<int> seq{1, 0, 1, 0};
  int k = 0;
  Episode ep = play(env, [&](int, int) { return seq[static_cast<size_t>(k++)]; });
  CHECK(ep.length == 4);
  CHECK(ep.ret == doctest::Approx(-2 * 0.01 / 4).epsilon(1e-6));
  CHECK(ep.bad);
}

TEST_CASE("bsuite: leaving the diagonal only to the left of it is not a bad episode") {
  Executor exec(1);
  DeepSeaEnv env(bsuite(5), 1, exec);
  env.reset(0);
  // R at (0,0) -> (1,1); R -> (2,2); ... never left: not bad. Now L only when col < row.
  std::vector<int> seq{1, 1, 1, 1, 1};
  int k = 0;
  CHECK_FALSE(play(env, [&](int, int) { return seq[static_cast<size_t>(k++)]; }).bad);
  env.reset(0);
  seq = {1, 1, 1, 1, 0};  // left at (4, 4): on the diagonal -> bad
  k = 0;
  CHECK(play(env, [&](int, int) { return seq[static_cast<size_t>(k++)]; }).bad);
}

TEST_CASE("bsuite: the random mapping flips actions per cell, seeded, and off means 1 = right") {
  Executor exec(1);
  DeepSeaEnv fixed(bsuite(16, false), 1, exec);
  DeepSeaEnv a(bsuite(16, true), 1, exec);
  Config c = bsuite(16, true);
  c.mapping_seed = 1;
  DeepSeaEnv b(c, 1, exec);
  int flips = 0, differs = 0;
  for (int r = 0; r < 16; ++r)
    for (int col = 0; col < 16; ++col) {
      CHECK(fixed.cell(r, col).right_action == 1);
      flips += a.cell(r, col).right_action == 0;
      differs += a.cell(r, col).right_action != b.cell(r, col).right_action;
    }
  CHECK(flips > 64);  // about half of 256 cells
  CHECK(flips < 192);
  CHECK(differs > 64);
  // numpy.random.RandomState(0).binomial(1, 0.5, [3, 3]) = [[1 1 1] [1 0 1] [0 1 1]]
  auto m = deepsea::bsuite_action_mapping(3, 0);
  CHECK(m == std::vector<uint8_t>{1, 1, 1, 1, 0, 1, 0, 1, 1});
  // With the mapping flipped, always taking action 1 is not optimal.
  a.reset(0);
  Episode ep = play(a, [](int, int) { return 1; });
  Episode opt;
  a.reset(0);
  opt = play(a, [&](int r, int col) { return right_at(a, r, col); });
  CHECK(opt.ret == doctest::Approx(0.99));
  CHECK(ep.ret < 0.5);
}

TEST_CASE("bsuite: the one-hot observation follows the agent and is empty after the last step") {
  Executor exec(1);
  DeepSeaEnv env(bsuite(3), 1, exec);
  env.reset(0);
  auto obs = env.observations();
  CHECK(std::accumulate(obs.begin(), obs.end(), 0.0f) == 1.0f);
  CHECK(obs[0] == 1.0f);
  std::vector<int32_t> right{1};
  env.step(right);  // -> (1, 1)
  CHECK(obs[1 * 3 + 1] == 1.0f);
  CHECK(std::accumulate(obs.begin(), obs.end(), 0.0f) == 1.0f);
  env.step(right);
  env.step(right);  // episode over: final observation is all zeros, obs is the reset one
  CHECK(env.terminated()[0] == 1);
  auto fin = env.final_observations();
  CHECK(std::accumulate(fin.begin(), fin.end(), 0.0f) == 0.0f);
  CHECK(obs[0] == 1.0f);
  CHECK(std::accumulate(obs.begin(), obs.end(), 0.0f) == 1.0f);
}

TEST_CASE("bsuite stochastic: right fails about 1/N of the time and the end cells are noisy") {
  Executor exec(1);
  Config c = bsuite(4);
  c.stochastic = true;
  DeepSeaEnv env(c, 2000, exec);
  env.reset(3);
  std::vector<int32_t> right(2000, 1);
  env.step(right);
  int moved = 0;
  for (auto p : env.positions()) moved += p.col == 1;
  CHECK(moved > 2000 * 0.70);  // expected 0.75
  CHECK(moved < 2000 * 0.80);
  CHECK(env.optimal_return() == doctest::Approx(std::pow(0.75, 3) - 0.01));

  // The end cells: always left ends in the bottom-left cell, whose step pays N(0, 1) in the
  // windy version (bsuite's noisy reward there) and exactly 0 in the deterministic one; no step
  // before the last row pays anything.
  for (bool windy : {true, false}) {
    Config d = bsuite(4);
    d.stochastic = windy;
    constexpr int kEnvs = 4000;
    DeepSeaEnv left_env(d, kEnvs, exec);
    left_env.reset(11);
    std::vector<int32_t> left(kEnvs, 0);
    for (int step = 0; step < 3; ++step) {
      left_env.step(left);
      for (float r : left_env.rewards()) CHECK(r == 0.0f);
    }
    left_env.step(left);
    double sum = 0, sq = 0;
    for (float r : left_env.rewards()) sum += r, sq += double(r) * r;
    const double mean = sum / kEnvs, var = sq / kEnvs - mean * mean;
    for (uint8_t t : left_env.terminated()) CHECK(t == 1);
    if (windy) {
      CHECK(std::abs(mean) < 0.08);  // 5 standard errors
      CHECK(var > 0.9);
      CHECK(var < 1.1);
    } else {
      CHECK(mean == 0.0);
      CHECK(var == 0.0);
    }
  }
}

TEST_CASE("paper: seven down-rights at size 8 give +1 in seven steps; anything else -1") {
  Executor exec(1);
  DeepSeaEnv env(paper(8), 1, exec);
  env.reset(0);
  Episode ep = play(env, [](int, int) { return 1; });
  CHECK(ep.length == 7);
  CHECK(ep.ret == 1.0);
  CHECK(env.normalized_return(ep.ret) == 1.0);
  CHECK(env.position_after_step(0).row == 7);
  CHECK(env.position_after_step(0).col == 7);
  for (int miss = 0; miss < 7; ++miss) {
    env.reset(0);
    int k = 0;
    Episode e = play(env, [&](int, int) { return k++ == miss ? 0 : 1; });
    CHECK(e.length == 7);
    CHECK(e.ret == -1.0);
    CHECK(env.normalized_return(e.ret) == 0.0);
  }
  env.reset(0);
  CHECK(play(env, [](int, int) { return 0; }).ret == -1.0);
}

TEST_CASE("paper: observation is (x, y, goal x, goal y) normalised; down-right clamps") {
  Executor exec(1);
  DeepSeaEnv env(paper(5), 1, exec);
  env.reset(0);
  auto obs = env.observations();
  CHECK(obs[0] == 0.0f);
  CHECK(obs[1] == 0.0f);
  CHECK(obs[2] == 1.0f);
  CHECK(obs[3] == 1.0f);
  std::vector<int32_t> a{1};
  env.step(a);
  CHECK(obs[0] == doctest::Approx(0.25));
  CHECK(obs[1] == doctest::Approx(0.25));
  CHECK(env.state_text(0).find("x=1, y=1") != std::string::npos);
  // size 1: a single step on the goal
  DeepSeaEnv one(paper(1), 1, exec);
  one.reset(0);
  one.step(a);
  CHECK(one.terminated()[0] == 1);
  CHECK(one.rewards()[0] == 1.0f);
}

TEST_CASE("auto-reset: every env keeps running episodes back to back; the time limit truncates") {
  Executor exec(2);
  DeepSeaEnv env(paper(4), 64, exec);
  env.reset(0);
  std::vector<int32_t> a(64, 1);
  int done = 0;
  for (int s = 0; s < 30; ++s) {
    env.step(a);
    for (int i = 0; i < 64; ++i) done += env.terminated()[static_cast<size_t>(i)];
  }
  CHECK(done == 64 * 10);  // 3-step episodes
  Config c = paper(8);
  c.max_episode_steps = 4;
  DeepSeaEnv lim(c, 2, exec);
  lim.reset(0);
  for (int s = 0; s < 4; ++s) lim.step(std::vector<int32_t>{1, 0});
  CHECK(lim.truncated()[0] == 1);
  CHECK(lim.terminated()[0] == 0);
  CHECK(lim.position_after_step(0).row == 4);
  CHECK(lim.positions()[0].row == 0);
}

TEST_CASE("same seed, same state hash with 1 and 2 threads, both variants, many sizes") {
  for (Variant v : {Variant::kBsuite, Variant::kPaper})
    for (int n : {1, 7, 64}) {
      auto run = [&](int threads) {
        Executor exec(threads);
        Config c;
        c.variant = v;
        c.size = n;
        c.stochastic = v == Variant::kBsuite;
        // Above twice the fused grain, so that 2 threads split the envs (a small grain keeps
        // the batch small; the default, kGrain, would need over 16,384 envs).
        c.grain = 512;
        constexpr int kEnvs = 2 * 512 + 777;
        DeepSeaEnv env(c, kEnvs, exec);
        env.reset(5);
        std::vector<int32_t> a(kEnvs);
        Pcg32 r = Pcg32::from(1, 2);
        for (int s = 0; s < 100; ++s) {
          for (auto& x : a) x = static_cast<int32_t>(r.next_u32() & 1);
          env.step(a);
        }
        return env.state_hash();
      };
      CHECK(run(1) == run(2));
    }
}

TEST_CASE("the registry makes DeepSea from flags and names the bad flag") {
  Executor exec(1);
  auto env = make_env("deepsea", {{"variant", "bsuite"}, {"size", "5"}}, 3, exec);
  CHECK(env->task().variant == "bsuite");
  CHECK(env->obs_dim() == 25);
  CHECK(env->task().max_episode_steps == 5);
  CHECK_THROWS_WITH_AS(make_env("deepsea", {{"size", "0"}}, 1, exec), doctest::Contains("--size"),
                       UsageError);
  CHECK_THROWS_WITH_AS(make_env("deepsea", {{"variant", "x"}}, 1, exec),
                       doctest::Contains("bsuite, paper"), UsageError);
  CHECK_THROWS_WITH_AS(make_env("nope", {}, 1, exec), doctest::Contains("--scene"), UsageError);
  CHECK_THROWS_AS(make_env("deepsea", {{"size", "-3"}}, 1, exec), UsageError);
  CHECK_THROWS_AS(make_env("deepsea", {{"size", "abc"}}, 1, exec), UsageError);
}

TEST_CASE(
    "split batches: envs [10, 15) of 20 on their own are those envs; DistributedVecEnv over one "
    "rank") {
  Executor exec(1);
  Config c;
  c.variant = Variant::kBsuite;
  c.size = 9;
  c.stochastic = true;  // draws from every env's stream
  DeepSeaEnv whole(c, 20, exec);
  DeepSeaEnv part(c, 5, exec);
  part.set_first_env(10);
  whole.reset(7);
  part.reset(7);
  std::vector<int32_t> a(20);
  Pcg32 r = Pcg32::from(3, 4);
  const size_t d = whole.obs_dim();
  for (int s = 0; s < 40; ++s) {
    for (auto& x : a) x = static_cast<int32_t>(r.next_u32() & 1);
    whole.step(a);
    part.step(std::span<const int32_t>(a).subspan(10, 5));
    for (size_t j = 0; j < 5; ++j) {
      CHECK(part.rewards()[j] == whole.rewards()[10 + j]);
      CHECK(part.terminated()[j] == whole.terminated()[10 + j]);
    }
    CHECK(std::equal(part.observations().begin(), part.observations().end(),
                     whole.observations().begin() + static_cast<ptrdiff_t>(10 * d)));
  }
  // Without the offset the streams are envs 0..4's: the check above can fail.
  DeepSeaEnv wrong(c, 5, exec);
  wrong.reset(7);
  whole.reset(7);
  bool differs = false;
  for (int s = 0; s < 40; ++s) {
    for (auto& x : a) x = static_cast<int32_t>(r.next_u32() & 1);
    whole.step(a);
    wrong.step(std::span<const int32_t>(a).subspan(10, 5));
    for (size_t j = 0; j < 5; ++j)
      differs = differs || wrong.rewards()[j] != whole.rewards()[10 + j];
  }
  CHECK(differs);

  // The split env over one rank is the env itself: outputs, keys, texts, successes.
  auto inner = std::make_unique<DeepSeaEnv>(c, 20, exec);
  DistributedVecEnv dist(std::move(inner), 20, Comm::self());
  DeepSeaEnv ref(c, 20, exec);
  dist.reset(11);
  ref.reset(11);
  std::vector<uint64_t> ka(20), kb(20);
  std::vector<double> ret(20, 0.0);
  for (int s = 0; s < 30; ++s) {
    for (auto& x : a) x = static_cast<int32_t>(r.next_u32() & 1);
    dist.step(a);
    ref.step(a);
    CHECK(std::equal(dist.observations().begin(), dist.observations().end(),
                     ref.observations().begin()));
    CHECK(std::equal(dist.final_observations().begin(), dist.final_observations().end(),
                     ref.final_observations().begin()));
    for (int i = 0; i < 20; ++i) {
      ret[static_cast<size_t>(i)] += ref.rewards()[static_cast<size_t>(i)];
      CHECK(dist.rewards()[static_cast<size_t>(i)] == ref.rewards()[static_cast<size_t>(i)]);
      CHECK(dist.truncated()[static_cast<size_t>(i)] == ref.truncated()[static_cast<size_t>(i)]);
      if (ref.terminated()[static_cast<size_t>(i)]) {
        CHECK(dist.terminated()[static_cast<size_t>(i)]);
        CHECK(dist.is_success(i, 0.0) == ref.is_success(i, ret[static_cast<size_t>(i)]));
        ret[static_cast<size_t>(i)] = 0;
      }
    }
    dist.state_keys(ka);
    ref.state_keys(kb);
    CHECK(ka == kb);
  }
  const std::vector<int> which = {17, 3, 3, 0};
  const std::vector<std::string> texts = dist.state_texts(which);
  REQUIRE(texts.size() == 4);
  for (size_t k = 0; k < which.size(); ++k) CHECK(texts[k] == ref.state_text(which[k]));
  CHECK_THROWS_AS(DistributedVecEnv(std::make_unique<DeepSeaEnv>(c, 19, exec), 20, Comm::self()),
                  UsageError);
}

TEST_CASE("progress: the rows kept on the optimal path / N, on hand-made episodes") {
  Executor exec(1);
  // Plays `seq` (actions by step) in env 0 and returns its progress once the episode ended.
  auto progress_of = [](DeepSeaEnv& env, const std::vector<int>& seq) {
    env.reset(0);
    size_t k = 0;
    play(env, [&](int, int) { return seq.at(k++); });
    return env.progress(0);
  };
  SUBCASE("paper: the diagonal cells reached, the start counted") {
    DeepSeaEnv env(paper(5), 1, exec);  // 4 steps; 1 = down-right
    CHECK(progress_of(env, {1, 1, 1, 1}) == doctest::Approx(1.0));
    CHECK(progress_of(env, {0, 1, 1, 1}) == doctest::Approx(1.0 / 5));
    CHECK(progress_of(env, {1, 1, 0, 1}) == doctest::Approx(3.0 / 5));  // (0,0) (1,1) (2,2)
    CHECK(progress_of(env, {1, 1, 1, 0}) == doctest::Approx(4.0 / 5));  // missed the goal
    // The env started its next episode: progress reads the finished one until the next step.
    CHECK(env.positions()[0].row == 0);
    DeepSeaEnv one(paper(1), 1, exec);
    CHECK(progress_of(one, {0}) == doctest::Approx(1.0));  // N = 1: the start is the goal
  }
  SUBCASE("bsuite: the right moves that kept the agent on the diagonal, the paid one included") {
    DeepSeaEnv env(bsuite(4), 1, exec);  // 4 steps; 1 = right everywhere
    CHECK(progress_of(env, {1, 1, 1, 1}) == doctest::Approx(1.0));
    CHECK(progress_of(env, {0, 1, 1, 1}) == doctest::Approx(0.0));
    CHECK(progress_of(env, {1, 0, 1, 1}) == doctest::Approx(1.0 / 4));
    CHECK(progress_of(env, {1, 1, 1, 0}) == doctest::Approx(3.0 / 4));  // not the paid move
    DeepSeaEnv mapped(bsuite(6, true), 1, exec);
    mapped.reset(0);
    play(mapped, [&](int r, int c) { return right_at(mapped, r, c); });
    CHECK(mapped.progress(0) == doctest::Approx(1.0));
  }
  SUBCASE("progress is 1 exactly on success over random episodes, and the same split over ranks") {
    for (Config cfg : {paper(7), bsuite(7, true)}) {
      DeepSeaEnv env(cfg, 64, exec);
      DistributedVecEnv dist(std::make_unique<DeepSeaEnv>(cfg, 64, exec), 64, Comm::world());
      env.reset(3), dist.reset(3);
      std::vector<double> ret(64, 0.0);
      std::vector<int32_t> act(64);
      Pcg32 rng = Pcg32::from(5, 0);
      int ended = 0;
      for (int t = 0; t < 40; ++t) {
        for (auto& a : act) a = rng.uniform() < 0.8f ? 1 : 0;
        // bsuite's mapping: mostly the right move, so some episodes reach the goal
        if (cfg.variant == Variant::kBsuite)
          for (int i = 0; i < 64; ++i)
            if (act[static_cast<size_t>(i)]) act[static_cast<size_t>(i)] = env.right_action(i);
        env.step(act), dist.step(act);
        for (int i = 0; i < 64; ++i) {
          const size_t u = static_cast<size_t>(i);
          ret[u] += env.rewards()[u];
          if (!env.terminated()[u] && !env.truncated()[u]) continue;
          ++ended;
          const double p = env.progress(i);
          CHECK(p >= 0.0);
          CHECK(p <= 1.0);
          CHECK((p == 1.0) == env.is_success(i, ret[u]));
          CHECK(dist.progress(i) == p);
          ret[u] = 0;
        }
      }
      CHECK(ended > 64);
    }
  }
}
