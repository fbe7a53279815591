// Trainers: PPO's loss, determinism over thread counts, learning DeepSea, the intrinsic
// weight's decay, evaluation, staggered starts, update statistics and resumed runs.
#include <doctest/doctest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "engine/error.hpp"
#include "tests/trainers/support.hpp"
#include "trainers/learner.hpp"

using namespace ige;
using namespace ige::train;
using namespace ige::train::test;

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
  std::unique_ptr<llm::RatingService> svc = deepsea_ratings(method, c, env);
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
