// Trainers: MLP gradients, Adam, normalisers, PPO determinism over thread counts and learning,
// intrinsic modules, checkpoints.
#include <doctest/doctest.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <set>
#include <tuple>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/deepsea/deepsea.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/checkpoint.hpp"
#include "trainers/config.hpp"
#include "trainers/intrinsic.hpp"
#include "trainers/llm_policy.hpp"
#include "trainers/mlp.hpp"
#include "trainers/ppo.hpp"
#include "trainers/ratings.hpp"

using namespace ige;
using namespace ige::train;
namespace fs = std::filesystem;

namespace {

// The DeepSea grain of the trainer tests (deepsea::Config::grain): small, so that 2 threads split
// a batch of a few hundred envs.
constexpr int kTestGrain = 256;

std::string tmp_dir(const std::string& name) {
  fs::path p =
      fs::temp_directory_path() / ("ige-train-test-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

TrainConfig small_config(int envs, int64_t steps) {
  TrainConfig c;
  c.ppo.num_envs = envs;
  c.ppo.rollout_steps = 8;
  c.ppo.chunk_rows = 32;
  c.env_steps = steps;
  c.eval_envs = 4;
  c.evals = 3;
  return c;
}

struct RunOut {
  std::vector<MetricsRow> history;
  std::vector<float> actor;
};

RunOut run(const std::string& method, int threads, int size, int64_t steps, int envs = 64,
           const std::function<void(TrainConfig&)>& tweak = {}) {
  Executor exec(threads);
  TrainConfig c = small_config(envs, steps);
  c.intrinsic.method = method;
  c.threads = threads;
  if (tweak) tweak(c);
  SceneArgs a{{"size", std::to_string(size)}};
  // A small grain, so that 2 threads split the env step of a few hundred envs too.
  deepsea::Config dc = deepsea::parse_config(a);
  dc.grain = kTestGrain;
  auto env = std::make_unique<deepsea::DeepSeaEnv>(dc, c.ppo.num_envs, exec);
  auto eval = make_env("deepsea", a, c.eval_envs, exec);
  std::unique_ptr<llm::RatingService> svc;
  if (method_uses_llm(method))
    svc = make_rating_service(c.llm, env->task(), scene_rules("deepsea", {}), "", false, c.seed);
  auto mods = make_modules(c, static_cast<int>(env->obs_dim()), env->action_space().n, svc.get());
  PpoTrainer t(*env, eval.get(), c, exec, std::move(mods), svc.get());
  t.train({});
  RunOut o;
  o.history = t.history();
  auto p = t.model().actor.params();
  o.actor.assign(p.begin(), p.end());
  return o;
}

}  // namespace

TEST_CASE("MLP backward matches finite differences") {
  Mlp net({3, 5, 4, 2});
  Pcg32 rng = Pcg32::from(1, 2);
  net.init_orthogonal(rng, 1.0f, 1.0f);
  for (auto& p : net.params()) p += 0.1f * static_cast<float>(rng.normal());
  Mat x(4, 3);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.normal());
  Mat target(4, 2);
  target.setConstant(0.3f);
  auto loss = [&](const Mlp& m) {
    MlpWork w;
    m.forward(x, w);
    return 0.5 * static_cast<double>((w.h.back() - target).squaredNorm());
  };
  MlpWork w;
  net.forward(x, w);
  Mat dout = w.h.back() - target;
  std::vector<float> g(net.num_params(), 0.0f);
  net.backward(x, w, dout, g, true);
  for (size_t k = 0; k < net.num_params(); k += 3) {
    Mlp p = net, m = net;
    p.params()[k] += 1e-3f;
    m.params()[k] -= 1e-3f;
    double num = (loss(p) - loss(m)) / 2e-3;
    CHECK(g[k] == doctest::Approx(num).epsilon(0.02).scale(1.0));
  }
  // Input gradient too (ICM backpropagates through its feature net with it).
  Mat xp = x;
  xp(1, 2) += 1e-3f;
  MlpWork wp;
  net.forward(xp, wp);
  double lp = 0.5 * static_cast<double>((wp.h.back() - target).squaredNorm());
  CHECK(w.dx(1, 2) == doctest::Approx((lp - loss(net)) / 1e-3).epsilon(0.03).scale(1.0));
}

TEST_CASE("a wide one-hot input's split first layer gives the dense layer's output and gradient") {
  // bsuite DeepSea's observation, normalised: every column a constant except one per row, the
  // constants of rows from two rollout steps (two normaliser states) different.
  const int d = 512, rows = 40;
  Mlp net({d, 16, 3});
  Pcg32 rng = Pcg32::from(3, 4);
  net.init_orthogonal(rng, 1.0f, 1.0f);
  for (auto& p : net.params()) p += 0.1f * static_cast<float>(rng.normal());
  Mat shared(2, d);
  for (int i = 0; i < shared.size(); ++i) shared.data()[i] = static_cast<float>(rng.normal());
  Mat x(rows, d);
  std::vector<int32_t> step(rows);
  for (int i = 0; i < rows; ++i) {
    step[static_cast<size_t>(i)] = 7 * (i % 2);
    x.row(i) = shared.row(i % 2);
    x(i, static_cast<int>(rng.next_u32() % 60)) = 5.0f;
  }
  Mat dout(rows, 3);
  for (int i = 0; i < dout.size(); ++i) dout.data()[i] = static_cast<float>(rng.normal());

  MlpWork w;
  net.forward(x, w);  // one group: every column differs somewhere
  CHECK_FALSE(w.split);
  net.forward(x, w, step);
  REQUIRE(w.split);
  CHECK(w.leaders.size() == 2);
  CHECK(w.cols.size() <= 60);
  std::vector<float> g(net.num_params(), 0.0f);
  net.backward(x, w, dout, g, true);
  // The reference: one row at a time takes the dense product (one row is never split).
  std::vector<float> gref(net.num_params(), 0.0f);
  Mat dxref(rows, d);
  for (int i = 0; i < rows; ++i) {
    MlpWork wi;
    Mat xi = x.row(i);
    net.forward(xi, wi);
    CHECK_FALSE(wi.split);
    for (int k = 0; k < 3; ++k) CHECK(w.h.back()(i, k) == doctest::Approx(wi.h.back()(0, k)));
    Mat di = dout.row(i);
    net.backward(xi, wi, di, gref, true);
    dxref.row(i) = wi.dx;
  }
  double worst = 0;
  for (size_t k = 0; k < g.size(); ++k)
    worst = std::max(worst, static_cast<double>(std::abs(g[k] - gref[k])));
  CHECK(worst < 1e-4);
  CHECK((w.dx - dxref).cwiseAbs().maxCoeff() < 1e-4f);

  // A second network on the same x (the critic) takes this split: the same numbers as its own.
  Mlp critic({d, 8, 1});
  critic.init_orthogonal(rng, 1.0f, 1.0f);
  MlpWork wc, wown;
  critic.forward(x, wc, {}, &w);
  critic.forward(x, wown, step);
  REQUIRE(wc.split);
  CHECK(wc.h.back() == wown.h.back());
  Mat dc = Mat::Constant(rows, 1, 0.5f);
  std::vector<float> gc(critic.num_params(), 0.0f), gown(critic.num_params(), 0.0f);
  critic.backward(x, wc, dc, gc);
  critic.backward(x, wown, dc, gown);
  CHECK(gc == gown);

  // Every row the same (DeepSea's reset): nothing varies, the shared part alone.
  Mat same = shared.row(0).replicate(rows, 1);
  net.forward(same, w);
  REQUIRE(w.split);
  CHECK(w.cols.empty());
  MlpWork w1;
  Mat one = same.row(0);
  net.forward(one, w1);
  for (int k = 0; k < 3; ++k) CHECK(w.h.back()(rows - 1, k) == doctest::Approx(w1.h.back()(0, k)));

  // Many varying columns: the dense product.
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.normal());
  net.forward(x, w);
  CHECK_FALSE(w.split);
}

