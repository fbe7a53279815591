// Trainers: the observation encodings (dense rows, one-hot columns) and PPO trained through
// each.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "tests/trainers/support.hpp"
#include "trainers/encoding.hpp"

using namespace ige;
using namespace ige::train;
using namespace ige::train::test;

TEST_CASE(
    "bsuite DeepSea's one-hot rows trained as columns: the dense rows' weights, on 1 or 2 "
    "threads") {
  // ppo.one_hot_rows (the default) against the dense rows of the same run. The same sums in
  // another order: after one update of one gradient step the weights agree to float rounding.
  // (Over more steps they drift apart as any change of summation order makes them drift, a
  // change of ppo.chunk_rows included: Adam's step is about lr for any gradient above its eps,
  // so rounding noise in a small gradient moves a weight by a visible amount.) The compact path
  // gives the same bits on 1 and 2 threads over several updates.
  auto train = [](bool compact, int threads, const std::string& method, int heads, int updates,
                  int epochs) {
    Executor exec(threads);
    TrainConfig c = small_config(2 * kTestGrain + 64, 0);
    c.env_steps =
        std::max<int64_t>(1, static_cast<int64_t>(updates) * c.ppo.num_envs * c.ppo.rollout_steps);
    c.ppo.one_hot_rows = compact;
    c.ppo.intrinsic_head = heads == 2;
    c.ppo.epochs = epochs;
    c.ppo.minibatches = epochs == 1 ? 1 : 4;
    c.intrinsic.method = method;
    c.threads = threads;
    SceneArgs a{{"size", "20"}, {"variant", "bsuite"}};  // 400 inputs: the dense path splits
    deepsea::Config dc = deepsea::parse_config(a);
    dc.grain = kTestGrain;
    deepsea::DeepSeaEnv env(dc, c.ppo.num_envs, exec);
    auto eval = make_env("deepsea", a, c.eval_envs, exec);
    std::unique_ptr<llm::RatingService> svc = deepsea_ratings(method, c, env);
    PpoTrainer t(env, eval.get(), c, exec,
                 make_modules(c, static_cast<int>(env.obs_dim()), 2, svc.get()), svc.get());
    if (updates > 0) t.train({});
    std::vector<float> w(t.model().actor.params().begin(), t.model().actor.params().end());
    w.insert(w.end(), t.model().critic.params().begin(), t.model().critic.params().end());
    return std::make_pair(w, t.history());
  };
  auto worst = [](const std::vector<float>& a, const std::vector<float>& b) {
    REQUIRE(a.size() == b.size());
    double m = 0;
    for (size_t k = 0; k < a.size(); ++k)
      m = std::max(m, static_cast<double>(std::abs(a[k] - b[k])));
    return m;
  };
  // count, RND and ICM read the one-hot rows as columns too (IntrinsicModule::reads_one_hot).
  for (const auto& [method, heads] :
       {std::pair<std::string, int>{"ige", 1}, {"rl", 2}, {"count", 1}, {"rnd", 2}, {"icm", 2}}) {
    CAPTURE(method);
    const auto init = train(true, 1, method, heads, 0, 1);  // no update: the initial weights
    const auto dense = train(false, 1, method, heads, 1, 1),
               one = train(true, 1, method, heads, 1, 1);
    CHECK(worst(init.first, one.first) > 1e-4);  // the step moved the weights
    CHECK(worst(dense.first, one.first) < 1e-6);
    const auto a = train(true, 1, method, heads, 3, 4), b = train(true, 2, method, heads, 3, 4);
    CHECK(a.first == b.first);
    REQUIRE(a.second.size() == b.second.size());
    for (size_t i = 0; i < a.second.size(); ++i) {
      CHECK(a.second[i].train_return == b.second[i].train_return);
      CHECK(a.second[i].eval_return == b.second[i].eval_return);
    }
  }
}

