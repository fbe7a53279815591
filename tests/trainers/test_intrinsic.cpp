// Trainers: the intrinsic reward modules (count, RND, ICM, IGE-LLM).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "tests/trainers/support.hpp"
#include "trainers/llm_policy.hpp"

using namespace ige;
using namespace ige::train;
using namespace ige::train::test;

TEST_CASE("RND: warm-up rollouts fit the normaliser only; the predictor trains on a share") {
  const int steps = 2, envs = 32, d = 3, rows = steps * envs;
  std::vector<float> obs(static_cast<size_t>(rows) * d), next(obs.size());
  Pcg32 g = Pcg32::from(3, 3);
  for (float& x : obs) x = static_cast<float>(g.normal());
  for (float& x : next) x = static_cast<float>(g.normal());
  std::vector<int32_t> act(static_cast<size_t>(rows), 0);
  std::vector<uint8_t> done(static_cast<size_t>(rows), 0);
  RolloutView v{steps, envs, d, 2, obs, next, act, done, {}, {}};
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

TEST_CASE("count bonus is 1/sqrt(N(s')) over the visited states, final ones included") {
  // 2 steps x 2 envs of 2-value observations; row 3's s' is an episode's final state, the same
  // state as row 0's s'.
  const std::vector<float> obs(8, 0.0f);
  const std::vector<float> next{0.25f, 1.0f, 0.5f, 0.5f, 0.5f, 0.5f, 0.25f, 1.0f};
  const std::vector<int32_t> act(4, 0);
  const std::vector<uint8_t> done{0, 0, 0, 1};
  const RolloutView view{2, 2, 2, 2, obs, next, act, done, {}, {}};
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
  sh->on_rollout(RolloutView{2, 2, 2, 2, obs, near, act, done, {}, {}}, exec, out);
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
  RolloutView v{steps, envs, d, 2, obs, next, act, done, {}, {}};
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

TEST_CASE("modules by kind: their names, which decay, where their seconds count") {
  Executor exec(1);
  TrainConfig c = small_config(16, 16 * 8 * 2);
  c.intrinsic.method = "ige+count";
  auto env = make_env("deepsea", {{"size", "5"}}, 16, exec);
  auto svc = make_rating_service(c.llm, env->task(), scene_rules("deepsea", {}), "", false, 1);
  auto mods = make_modules(c, 4, 2, svc.get());
  REQUIRE(mods.size() == 2);
  CHECK(mods[0]->kind() == IntrinsicKind::kIgeLlm);
  CHECK(mods[0]->name() == "ige");
  CHECK(mods[0]->decays());
  CHECK(mods[1]->kind() == IntrinsicKind::kCount);
  CHECK(mods[1]->name() == "count");
  CHECK_FALSE(mods[1]->decays());
  c.intrinsic.decay = "all";
  CHECK(make_modules(c, 4, 2, svc.get())[1]->decays());
  // IGE-LLM's seconds are the LLM's share, the other modules' the intrinsic share.
  for (const std::string method : {"ige", "count"}) {
    CAPTURE(method);
    c.intrinsic.method = method;
    auto s = make_rating_service(c.llm, env->task(), scene_rules("deepsea", {}), "", false, 1);
    PpoTrainer t(*env, nullptr, c, exec, make_modules(c, 4, 2, s.get()), s.get());
    t.train({});
    CHECK((method == "ige" ? t.times().llm : t.times().intrinsic) > 0.0);
    CHECK((method == "ige" ? t.times().intrinsic : t.times().llm) == 0.0);
  }
}

TEST_CASE("count, RND and ICM on one-hot rows kept as columns give the dense rows' bonuses") {
  // Rollouts of one-hot rows (a few all 0), given once as dense floats and once as columns
  // (RolloutView::hot, as the trainer gives a one-hot env's rows): the bonuses of three
  // rollouts with an update after each. Count (exact and SimHash): the same floats and the same
  // saved counts; RND and ICM: the same sums in another order.
  const int steps = 4, envs = 64, d = 300, rows = steps * envs;
  Pcg32 g = Pcg32::from(9, 2);
  std::vector<int32_t> act(static_cast<size_t>(rows));
  std::vector<uint8_t> done(static_cast<size_t>(rows), 0);
  for (auto& a : act) a = static_cast<int32_t>(g.below(2));
  struct Rollout {
    std::vector<int32_t> hot, next_hot;
    std::vector<float> obs, next;
  };
  std::vector<Rollout> rollouts(3);
  for (Rollout& r : rollouts) {
    for (auto* h : {&r.hot, &r.next_hot}) {
      h->resize(static_cast<size_t>(rows));
      // a narrow band of columns, so states repeat and the counts rise
      for (auto& k : *h) k = g.below(20) == 0 ? -1 : static_cast<int32_t>(g.below(40) * 7);
    }
    for (auto [h, x] : {std::pair{&r.hot, &r.obs}, std::pair{&r.next_hot, &r.next}}) {
      x->assign(static_cast<size_t>(rows) * d, 0.0f);
      for (int k = 0; k < rows; ++k)
        if ((*h)[static_cast<size_t>(k)] >= 0)
          (*x)[static_cast<size_t>(k) * d + static_cast<size_t>((*h)[static_cast<size_t>(k)])] =
              1.0f;
    }
  }
  IntrinsicConfig ic;
  ic.rnd_warmup_rollouts = 0;
  ic.rnd_update_proportion = 0.5;
  Executor exec(2);
  using Make = std::function<std::unique_ptr<IntrinsicModule>()>;
  IntrinsicConfig simhash = ic;
  simhash.count_hash = "simhash";
  const std::vector<std::pair<std::string, Make>> kinds = {
      {"count exact", [&] { return make_count(1.0, ic, d, 3); }},
      {"count simhash", [&] { return make_count(1.0, simhash, d, 3); }},
      {"rnd", [&] { return make_rnd(1.0, ic, d, envs, 0.99, 64, 3); }},
      {"icm", [&] { return make_icm(1.0, ic, d, 2, 64, 3); }}};
  for (const auto& [name, make] : kinds) {
    CAPTURE(name);
    auto dense = make(), hot = make();
    CHECK(hot->reads_one_hot());
    Pcg32 rd = Pcg32::from(4, 4), rh = Pcg32::from(4, 4);
    double worst = 0, largest = 0;
    for (const Rollout& r : rollouts) {
      const RolloutView vd{steps, envs, d, 2, r.obs, r.next, act, done, {}, {}};
      const RolloutView vh{steps, envs, d, 2, {}, {}, act, done, r.hot, r.next_hot};
      std::vector<float> bd(static_cast<size_t>(rows)), bh(static_cast<size_t>(rows));
      dense->on_rollout(vd, exec, bd);
      hot->on_rollout(vh, exec, bh);
      if (name.rfind("count", 0) == 0) CHECK(bd == bh);
      for (size_t k = 0; k < bd.size(); ++k) {
        worst = std::max(worst, static_cast<double>(std::abs(bd[k] - bh[k])));
        largest = std::max(largest, static_cast<double>(std::abs(bd[k])));
      }
      dense->update(vd, exec, rd, 0);
      hot->update(vh, exec, rh, 0);
    }
    if (name.rfind("count", 0) == 0) {  // the same keys: a saved state resumes on either path
      ByteWriter a, b;
      dense->save_state(a);
      hot->save_state(b);
      CHECK(a.data() == b.data());
    }
    MESSAGE(name, ": largest bonus ", largest, ", largest difference ", worst);
    CHECK(largest > 0.1);
    CHECK(worst <= 1e-4 * largest);
  }
}