TEST_CASE("one-hot rows kept as columns give the dense rows' layer output and gradient") {
  // Rows of two normaliser states (two base rows), one column each set to its value, one row
  // all base (hot -1): forward_one_hot / backward_one_hot + add_hot_grad + add_shared_grad
  // against forward / backward on the dense rows they stand for.
  const int d = 300, rows = 37, h = 16;
  Mlp net({d, h, 8, 3});
  Pcg32 rng = Pcg32::from(5, 6);
  net.init_orthogonal(rng, 1.0f, 1.0f);
  for (auto& p : net.params()) p += 0.1f * static_cast<float>(rng.normal());
  Mat base(2, d);
  for (int i = 0; i < base.size(); ++i) base.data()[i] = static_cast<float>(rng.normal());
  std::vector<int32_t> group(rows), hot(rows);
  std::vector<float> value(rows);
  Mat x(rows, d);
  for (int i = 0; i < rows; ++i) {
    const size_t u = static_cast<size_t>(i);
    group[u] = i % 2;
    hot[u] = i == 5 ? -1 : static_cast<int32_t>(rng.next_u32() % d);
    value[u] = static_cast<float>(rng.normal()) + 2.0f;
    x.row(i) = base.row(group[u]);
    if (hot[u] >= 0) x(i, hot[u]) = value[u];
  }
  Mat dout(rows, 3);
  for (int i = 0; i < dout.size(); ++i) dout.data()[i] = static_cast<float>(rng.normal());
  MlpWork wd, wh;
  net.forward(x, wd);
  const OneHotRows oh{&base, group, hot, value};
  net.forward_one_hot(oh, net.shared_product(base), wh);
  CHECK((wh.h.back() - wd.h.back()).cwiseAbs().maxCoeff() < 1e-5f);
  std::vector<float> gd(net.num_params(), 0.0f), gh(net.num_params(), 0.0f);
  std::vector<float> gsum(2 * h, 0.0f);
  net.backward(x, wd, dout, gd);
  net.backward_one_hot(oh, wh, dout, gh, gsum);
  // Layer 0's weights are left to the caller: still zero here.
  const size_t w0 = net.first_weight_floats();
  CHECK(w0 == static_cast<size_t>(d * h));
  CHECK(std::all_of(gh.begin(), gh.begin() + static_cast<ptrdiff_t>(w0),
                    [](float v) { return v == 0.0f; }));
  net.add_hot_grad(hot, wh, gh);
  net.add_shared_grad(base, gsum, gh);
  double worst = 0, scale = 0;
  for (size_t k = 0; k < gd.size(); ++k) {
    worst = std::max(worst, static_cast<double>(std::abs(gd[k] - gh[k])));
    scale = std::max(scale, static_cast<double>(std::abs(gd[k])));
  }
  CHECK(scale > 0.1);
  CHECK(worst < 1e-4);

  // The normaliser: update_one_hot gives update's statistics, one_hot_values normalize's values.
  RunningMeanStd a(static_cast<size_t>(d)), b(static_cast<size_t>(d));
  Mat dense = Mat::Zero(rows, d);
  for (int i = 0; i < rows; ++i)
    if (hot[static_cast<size_t>(i)] >= 0) dense(i, hot[static_cast<size_t>(i)]) = 1.0f;
  for (int rep = 0; rep < 3; ++rep) {
    a.update(std::span<const float>(dense.data(), static_cast<size_t>(dense.size())),
             static_cast<size_t>(rows));
    b.update_one_hot(hot);
  }
  for (int j = 0; j < d; ++j) {
    CHECK(b.mean()[static_cast<size_t>(j)] == doctest::Approx(a.mean()[static_cast<size_t>(j)]));
    CHECK(b.var()[static_cast<size_t>(j)] ==
          doctest::Approx(a.var()[static_cast<size_t>(j)]).epsilon(1e-12));
  }
  FloatVec normed(static_cast<size_t>(dense.size()));
  a.normalize(std::span<const float>(dense.data(), static_cast<size_t>(dense.size())),
              static_cast<size_t>(rows), normed, 5.0f);
  std::vector<float> zero(static_cast<size_t>(d)), one(static_cast<size_t>(d));
  b.one_hot_values(5.0f, zero, one);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < d; ++j) {
      const bool is_hot = hot[static_cast<size_t>(i)] == j;
      CHECK(normed[static_cast<size_t>(i * d + j)] ==
            doctest::Approx(is_hot ? one[static_cast<size_t>(j)] : zero[static_cast<size_t>(j)]));
    }
}

TEST_CASE("the PPO loss's gradient matches finite differences, clipped and not") {
  // Samples away from the kinks (ratio at 1 +- clip, value at old +- clip): positive and negative
  // advantages, ratios inside and past the clip range, values inside and past theirs.
  constexpr float kClip = 0.2f, kEnt = 0.05f, kVf = 0.5f;
  const float logits[4] = {0.3f, -0.7f, 1.1f, 0.2f};
  struct Case {
    int action;
    float logp_shift;  // old_logp = logp(action) + shift: ratio = exp(-shift)
    float adv, value, old_value, ret;
    bool clipped_policy, clipped_value;
  };
  const Case cases[] = {
      {2, 0.05f, 1.3f, 0.4f, 0.35f, 1.0f, false, false},   // inside both ranges
      {0, -0.5f, 0.9f, 0.4f, 0.35f, 1.0f, true, false},    // ratio 1.65 > 1.2, A > 0: flat
      {1, 0.5f, -0.8f, 0.9f, 0.2f, 1.0f, true, true},      // ratio 0.61 < 0.8, A < 0: flat
      {3, -0.5f, -1.1f, 0.9f, 0.2f, -0.5f, false, false},  // ratio 1.65, A < 0: not clipped
      {1, 0.5f, 0.7f, -0.9f, 0.2f, -0.5f, false, true},    // value past range, clipped larger
  };
  float mx = logits[0], sum = 0;
  for (float l : logits) mx = std::max(mx, l);
  for (float l : logits) sum += std::exp(l - mx);
  for (const Case& c : cases) {
    CAPTURE(c.action);
    CAPTURE(c.adv);
    float lg[4];
    std::copy(std::begin(logits), std::end(logits), lg);
    PpoSample smp;
    smp.logits = lg;
    smp.num_actions = 4;
    smp.action = c.action;
    smp.old_logp = logits[c.action] - mx - std::log(sum) + c.logp_shift;
    smp.adv = c.adv;
    smp.value = c.value;
    smp.old_value = c.old_value;
    smp.ret = c.ret;
    float dl[4], dv = 0, scratch[4], sdv = 0;
    const float total = ppo_sample_loss(smp, kClip, kEnt, kVf, true, dl, &dv);
    {
      // The diagnostics' parts (UpdateStats): the same gradient bits, and they make the loss.
      PpoSampleTerms terms;
      float tdl[4], tdv = 0;
      CHECK(ppo_sample_loss(smp, kClip, kEnt, kVf, true, tdl, &tdv, &terms) == total);
      CHECK(std::equal(tdl, tdl + 4, dl));
      CHECK(tdv == dv);
      CHECK(terms.ratio == std::exp(terms.log_ratio));
      CHECK(terms.ratio == doctest::Approx(std::exp(-c.logp_shift)));
      CHECK(total == doctest::Approx(terms.policy_loss - kEnt * terms.entropy +
                                     0.5f * kVf * terms.value_sq));
      const float r = terms.ratio, rc = std::clamp(r, 1 - kClip, 1 + kClip);
      CHECK(terms.policy_loss == std::max(-c.adv * r, -c.adv * rc));
      const float vc = c.old_value + std::clamp(c.value - c.old_value, -kClip, kClip);
      CHECK(terms.value_sq == doctest::Approx(std::max((c.value - c.ret) * (c.value - c.ret),
                                                       (vc - c.ret) * (vc - c.ret))));
      float vsq = 0, vdv = 0;
      const float vl = ppo_value_loss(c.value, c.old_value, c.ret, kClip, kVf, false, &vdv, &vsq);
      CHECK(vl == doctest::Approx(0.5f * kVf * vsq));
      CHECK(vsq == doctest::Approx((c.value - c.ret) * (c.value - c.ret)));
    }
    auto loss = [&](const float* l, float v) {
      PpoSample q = smp;
      q.logits = l;
      q.value = v;
      return static_cast<double>(ppo_sample_loss(q, kClip, kEnt, kVf, true, scratch, &sdv));
    };
    constexpr float h = 1e-3f;
    for (int j = 0; j < 4; ++j) {
      float up[4], dn[4];
      std::copy(lg, lg + 4, up);
      std::copy(lg, lg + 4, dn);
      up[j] += h;
      dn[j] -= h;
      const double num = (loss(up, c.value) - loss(dn, c.value)) / (2 * h);
      CHECK(dl[j] == doctest::Approx(num).epsilon(0.01).scale(1.0));
    }
    const double numv = (loss(lg, c.value + h) - loss(lg, c.value - h)) / (2 * h);
    CHECK(dv == doctest::Approx(numv).epsilon(0.01).scale(1.0));
    // The clipped cases have no policy-gradient term: only the entropy's is left.
    if (c.clipped_policy) {
      PpoSample flat = smp;
      flat.adv = 0;
      float de[4], dve = 0;
      ppo_sample_loss(flat, kClip, kEnt, kVf, true, de, &dve);
      for (int j = 0; j < 4; ++j) CHECK(dl[j] == doctest::Approx(de[j]));
    }
    if (c.clipped_value) CHECK(dv == 0.0f);
  }
}