TEST_CASE("the one-hot encoding gives the dense one's outputs, normaliser and gradient") {
  // 5 bsuite DeepSea envs over 2 steps (each row one-hot: 64 columns), the same actor-critic
  // through each encoding: collection's forwards and the normaliser, then one update chunk of
  // rows from both steps, its forward and (with the sparse blocks and the scratch completed)
  // its gradient.
  constexpr int kEnvs = 5, kSteps = 2, kDim = 64;
  Executor exec(1);
  deepsea::DeepSeaEnv env(deepsea::parse_config({{"size", "8"}, {"variant", "bsuite"}}), kEnvs,
                          exec);
  env.reset(3);
  PpoConfig ppo;
  ppo.num_envs = kEnvs;
  ppo.rollout_steps = kSteps;
  ppo.chunk_rows = 4;
  ActorCritic hot_ac(kDim, 2, {16, 8}, true, 5, 2);
  hot_ac.init(11);
  Pcg32 noise = Pcg32::from(7, 7);  // away from the init's small policy head
  for (Mlp* net : {&hot_ac.actor, &hot_ac.critic})
    for (float& p : net->params()) p += 0.1f * static_cast<float>(noise.normal());
  ActorCritic dense_ac = hot_ac;
  auto hot = make_encoding(env, hot_ac, ppo, exec);
  auto dense = make_dense_encoding(dense_ac, kSteps, kEnvs, ppo.chunk_rows, exec);
  CHECK(dense->gradient_scratch() == 0);
  REQUIRE(hot->gradient_scratch() > 0);  // the one-hot one: layer 0's dz summed per step

  auto close = [](std::span<const float> a, std::span<const float> b) {
    REQUIRE(a.size() == b.size());
    double worst = 0, scale = 0;
    for (size_t k = 0; k < a.size(); ++k) {
      worst = std::max(worst, static_cast<double>(std::abs(a[k] - b[k])));
      scale = std::max(scale, static_cast<double>(std::abs(b[k])));
    }
    CHECK(scale > 1e-3);  // not two zeros
    return worst;
  };
  const std::vector<int32_t> actions{0, 1, 1, 0, 1};
  ForwardWork hw, dw;
  for (int t = 0; t < kSteps; ++t) {
    std::vector<float> hl(kEnvs * 2), hv(kEnvs * 2), dl(kEnvs * 2), dv(kEnvs * 2);
    hot->forward_step(env, t, hot_ac, hw, hl, hv, nullptr);
    dense->forward_step(env, t, dense_ac, dw, dl, dv, nullptr);
    CHECK(close(hl, dl) < 1e-5);
    CHECK(close(hv, dv) < 1e-5);
    env.step(actions);
  }
  for (int j = 0; j < kDim; ++j) {
    const size_t u = static_cast<size_t>(j);
    CHECK(hot_ac.obs_rms.mean()[u] == doctest::Approx(dense_ac.obs_rms.mean()[u]));
    CHECK(hot_ac.obs_rms.var()[u] == doctest::Approx(dense_ac.obs_rms.var()[u]).epsilon(1e-12));
  }

  const std::vector<int> rows{7, 0, 3, 9, 5};  // steps 1, 0, 0, 1, 1
  hot->begin_minibatch(hot_ac, 1);
  dense->begin_minibatch(dense_ac, 1);
  MlpWork ha, hc, da, dc;
  hot->forward_rows(hot_ac, 0, rows, ha, hc);
  dense->forward_rows(dense_ac, 0, rows, da, dc);
  auto flat = [](const Mat& m) { return std::span<const float>(m.data(), m.size()); };
  CHECK(close(flat(ha.h.back()), flat(da.h.back())) < 1e-5);
  CHECK(close(flat(hc.h.back()), flat(dc.h.back())) < 1e-5);
  Mat dlogits(5, 2), dvalues(5, 2);
  for (int i = 0; i < dlogits.size(); ++i) dlogits.data()[i] = static_cast<float>(noise.normal());
  for (int i = 0; i < dvalues.size(); ++i) dvalues.data()[i] = static_cast<float>(noise.normal());
  const size_t params = hot_ac.actor.num_params() + hot_ac.critic.num_params();
  std::vector<float> gh(params + hot->gradient_scratch(), 0.0f), gd(params, 0.0f);
  hot->backward_rows(hot_ac, 0, ha, hc, dlogits, dvalues, gh);
  hot->add_sparse(hot_ac, 0, ha, hc, gh);
  hot->finish_gradient(hot_ac, gh);
  dense->backward_rows(dense_ac, 0, da, dc, dlogits, dvalues, gd);
  CHECK(close(std::span<const float>(gh).first(params), gd) < 1e-5);
  CHECK(dense->sparse_blocks().empty());

  // The parameters the one-hot encoding leaves out of Adam and the norm (the first-layer rows of
  // columns no row held) have an exactly 0 gradient in the dense one, which takes them all.
  std::vector<uint8_t> active(params, 0);
  for (const auto& [lo, hi] : hot->active_params().gradient)
    std::fill(active.begin() + static_cast<ptrdiff_t>(lo),
              active.begin() + static_cast<ptrdiff_t>(hi), 1);
  size_t left_out = 0;
  for (size_t k = 0; k < params; ++k)
    if (!active[k]) {
      ++left_out;
      CHECK(gd[k] == 0.0f);
    }
  CHECK(left_out > 0);
  REQUIRE(dense->active_params().gradient.size() == 1);
  CHECK(dense->active_params().gradient[0] == std::pair<size_t, size_t>{0, params});
}

