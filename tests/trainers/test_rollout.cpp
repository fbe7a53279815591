// Trainers: the rollout buffer and GAE.
#include <doctest/doctest.h>

#include <cstdint>
#include <vector>

#include "engine/executor.hpp"
#include "trainers/rollout.hpp"

using namespace ige;
using namespace ige::train;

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

TEST_CASE("the rollout buffer's rewards and advantages on a hand-made episode, one head and two") {
  // One env, 3 steps: step 1 hits a time limit (its bootstrap gamma V(final) = 0.9 * 0.5), step 2
  // is the next episode's first step and earns 1. One module's bonuses 1, 0.5, 0 at weight 0.2.
  Executor exec(1);
  PpoConfig ppo;
  ppo.gamma = 0.9;
  ppo.gae_lambda = 1.0;
  auto fill = [](RolloutBuffer& b) {
    const int h = b.value_heads;
    b.extrinsic_rewards = {0.0f, 0.0f, 1.0f};
    b.extrinsic_bootstrap = {0.0f, 0.45f, 0.0f};
    b.dones = {0, 1, 0};
    b.bonuses[0] = {1.0f, 0.5f, 0.0f};
    for (int t = 0; t < 3; ++t) b.values[static_cast<size_t>(t * h)] = 0.1f * (t + 1);
    b.next_values[0] = 0.4f;
  };
  const std::vector<double> weights{0.2};
  RolloutBuffer one(3, 1, 1, 2, 1, 1, false);
  CHECK(one.observations.empty());  // no module reads observations
  fill(one);
  double intrinsic_sum = 1.0;
  one.combine_rewards(weights, intrinsic_sum);
  CHECK(intrinsic_sum == doctest::Approx(1.3));  // added to what it held
  CHECK(one.rewards[0] == doctest::Approx(0.2));
  CHECK(one.rewards[1] == doctest::Approx(0.55));  // 0 + bootstrap 0.45 + 0.1
  CHECK(one.rewards[2] == doctest::Approx(1.0));
  one.compute_advantages(ppo, exec);
  // A_2 = 1 + 0.9 * 0.4 - 0.3; A_1 = 0.55 - 0.2 (the episode ends); A_0 = 0.2 + 0.9 * 0.2 - 0.1
  // + 0.9 A_1.
  CHECK(one.advantages[2] == doctest::Approx(1.06));
  CHECK(one.advantages[1] == doctest::Approx(0.35));
  CHECK(one.advantages[0] == doctest::Approx(0.595));
  CHECK(one.returns[0] == doctest::Approx(0.695));
  CHECK(one.returns[1] == doctest::Approx(0.55));
  CHECK(one.returns[2] == doctest::Approx(1.36));
  // 1 - Var(R - V) / Var(R) with R - V = A.
  CHECK(one.explained_variance() == doctest::Approx(1.0 - 0.260117 / 0.373119).epsilon(1e-4));

  // Two heads: r_e + bootstrap for the first, the bonuses (gamma_intrinsic 0.5, non-episodic,
  // V_i = 0) for the second, and the advantage 2 A_e + A_i.
  ppo.gamma_intrinsic = 0.5;
  ppo.intrinsic_episodic = false;
  ppo.adv_coef_extrinsic = 2.0;
  RolloutBuffer two(3, 1, 1, 2, 2, 1, true);
  CHECK(two.observations.size() == 3);
  fill(two);
  intrinsic_sum = 0;
  two.combine_rewards(weights, intrinsic_sum);
  CHECK(two.rewards[1] == doctest::Approx(0.45));
  CHECK(two.intrinsic_rewards[0] == doctest::Approx(0.2));
  CHECK(two.intrinsic_rewards[1] == doctest::Approx(0.1));
  two.compute_advantages(ppo, exec);
  CHECK(two.intrinsic_advantages[0] == doctest::Approx(0.25));  // 0.2 + 0.5 * 0.1
  CHECK(two.intrinsic_advantages[1] == doctest::Approx(0.1));   // runs on past the episode's end
  CHECK(two.advantages[0] == doctest::Approx(2 * 0.305 + 0.25));
  CHECK(two.advantages[1] == doctest::Approx(2 * 0.25 + 0.1));
  CHECK(two.advantages[2] == doctest::Approx(2 * 1.06));
  CHECK(two.returns[1] == doctest::Approx(0.25));  // the intrinsic head's A + V of row 0
}