TEST_CASE("orthogonal init gives orthonormal columns scaled by the gain") {
  Mlp net({64, 16});
  Pcg32 rng = Pcg32::from(3, 4);
  net.init_orthogonal(rng, 1.0f, 2.0f);
  ConstMatMap w(net.params().data(), 64, 16);
  Mat wtw = w.transpose() * w;
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j)
      CHECK(wtw(i, j) == doctest::Approx(i == j ? 4.0 : 0.0).epsilon(1e-4).scale(1.0));
}

TEST_CASE("Adam minimises a quadratic; RunningMeanStd matches the batch statistics") {
  std::vector<float> p{5.0f, -3.0f}, g(2);
  Adam adam(2);
  for (int i = 0; i < 2000; ++i) {
    g[0] = 2 * (p[0] - 1), g[1] = 2 * (p[1] + 2);
    adam.step(p, g, 0.05f);
  }
  CHECK(p[0] == doctest::Approx(1.0).epsilon(1e-2));
  CHECK(p[1] == doctest::Approx(-2.0).epsilon(1e-2));
  RunningMeanStd rms(2);
  std::vector<float> a{1, 10, 3, 20}, b{5, 30, 7, 40};
  rms.update(a, 2);
  rms.update(b, 2);
  CHECK(rms.mean()[0] == doctest::Approx(4.0).epsilon(1e-3));
  CHECK(rms.mean()[1] == doctest::Approx(25.0).epsilon(1e-3));
  CHECK(rms.var()[0] == doctest::Approx(5.0).epsilon(1e-3));    // var of 1, 3, 5, 7
  CHECK(rms.var()[1] == doctest::Approx(125.0).epsilon(1e-3));  // var of 10 .. 40
}