namespace {

// Records the observations every rollout gives the modules: as columns (RolloutView::hot) or as
// dense rows, expanded to dense rows either way.
class ObservationProbe final : public IntrinsicModule {
 public:
  explicit ObservationProbe(bool one_hot)
      : IntrinsicModule(IntrinsicKind::kCount, 0.0), one_hot_(one_hot) {}
  bool needs_obs() const override { return true; }
  bool reads_one_hot() const override { return one_hot_; }
  void on_rollout(const RolloutView& r, Executor&, std::span<float> out) override {
    std::fill(out.begin(), out.end(), 0.0f);
    if (!r.one_hot()) {
      CHECK_FALSE(one_hot_);
      obs.insert(obs.end(), r.obs.begin(), r.obs.end());
      next.insert(next.end(), r.next_obs.begin(), r.next_obs.end());
    } else {
      CHECK(one_hot_);
      CHECK(r.obs.empty());
      for (auto [cols, x] : {std::pair{r.hot, &obs}, std::pair{r.next_hot, &next}})
        for (int32_t k : cols) {
          x->resize(x->size() + static_cast<size_t>(r.obs_dim), 0.0f);
          if (k >= 0) (*x)[x->size() - static_cast<size_t>(r.obs_dim) + static_cast<size_t>(k)] = 1;
        }
    }
    for (uint8_t d : r.dones) ends += d;
  }
  std::vector<float> obs, next;
  int ends = 0;

 private:
  bool one_hot_;
};

}  // namespace

TEST_CASE("a one-hot env's rows reach the modules as columns: s_t, s_{t+1}, final ones included") {
  // The same run (the one-hot encoding both times, so the same trajectory) with a module that
  // reads columns and one that reads dense rows: the same observations, episode ends (bsuite
  // DeepSea 5: an episode every 5 steps, so its final observation) included.
  auto run = [](bool columns) {
    Executor exec(2);
    TrainConfig c = small_config(2 * kTestGrain + 64, 0);
    c.env_steps = 3 * c.ppo.num_envs * c.ppo.rollout_steps;
    SceneArgs a{{"size", "5"}, {"variant", "bsuite"}};
    deepsea::Config dc = deepsea::parse_config(a);
    dc.grain = kTestGrain;
    deepsea::DeepSeaEnv env(dc, c.ppo.num_envs, exec);
    std::vector<std::unique_ptr<IntrinsicModule>> mods;
    mods.push_back(std::make_unique<ObservationProbe>(columns));
    auto* probe = static_cast<ObservationProbe*>(mods.back().get());
    PpoTrainer t(env, nullptr, c, exec, std::move(mods), nullptr);
    t.train({});
    return std::make_tuple(probe->obs, probe->next, probe->ends);
  };
  const auto [obs_c, next_c, ends_c] = run(true);
  const auto [obs_d, next_d, ends_d] = run(false);
  CHECK(ends_c > 0);
  CHECK(ends_c == ends_d);
  CHECK(obs_c.size() == obs_d.size());
  CHECK(obs_c == obs_d);
  CHECK(next_c == next_d);
}