TEST_CASE("PPO gives the same metrics and weights with 1 and 2 threads") {
  // Enough envs that 2 threads split both sides: the env step (DeepSea's grain) and the
  // trainer's per-env loops and GEMM chunks; 3 updates.
  constexpr int kEnvs = 2 * kTestGrain + 64;
  constexpr int64_t kSteps = 3LL * kEnvs * 8;
  for (const char* m : {"rl", "ige+rnd", "icm", "count"}) {
    CAPTURE(m);
    RunOut a = run(m, 1, 6, kSteps, kEnvs), b = run(m, 2, 6, kSteps, kEnvs);
    REQUIRE(a.history.size() == b.history.size());
    for (size_t i = 0; i < a.history.size(); ++i) {
      CHECK(a.history[i].eval_return == b.history[i].eval_return);
      CHECK(a.history[i].train_return == b.history[i].train_return);
      CHECK(a.history[i].intrinsic_mean == b.history[i].intrinsic_mean);
    }
    CHECK(a.actor == b.actor);
  }
  // Two value heads, the intrinsic return non-episodic (RND's set-up).
  auto two = [](TrainConfig& c) {
    c.ppo.intrinsic_head = true;
    c.ppo.gamma_intrinsic = 0.9;
    c.ppo.intrinsic_episodic = false;
    c.ppo.adv_coef_extrinsic = 2;
  };
  RunOut a = run("rnd", 1, 6, kSteps, kEnvs, two), b = run("rnd", 2, 6, kSteps, kEnvs, two);
  REQUIRE(a.history.size() == b.history.size());
  for (size_t i = 0; i < a.history.size(); ++i)
    CHECK(a.history[i].eval_return == b.history[i].eval_return);
  CHECK(a.actor == b.actor);
  // And the second head changes the training (not a switch that does nothing).
  RunOut one = run("rnd", 1, 6, kSteps, kEnvs);
  CHECK(one.actor != a.actor);
}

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
    std::unique_ptr<llm::RatingService> svc;
    if (method_uses_llm(method))
      svc = make_rating_service(c.llm, env.task(), scene_rules("deepsea", {}), "", false, c.seed);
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
  for (const auto& [method, heads] : {std::pair<std::string, int>{"ige", 1}, {"rl", 2}}) {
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

TEST_CASE("GAE of two value heads: a hand-worked 3-step rollout, episodic and not") {
  // One env, 3 steps; the episode ends at step 1 (row 2 is the next episode's first state).
  // values (V_e, V_i) per row, V(s_3) = (0.4, 3.0); lambda = 1, so A + V is the discounted
  // return bootstrapped from the next row's value.
  const std::vector<float> values{0.5f, 1.0f, 0.2f, 2.0f, 0.1f, 0.5f}, next{0.4f, 3.0f};
  const std::vector<uint8_t> done{0, 1, 0};
  const std::vector<float> rew_e{0, 1, 0}, rew_i{0.5f, 0.25f, 1.0f};
  GaeRollout r{3, 1, 2, values, next, done};
  std::vector<float> adv(3), ret(6, -9.0f);
  // Extrinsic, gamma 0.9, cut at the episode's end: returns 0.9 * 1, 1, 0.9 * 0.4.
  gae(r, 0, rew_e, 0.9f, 1.0f, true, 0, 1, adv, ret);
  CHECK(ret[0] == doctest::Approx(0.9));
  CHECK(ret[2] == doctest::Approx(1.0));
  CHECK(ret[4] == doctest::Approx(0.36));
  CHECK(adv[0] == doctest::Approx(0.4));
  CHECK(adv[1] == doctest::Approx(0.8));
  CHECK(adv[2] == doctest::Approx(0.26));
  CHECK(ret[1] == -9.0f);  // the other head's column is left alone
  // Intrinsic, gamma 0.5, non-episodic: step 1 goes on into the next episode's first state.
  // Returns: 1 + 0.5 * 3 = 2.5; 0.25 + 0.5 * 2.5 = 1.5; 0.5 + 0.5 * 1.5 = 1.25.
  gae(r, 1, rew_i, 0.5f, 1.0f, false, 0, 1, adv, ret);
  CHECK(ret[5] == doctest::Approx(2.5));
  CHECK(ret[3] == doctest::Approx(1.5));
  CHECK(ret[1] == doctest::Approx(1.25));
  CHECK(adv[0] == doctest::Approx(0.25));
  CHECK(adv[1] == doctest::Approx(-0.5));
  CHECK(adv[2] == doctest::Approx(2.0));
  // Episodic: step 1's return is its reward alone (0.25), step 0's 0.5 + 0.5 * 0.25.
  gae(r, 1, rew_i, 0.5f, 1.0f, true, 0, 1, adv, ret);
  CHECK(ret[3] == doctest::Approx(0.25));
  CHECK(ret[1] == doctest::Approx(0.625));
  CHECK(adv[0] == doctest::Approx(-0.375));
  // lambda < 1 mixes in the value estimates: A_2 = delta_2, A_1 = delta_1 + 0.5 * 0.8 * A_2.
  gae(r, 1, rew_i, 0.5f, 0.8f, false, 0, 1, adv, ret);
  CHECK(adv[2] == doctest::Approx(2.0));
  CHECK(adv[1] == doctest::Approx(-1.5 + 0.4 * 2.0));
}

TEST_CASE("PPO solves DeepSea 6 with extrinsic reward alone") {
  RunOut o = run("rl", 2, 6, 120000);
  CHECK(o.history.back().eval_return == doctest::Approx(1.0));
}

TEST_CASE("IGE-LLM with the rules rater solves DeepSea 20, where plain RL does not") {
  RunOut ige = run("ige", 2, 20, 300000);
  CHECK(ige.history.back().eval_return == doctest::Approx(1.0));
  // One query per visited decision state (x <= y < 19), never more.
  CHECK(ige.history.back().llm_queries > 0);
  CHECK(ige.history.back().llm_queries == ige.history.back().dict_size);
  CHECK(ige.history.back().llm_queries <= 20 * 19 / 2);
  RunOut rl = run("rl", 2, 20, 300000);
  CHECK(rl.history.back().eval_return == doctest::Approx(0.0));
}

TEST_CASE("w_i decays linearly to 0 over the decay fraction") {
  Executor exec(1);
  TrainConfig c = small_config(16, 16 * 8 * 10);
  c.intrinsic.method = "ige";
  c.intrinsic.decay_fraction = 0.5;
  c.evals = 10;
  auto env = make_env("deepsea", {{"size", "5"}}, 16, exec);
  auto svc = make_rating_service(c.llm, env->task(), scene_rules("deepsea", {}), "", false, 1);
  PpoTrainer t(*env, nullptr, c, exec, make_modules(c, 4, 2, svc.get()), svc.get());
  t.train({});
  const auto& h = t.history();
  REQUIRE(h.size() == 10);
  CHECK(h[0].w_i == doctest::Approx(1.0));        // first rollout at progress 0
  CHECK(h[2].w_i == doctest::Approx(1.0 - 0.4));  // third rollout at progress 0.2
  CHECK(h[5].w_i == doctest::Approx(0.0));        // from progress 0.5 on
}

TEST_CASE("decay all: every intrinsic weight falls with w_i; ige: count keeps its scale") {
  auto run_count = [](const std::string& decay) {
    Executor exec(1);
    TrainConfig c = small_config(16, 16 * 8 * 10);
    c.intrinsic.method = "count";
    c.intrinsic.decay = decay;
    c.intrinsic.decay_fraction = 0.5;
    c.evals = 10;
    auto env = make_env("deepsea", {{"size", "5"}}, 16, exec);
    PpoTrainer t(*env, nullptr, c, exec, make_modules(c, 4, 2, nullptr));
    t.train({});
    auto p = t.model().actor.params();
    return std::make_pair(t.history(), std::vector<float>(p.begin(), p.end()));
  };
  auto [all, all_actor] = run_count("all");
  auto [ige, ige_actor] = run_count("ige");
  REQUIRE(all.size() == 10);
  CHECK(all[2].w_i == doctest::Approx(0.6));
  CHECK(all[5].w_i == doctest::Approx(0.0));
  CHECK(ige[2].w_i == 0.0);  // no decaying module: the metric is 0
  CHECK(all_actor != ige_actor);
  TrainConfig bad;
  bad.intrinsic.decay = "count";
  CHECK_THROWS_AS(validate(bad), UsageError);
}

TEST_CASE("RND: warm-up rollouts fit the normaliser only; the predictor trains on a share") {
  const int steps = 2, envs = 32, d = 3, rows = steps * envs;
  std::vector<float> obs(static_cast<size_t>(rows) * d), next(obs.size());
  Pcg32 g = Pcg32::from(3, 3);
  for (float& x : obs) x = static_cast<float>(g.normal());
  for (float& x : next) x = static_cast<float>(g.normal());
  std::vector<int32_t> act(static_cast<size_t>(rows), 0);
  std::vector<uint8_t> done(static_cast<size_t>(rows), 0);
  RolloutView v{steps, envs, d, 2, obs, next, act, done};
  Executor exec(1);
  auto bonus = [&](IntrinsicModule& m) {
    std::vector<float> b(static_cast<size_t>(rows), -1.0f);
    m.on_rollout(v, exec, b);
    return b;
  };
  IntrinsicConfig ic;  // the defaults: warm-up 1 rollout, proportion 0.25
  REQUIRE(ic.rnd_warmup_rollouts == 1);
  auto a = make_rnd(1.0, ic, d, envs, 0.99, 64, 5), b = make_rnd(1.0, ic, d, envs, 0.99, 64, 5);
  std::vector<float> a0 = bonus(*a);
  CHECK(std::all_of(a0.begin(), a0.end(), [](float x) { return x == 0.0f; }));
  Pcg32 r = Pcg32::from(4, 4);
  a->update(v, exec, r, 0);  // after a warm-up rollout: no training
  bonus(*b);
  std::vector<float> a1 = bonus(*a), b1 = bonus(*b);
  CHECK(a1 == b1);
  CHECK(std::any_of(a1.begin(), a1.end(), [](float x) { return x > 0.0f; }));
  // The share: a proportion so small that no sample is drawn leaves the predictor as it was;
  // 0.25 and 1 train it on different samples.
  auto after_update = [&](double proportion) {
    IntrinsicConfig c;
    c.rnd_warmup_rollouts = 0;
    c.rnd_update_proportion = proportion;
    auto m = make_rnd(1.0, c, d, envs, 0.99, 64, 5);
    bonus(*m);
    Pcg32 rr = Pcg32::from(4, 4);
    m->update(v, exec, rr, 0);
    return bonus(*m);
  };
  IntrinsicConfig none;
  none.rnd_warmup_rollouts = 0;
  auto untrained = make_rnd(1.0, none, d, envs, 0.99, 64, 5);
  bonus(*untrained);
  CHECK(after_update(1e-12) == bonus(*untrained));
  CHECK(after_update(0.25) != after_update(1.0));
  CHECK(after_update(0.25) != after_update(1e-12));
}

TEST_CASE("sampled evaluation: draws from the softmax, the same with 1 or 2 threads") {
  // All-zero weights: uniform logits. Greedy takes action 0 in every state (first maximum), so
  // every episode is the same one (all won or all lost); sampling moves at random and reaches
  // DeepSea 4's goal in a share of the episodes near 1/2^3 (right in every row after the first).
  std::vector<EvalResult> sampled;
  for (int threads : {1, 2}) {
    Executor exec(threads);
    auto env = make_env("deepsea", {{"size", "4"}}, 512, exec);
    ActorCritic ac(static_cast<int>(env->obs_dim()), 2, {8}, false, 5);
    std::fill(ac.actor.params().begin(), ac.actor.params().end(), 0.0f);
    EvalResult g = evaluate_greedy(ac, *env, 7, exec, 64);
    CHECK((g.success == 0.0 || g.success == 1.0));
    sampled.push_back(evaluate_sampled(ac, *env, 7, exec, 64));
  }
  CHECK(sampled[0].success == sampled[1].success);
  CHECK(sampled[0].mean_return == sampled[1].mean_return);
  CHECK(sampled[0].episodes == 512);
  CHECK(sampled[0].success > 0.02);
  CHECK(sampled[0].success < 0.4);
}

TEST_CASE("count bonus is 1/sqrt(N(s')) over the visited states, final ones included") {
  // 2 steps x 2 envs of 2-value observations; row 3's s' is an episode's final state, the same
  // state as row 0's s'.
  const std::vector<float> obs(8, 0.0f);
  const std::vector<float> next{0.25f, 1.0f, 0.5f, 0.5f, 0.5f, 0.5f, 0.25f, 1.0f};
  const std::vector<int32_t> act(4, 0);
  const std::vector<uint8_t> done{0, 0, 0, 1};
  const RolloutView view{2, 2, 2, 2, obs, next, act, done};
  Executor exec(1);
  IntrinsicConfig ic;
  auto m = make_count(1.0, ic, 2, 1);
  CHECK(m->needs_obs());
  std::vector<float> out(4);
  m->on_rollout(view, exec, out);
  CHECK(out[0] == doctest::Approx(1.0));
  CHECK(out[1] == doctest::Approx(1.0));
  CHECK(out[2] == doctest::Approx(1.0 / std::sqrt(2.0)));
  CHECK(out[3] == doctest::Approx(1.0 / std::sqrt(2.0)));  // the final state is counted
  m->on_rollout(view, exec, out);                          // counts persist across rollouts
  CHECK(out[0] == doctest::Approx(1.0 / std::sqrt(3.0)));
  CHECK(out[2] == doctest::Approx(1.0 / std::sqrt(4.0)));
  // SimHash: states on one side of every hyperplane share a code; a state's code is fixed.
  ic.count_hash = "simhash";
  ic.count_bits = 16;
  auto sh = make_count(1.0, ic, 2, 1);
  const std::vector<float> near{0.25f, 1.0f, 0.2501f, 1.0f, -0.5f, -0.5f, 0.25f, 1.0f};
  sh->on_rollout(RolloutView{2, 2, 2, 2, obs, near, act, done}, exec, out);
  CHECK(out[0] == doctest::Approx(1.0));
  CHECK(out[1] == doctest::Approx(1.0 / std::sqrt(2.0)));  // 0.1 mm away: the same code
  CHECK(out[2] == doctest::Approx(1.0));                   // the opposite direction: another
  CHECK(out[3] == doctest::Approx(1.0 / std::sqrt(3.0)));
}

TEST_CASE("RND and ICM bonuses fall on transitions they were trained on") {
  IntrinsicConfig ic;
  ic.rnd_warmup_rollouts = 0;  // the first rollout's bonus is the reference
  const int steps = 4, envs = 64, d = 4, rows = steps * envs;
  std::vector<float> obs(static_cast<size_t>(rows) * d), next(obs.size());
  std::vector<int32_t> act(static_cast<size_t>(rows));
  std::vector<uint8_t> done(static_cast<size_t>(rows), 0);
  Pcg32 rng = Pcg32::from(1, 1);
  for (int r = 0; r < rows; ++r) {
    int x = static_cast<int>(rng.below(8)), y = static_cast<int>(rng.below(8));
    int a = static_cast<int>(rng.below(2));
    float o[4] = {x / 7.0f, y / 7.0f, 1, 1},
          n[4] = {std::min(7, x + a) / 7.0f, std::min(7, y + 1) / 7.0f, 1, 1};
    std::copy(o, o + 4, obs.begin() + r * d);
    std::copy(n, n + 4, next.begin() + r * d);
    act[static_cast<size_t>(r)] = a;
  }
  RolloutView v{steps, envs, d, 2, obs, next, act, done};
  Executor exec(2);
  for (int which = 0; which < 2; ++which) {
    auto m = which == 0 ? make_rnd(1.0, ic, d, envs, 0.99, 64, 5) : make_icm(1.0, ic, d, 2, 64, 5);
    CAPTURE(m->name());
    std::vector<float> b0(static_cast<size_t>(rows)), b1(static_cast<size_t>(rows));
    m->on_rollout(v, exec, b0);
    Pcg32 r2 = Pcg32::from(2, 2);
    for (int e = 0; e < 200; ++e) m->update(v, exec, r2, 0);
    m->on_rollout(v, exec, b1);
    double s0 = 0, s1 = 0;
    for (int r = 0; r < rows; ++r)
      s0 += b0[static_cast<size_t>(r)], s1 += b1[static_cast<size_t>(r)];
    CHECK(s1 < 0.5 * s0);
  }
}

TEST_CASE("checkpoints round-trip and CheckpointPolicy checks the env") {
  Executor exec(1);
  TrainConfig c = small_config(16, 16 * 8 * 4);
  auto env = make_env("deepsea", {{"size", "6"}}, 16, exec);
  PpoTrainer t(*env, nullptr, c, exec, {});
  t.train({});
  std::string dir = tmp_dir("ckpt");
  save_checkpoint(dir, t.model(),
                  {"deepsea", "paper", {"down", "down-right"}, t.env_steps(), "rl"});
  CHECK(fs::exists(fs::path(dir) / "checkpoint" / "policy.json"));
  CHECK_FALSE(fs::exists(fs::path(dir) / "checkpoint" / "policy.json.tmp"));
  CheckpointPolicy p = CheckpointPolicy::load(dir);
  p.check_env(*env);
  std::vector<int32_t> a(16), b(16);
  p.act(env->observations(), 16, a);
  // The same as the trainer's own greedy forward.
  std::vector<float> norm(16 * 4), logits(32), vals(16);
  t.model().normalize(env->observations(), 16, norm);
  ForwardWork w;
  forward_batch(t.model(), norm, 16, 8, exec, w, logits, vals);
  greedy_actions(logits, 16, 2, b);
  CHECK(a == b);
  // Sampling: row i draws one uniform from its own stream through the softmax of its logits.
  std::vector<Pcg32> rngs, copy;
  for (uint64_t i = 0; i < 16; ++i) rngs.push_back(Pcg32::from(5, i));
  copy = rngs;
  p.sample(env->observations(), 16, rngs, a);
  for (size_t i = 0; i < 16; ++i) {
    float logp = 0;
    CHECK(a[i] == sample_softmax(logits.data() + 2 * i, 2, copy[i].uniform(), &logp));
    CHECK(rngs[i].state == copy[i].state);
  }
  auto bsuite = make_env("deepsea", {{"variant", "bsuite"}, {"size", "6"}}, 1, exec);
  CHECK_THROWS_AS(p.check_env(*bsuite), UsageError);
  CHECK_THROWS_AS(p.check_env(*bsuite, true), UsageError);  // 36 observation values, not 4
  // Another variant with the same spaces (as a ROMAN case is): refused unless asked for.
  std::string other = tmp_dir("ckpt-other");
  save_checkpoint(other, t.model(), {"deepsea", "other", {"down", "down-right"}, 0, "rl"});
  CheckpointPolicy q = CheckpointPolicy::load(other);
  CHECK_THROWS_AS(q.check_env(*env), UsageError);
  q.check_env(*env, true);
  CHECK_THROWS_AS(CheckpointPolicy::load(tmp_dir("empty")), UsageError);
  // A format field of another type is "not a checkpoint", not a JSON type error.
  CHECK_THROWS_AS(parse_checkpoint(R"({"format": 1})", "x"), UsageError);
  CHECK_THROWS_AS(parse_checkpoint(R"([1])", "x"), UsageError);
  // A critic with two value heads round-trips with both.
  TrainConfig c2 = c;
  c2.intrinsic.method = "count";
  c2.ppo.intrinsic_head = true;
  PpoTrainer t2(*env, nullptr, c2, exec, make_modules(c2, 4, 2, nullptr));
  t2.train({});
  std::string two = tmp_dir("ckpt-two");
  save_checkpoint(two, t2.model(), {"deepsea", "paper", {"down", "down-right"}, 0, "count"});
  ActorCritic back = load_checkpoint(two, nullptr);
  CHECK(back.value_heads == 2);
  CHECK(back.critic.sizes().back() == 2);
  auto pc = t2.model().critic.params();
  auto bc = back.critic.params();
  CHECK(std::vector<float>(pc.begin(), pc.end()) == std::vector<float>(bc.begin(), bc.end()));
}

TEST_CASE("config: JSON round trip, unknown keys and bad values are rejected") {
  TrainConfig c;
  c.ppo.lr = 0.01;
  c.intrinsic.method = "ige+icm";
  TrainConfig d;
  from_json(to_json(c), d);
  CHECK(to_json(d) == to_json(c));
  CHECK_THROWS_AS(from_json(nlohmann::json{{"ppo", {{"learning_rate", 1}}}}, d), UsageError);
  TrainConfig bad;
  bad.intrinsic.method = "magic";
  CHECK_THROWS_AS(validate(bad), UsageError);
  bad = TrainConfig{};
  bad.intrinsic.lambda_ige = -1;
  CHECK_THROWS_AS(validate(bad), UsageError);
  bad = TrainConfig{};
  bad.env_steps = 0;
  CHECK_THROWS_AS(validate(bad), UsageError);
  bad = TrainConfig{};
  bad.ppo.intrinsic_head = true;  // with rl the second head learns a return of 0
  validate(bad);
  bad.ppo.gamma_intrinsic = 1.5;
  CHECK_THROWS_AS(validate(bad), UsageError);
}

TEST_CASE("config: numbers outside a field's type are refused, whole numbers as 1e6 taken") {
  TrainConfig c;
  // Found by tests/fuzz/fuzz_config.cpp: get<int> on 1e48 was undefined behaviour.
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"eval_envs": 1e48})"), c), UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"evals": 4294967296})"), c), UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"seed": -1})"), c), UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"ppo": {"hidden": [32.5]}})"), c),
                  UsageError);
  CHECK_THROWS_AS(from_json(nlohmann::json::parse(R"({"ppo": {"num_envs": 2.5}})"), c), UsageError);
  from_json(nlohmann::json::parse(R"({"env_steps": 1e6, "ppo": {"hidden": [32.0, 16]}})"), c);
  CHECK(c.env_steps == 1000000);
  CHECK(c.ppo.hidden == std::vector<int>{32, 16});
}

TEST_CASE("config: every field declared once; each round-trips through JSON on its own") {
  std::set<std::string> paths, flags;
  const TrainConfig base;
  const nlohmann::json j = to_json(base);
  size_t leaves = 0;
  for (auto it = j.begin(); it != j.end(); ++it) leaves += it->is_object() ? it->size() : 1;
  CHECK(leaves == config_fields().size());  // to_json writes exactly the table
  for (const ConfigField& f : config_fields()) {
    CAPTURE(f.key);
    CHECK(paths.insert(f.section + "." + f.key).second);
    if (!f.flag.empty()) {
      CHECK(flags.insert(f.flag).second);
      CHECK_FALSE(f.help.empty());
    }
    // Change this one field (a value of its own type, unlike the default), write, read back.
    nlohmann::json v = f.get(base);
    if (v.is_boolean())
      v = !v.get<bool>();
    else if (v.is_number_float())
      v = v.get<double>() + 0.25;
    else if (v.is_number_integer())
      v = v.get<int64_t>() + 3;
    else if (v.is_string())
      v = v.get<std::string>() + "x";
    else if (v.is_array())
      v = std::vector<int>{7, 5};
    TrainConfig c;
    f.set(c, v);
    CHECK(f.get(c) == v);
    TrainConfig d;
    from_json(to_json(c), d);
    CHECK(f.get(d) == v);
    CHECK(to_json(d) == to_json(c));
    // A value of the wrong type is refused, naming the key.
    nlohmann::json wrong = nlohmann::json::object();
    (f.section.empty() ? wrong[f.key] : wrong[f.section][f.key]) =
        v.is_string() ? nlohmann::json(3) : nlohmann::json("three");
    TrainConfig e;
    CHECK_THROWS_WITH_AS(from_json(wrong, e), doctest::Contains(f.key.c_str()), UsageError);
  }
}

TEST_CASE("config: a run written before llm.error_model read as it was trained (flip)") {
  nlohmann::json old = to_json(TrainConfig{});
  old["llm"].erase("error_model");
  old["llm"].erase("jitter");
  old["llm"]["error_rate"] = 0.2;
  nlohmann::json up = upgrade_run_config(old);
  CHECK(up["llm"]["error_model"] == "flip");
  CHECK(up["llm"]["jitter"] == 0.0);
  old["llm"]["error_rate"] = 0.0;  // no errors: the model does not matter, today's default
  CHECK(upgrade_run_config(old) == to_json(TrainConfig{}));
  CHECK_THROWS_AS(upgrade_run_config(nlohmann::json{{"ppo", {{"bogus", 1}}}}), UsageError);
}

TEST_CASE("config: a run written before staggered starts read as unstaggered") {
  TrainConfig c;
  c.ppo.stagger_steps = -1;  // DeepSea's default today
  nlohmann::json old = to_json(c);
  old["ppo"].erase("stagger_steps");
  CHECK(upgrade_run_config(old)["ppo"]["stagger_steps"] == 0);
  CHECK(upgrade_run_config(to_json(c))["ppo"]["stagger_steps"] == -1);
}

TEST_CASE("config: a run written before llm.temperature asked at temperature 0") {
  nlohmann::json old = to_json(TrainConfig{});
  CHECK(old["llm"]["temperature"] == 0.7);  // today's default
  old["llm"].erase("temperature");
  CHECK(upgrade_run_config(old) == to_json(TrainConfig{}));  // rules: never read, kept
  old["llm"]["backend"] = "openai";
  CHECK(upgrade_run_config(old)["llm"]["temperature"] == 0.0);
  TrainConfig bad;
  bad.llm.temperature = 2.5;
  CHECK_THROWS_WITH_AS(validate(bad), doctest::Contains("--llm-temperature"), UsageError);
}

TEST_CASE("IGE-LLM bonus is D(s_t, a_t) for the action taken in the state it was taken in") {
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "128"}}, 4, exec);
  env->reset(1);
  LlmConfig lc;
  auto svc = make_rating_service(lc, env->task(), scene_rules("deepsea", {}), "", false, 1);
  auto m = make_ige(1.0, *svc, 4);
  std::vector<int32_t> act{0, 1, 0, 1};
  // t = 0: all at (0, 0), on the diagonal: down-right (1) is rated 1, down (0) is rated 0.
  // t = 1: envs 0, 2 went down (off the diagonal: both 0); envs 1, 3 are at (1, 1).
  const float want[2][4] = {{0, 1, 0, 1}, {0, 1, 0, 1}};
  for (int t = 0; t < 2; ++t) {
    std::vector<uint64_t> keys(4);
    env->capability<StateKeys>()->state_keys(keys);
    std::vector<float> out(4);
    m->on_step(StepView{*env, t, keys, act}, exec, out);
    for (int i = 0; i < 4; ++i) CHECK(out[static_cast<size_t>(i)] == want[t][i]);
    env->step(act);
  }
}

TEST_CASE("bsuite DeepSea: a rating of \"left\"/\"right\" goes to the index that makes that move") {
  // bsuite's per-cell mapping (--randomize-actions true) makes index 1 "right" in some cells only:
  // the bonus of an action index is the rating of the move it made in its cell, and the LLM
  // policy plays the index of the move it rates best.
  Executor exec(1);
  const int n = 12, envs = 16;
  SceneArgs args{{"size", std::to_string(n)}, {"variant", "bsuite"}};
  auto env = make_env("deepsea", args, envs, exec);
  const auto* ds = dynamic_cast<const deepsea::DeepSeaEnv*>(env.get());
  REQUIRE(ds != nullptr);
  REQUIRE(env->capability<NamedActions>() != nullptr);
  REQUIRE(env->task().action_names == std::vector<std::string>{"left", "right"});
  env->reset(3);
  LlmConfig lc;
  auto svc = make_rating_service(lc, env->task(), scene_rules("deepsea", {}), "", false, 1);
  auto m = make_ige(1.0, *svc, envs);
  Pcg32 rng = Pcg32::from(5, 0);
  int right_is_0 = 0, checked = 0, nonzero = 0;
  for (int t = 0; t < n; ++t) {
    std::vector<int32_t> act(envs), named(static_cast<size_t>(envs) * 2);
    std::vector<uint64_t> keys(envs);
    env->capability<StateKeys>()->state_keys(keys);
    env->capability<NamedActions>()->named_actions(named);
    std::vector<float> want(envs);
    for (int i = 0; i < envs; ++i) {
      const comp::GridPosition p = ds->positions()[static_cast<size_t>(i)];
      const int right = ds->cell(p.row, p.col).right_action;
      CHECK(named[2 * static_cast<size_t>(i)] == 1 - right);
      CHECK(named[2 * static_cast<size_t>(i) + 1] == right);
      right_is_0 += right == 0;
      // Envs 0..7 play the move to the right, the others at random.
      act[static_cast<size_t>(i)] = i < 8 ? right : static_cast<int32_t>(rng.below(2));
      const llm::RuleAnswer r = scene_rules("deepsea", args)(
          env->capability<StateTexts>()->state_text(i), env->task().action_names);
      want[static_cast<size_t>(i)] = r.ratings[act[static_cast<size_t>(i)] == right ? 1 : 0];
    }
    std::vector<float> out(envs);
    m->on_step(StepView{*env, t, keys, act}, exec, out);
    for (int i = 0; i < envs; ++i) {
      CHECK(out[static_cast<size_t>(i)] == want[static_cast<size_t>(i)]);
      nonzero += out[static_cast<size_t>(i)] > 0;
      ++checked;
    }
    env->step(act);
  }
  CHECK(right_is_0 > 0);  // the mapping was exercised
  CHECK(nonzero > 8 * n / 2);
  // The error-free rater's argmax walks the diagonal: every episode reaches the goal.
  auto eval = make_env("deepsea", args, 8, exec);
  EvalResult e = evaluate_llm_argmax(*eval, *svc, 7, exec);
  CHECK(e.success == 1.0);
}

TEST_CASE("staggered starts spread DeepSea's envs over its rows, the same on 1 or 2 threads") {
  // After one 8-step update, the rows the 64 envs are in: one row for all without staggering
  // (every episode lasts N - 1 steps), many with it.
  auto rows_after = [](int stagger, int threads) {
    Executor exec(threads);
    TrainConfig c = small_config(64, 64 * 8);
    c.ppo.stagger_steps = stagger;
    c.threads = threads;
    deepsea::Config dc = deepsea::parse_config({{"size", "32"}});
    dc.grain = kTestGrain;
    deepsea::DeepSeaEnv env(dc, 64, exec);
    PpoTrainer t(env, nullptr, c, exec, {});
    t.train({});
    std::vector<int> rows;
    for (const auto& p : env.positions()) rows.push_back(p.row);
    return rows;
  };
  auto distinct = [](const std::vector<int>& v) {
    return std::set<int>(v.begin(), v.end()).size();
  };
  CHECK(distinct(rows_after(0, 1)) == 1);
  const auto one = rows_after(-1, 1);  // -1: the task's longest episode, 31 steps
  CHECK(distinct(one) >= 16);
  CHECK(*std::max_element(one.begin(), one.end()) <= 30);
  CHECK(one == rows_after(-1, 2));
  CHECK(one != rows_after(5, 1));
  TrainConfig bad;
  bad.ppo.stagger_steps = -2;
  CHECK_THROWS_AS(validate(bad), UsageError);
}

namespace {

// A run's UpdateStats (on_update_stats, if set), weights (actor then critic) and metrics.
struct StatsRun {
  std::vector<UpdateStats> stats;
  std::vector<float> weights;
  std::vector<MetricsRow> history;
  std::string saved;  // save_state at the boundary asked for
};

// 4 updates on DeepSea 6 (`variant`: "" or bsuite's one-hot rows) with staggered starts, enough
// envs that 2 threads split the env step and the gradient chunks. `resume`: load_state it first;
// `save_at` > 0: save_state at that boundary into StatsRun::saved.
StatsRun stats_run(int threads, bool hook, const std::string& method = "count",
                   const std::string& variant = "", int64_t save_at = 0,
                   const std::string& resume = "",
                   const std::function<void(TrainConfig&)>& tweak = {}) {
  Executor exec(threads);
  TrainConfig c = small_config(2 * kTestGrain + 64, 0);
  c.env_steps = 4LL * c.ppo.num_envs * c.ppo.rollout_steps;
  c.ppo.stagger_steps = -1;
  c.intrinsic.method = method;
  c.threads = threads;
  if (tweak) tweak(c);
  SceneArgs a{{"size", "6"}};
  if (!variant.empty()) a["variant"] = variant;
  deepsea::Config dc = deepsea::parse_config(a);
  dc.grain = kTestGrain;
  deepsea::DeepSeaEnv env(dc, c.ppo.num_envs, exec);
  auto eval = make_env("deepsea", a, c.eval_envs, exec);
  std::unique_ptr<llm::RatingService> svc;
  if (method_uses_llm(method))
    svc = make_rating_service(c.llm, env.task(), scene_rules("deepsea", {}), "", false, c.seed);
  PpoTrainer t(env, eval.get(), c, exec,
               make_modules(c, static_cast<int>(env.obs_dim()), env.action_space().n, svc.get()),
               svc.get());
  if (!resume.empty()) {
    ByteReader r(resume, "resume");
    t.load_state(r);
  }
  StatsRun o;
  PpoTrainer::Hooks h;
  if (hook) h.on_update_stats = [&](const UpdateStats& s) { o.stats.push_back(s); };
  if (save_at > 0)
    h.on_boundary = [&](int64_t u) {
      if (u != save_at) return;
      ByteWriter w;
      t.save_state(w);
      o.saved = w.data();
    };
  t.train(h);
  o.weights.assign(t.model().actor.params().begin(), t.model().actor.params().end());
  o.weights.insert(o.weights.end(), t.model().critic.params().begin(),
                   t.model().critic.params().end());
  o.history = t.history();
  return o;
}

// Every field's bits but sps (a wall time).
std::vector<uint64_t> stats_bits(const UpdateStats& s) {
  std::vector<uint64_t> b{static_cast<uint64_t>(s.update), static_cast<uint64_t>(s.env_steps),
                          static_cast<uint64_t>(s.episodes)};
  for (double d :
       {s.policy_loss, s.value_loss, s.value_loss_intrinsic, s.entropy, s.approx_kl,
        s.clip_fraction, s.explained_variance, s.learning_rate, s.episode_return, s.episode_length})
    b.push_back(std::bit_cast<uint64_t>(d));
  return b;
}
std::vector<std::vector<uint64_t>> stats_bits(const std::vector<UpdateStats>& v) {
  std::vector<std::vector<uint64_t>> b;
  for (const auto& s : v) b.push_back(stats_bits(s));
  return b;
}

auto two_heads = [](TrainConfig& c) {
  c.ppo.intrinsic_head = true;
  c.ppo.gamma_intrinsic = 0.9;
  c.ppo.intrinsic_episodic = false;
};

}  // namespace

TEST_CASE("update stats: one per update after on_update, in range, the annealed learning rate") {
  for (const auto& [method, heads] : {std::pair<std::string, int>{"count", 1}, {"rnd", 2}}) {
    CAPTURE(method);
    Executor exec(1);
    TrainConfig c = small_config(64, 4LL * 64 * 8);
    c.ppo.stagger_steps = -1;
    c.intrinsic.method = method;
    if (heads == 2) two_heads(c);
    auto env = make_env("deepsea", {{"size", "6"}}, 64, exec);
    PpoTrainer t(*env, nullptr, c, exec, make_modules(c, 2, 2, nullptr));
    std::vector<UpdateStats> st;
    std::string order;
    PpoTrainer::Hooks h;
    h.on_update = [&](int64_t, int64_t) { order += 'u'; };
    h.on_update_stats = [&](const UpdateStats& s) {
      order += 's';
      st.push_back(s);
    };
    h.on_eval = [&](const MetricsRow&) { order += 'e'; };
    t.train(h);
    CHECK(order == "ususeuseuse");  // evals after updates 2, 3 and 4
    REQUIRE(st.size() == 4);
    const int64_t per = 64 * 8;
    double ret_sum = 0;
    int64_t eps = 0;
    size_t row = 0;
    for (size_t i = 0; i < st.size(); ++i) {
      const UpdateStats& s = st[i];
      CAPTURE(i);
      CHECK(s.update == static_cast<int64_t>(i) + 1);
      CHECK(s.env_steps == per * s.update);
      for (double d : {s.policy_loss, s.value_loss, s.entropy, s.approx_kl, s.clip_fraction,
                       s.explained_variance, s.learning_rate, s.sps})
        CHECK(std::isfinite(d));
      CHECK(std::isnan(s.value_loss_intrinsic) == (heads == 1));
      if (heads == 2) CHECK(s.value_loss_intrinsic >= 0);
      CHECK(s.value_loss >= 0);
      CHECK(s.clip_fraction >= 0);
      CHECK(s.clip_fraction <= 1);
      CHECK(s.approx_kl >= -1e-7);  // >= 0 but for the float r's rounding
      CHECK(s.entropy >= 0);
      CHECK(s.entropy <= std::log(2.0) + 1e-6);
      CHECK(s.explained_variance <= 1);
      CHECK(s.sps > 0);
      const float lr = static_cast<float>(c.ppo.lr * (1.0 - static_cast<double>(i) / 4.0));
      CHECK(s.learning_rate == static_cast<double>(lr));
      // Every DeepSea episode lasts N - 1 steps, those begun in the staggered steps before
      // training (and in an earlier rollout) too; 8 steps of 64 envs end at least 64 of them.
      CHECK(s.episodes >= 64);
      CHECK(s.episode_length == 5.0);
      CHECK(std::isfinite(s.episode_return));
      // The rows' train_return: these episodes' mean over the updates since the last evaluation.
      ret_sum += s.episode_return * static_cast<double>(s.episodes);
      eps += s.episodes;
      if (row < t.history().size() && t.history()[row].env_steps == s.env_steps) {
        CHECK(t.history()[row].train_return == doctest::Approx(ret_sum / static_cast<double>(eps)));
        ret_sum = 0, eps = 0, ++row;
      }
    }
    CHECK(row == t.history().size());
    CHECK(st[0].learning_rate == static_cast<double>(static_cast<float>(c.ppo.lr)));
    // The first update's first minibatch has r = 1; later ones move the policy.
    CHECK(st[0].approx_kl > 0);
    CHECK(st[0].clip_fraction < 0.5);
  }
  // No episode ends within a rollout: NaN return and length, none counted.
  Executor exec(1);
  TrainConfig c = small_config(16, 16 * 2);
  c.ppo.rollout_steps = 2;
  auto env = make_env("deepsea", {{"size", "6"}}, 16, exec);
  PpoTrainer t(*env, nullptr, c, exec, {});
  std::vector<UpdateStats> st;
  PpoTrainer::Hooks h;
  h.on_update_stats = [&](const UpdateStats& s) { st.push_back(s); };
  t.train(h);
  REQUIRE(st.size() == 1);
  CHECK(st[0].episodes == 0);
  CHECK(std::isnan(st[0].episode_return));
  CHECK(std::isnan(st[0].episode_length));
}

TEST_CASE("update stats: the same bits on 1 and 2 threads; the hook changes no weight") {
  for (const auto& [method, variant, heads] :
       {std::tuple<std::string, std::string, int>{"count", "", 1},
        {"ige", "bsuite", 1},  // one-hot rows kept as columns
        {"rnd", "", 2}}) {
    CAPTURE(method);
    CAPTURE(variant);
    const std::function<void(TrainConfig&)> tweak =
        heads == 2 ? std::function<void(TrainConfig&)>(two_heads) : nullptr;
    const StatsRun a = stats_run(1, true, method, variant, 0, "", tweak),
                   b = stats_run(2, true, method, variant, 0, "", tweak),
                   off = stats_run(1, false, method, variant, 0, "", tweak);
    REQUIRE(a.stats.size() == 4);
    CHECK(stats_bits(a.stats) == stats_bits(b.stats));
    CHECK(a.weights == b.weights);
    CHECK(off.stats.empty());
    CHECK(a.weights == off.weights);
    REQUIRE(a.history.size() == off.history.size());
    for (size_t i = 0; i < a.history.size(); ++i) {
      CHECK(a.history[i].train_return == off.history[i].train_return);
      CHECK(a.history[i].eval_return == off.history[i].eval_return);
      CHECK(a.history[i].intrinsic_mean == off.history[i].intrinsic_mean);
    }
  }
}

TEST_CASE("update stats: a run resumed at a boundary reports the unbroken run's") {
  // (An IGE-LLM run resumes with its dictionary file: these have none.)
  for (const auto& [method, variant, heads] :
       {std::tuple<std::string, std::string, int>{"count", "", 1},
        {"rl", "bsuite", 1},  // one-hot rows kept as columns
        {"rnd", "", 2}}) {
    CAPTURE(method);
    const std::function<void(TrainConfig&)> tweak =
        heads == 2 ? std::function<void(TrainConfig&)>(two_heads) : nullptr;
    const StatsRun whole = stats_run(1, true, method, variant, 2, "", tweak);
    REQUIRE(whole.stats.size() == 4);
    REQUIRE(!whole.saved.empty());
    const StatsRun rest = stats_run(2, true, method, variant, 0, whole.saved, tweak);
    REQUIRE(rest.stats.size() == 2);
    CHECK(rest.stats[0].update == 3);
    CHECK(stats_bits(rest.stats) ==
          stats_bits(std::vector<UpdateStats>(whole.stats.begin() + 2, whole.stats.end())));
    CHECK(rest.weights == whole.weights);
  }
  // A resume file of the format before the episode lengths (version 1) is refused.
  std::string old = stats_run(1, false, "count", "", 1).saved;
  const uint64_t v1 = 1;
  std::memcpy(old.data(), &v1, sizeof v1);
  CHECK_THROWS_WITH_AS(stats_run(1, false, "count", "", 0, old),
                       doctest::Contains("another version"), UsageError);
}
