// ROMAN's success comes from the task state the episode ended in, not from its return: with the
// dense progress term a return above 0.5 no longer means the chain was done.
#include <doctest/doctest.h>

#include "scenes/roman/roman_env.hpp"

using namespace ige;
using roman::RomanEnv;

namespace {

// Runs one episode of env 0 with the oracle, except that `never` is replaced by Push; returns
// the episode's return and whether the env calls it a success.
std::pair<double, bool> episode(RomanEnv& env, int never) {
  env.reset(11);
  std::vector<int32_t> act(1);
  double ret = 0;
  for (int d = 0; d < env.max_episode_steps() + 1; ++d) {
    int a = roman::oracle_action(env.oi(0));
    act[0] = a == never ? roman::kPush : a;
    env.step(act);
    ret += env.rewards()[0];
    if (env.terminated()[0] || env.truncated()[0]) return {ret, env.is_success(0, ret)};
  }
  FAIL("the episode did not end");
  return {ret, false};
}

}  // namespace

TEST_CASE("dense reward: six of seven sub-tasks done is not a success; the whole chain is") {
  Executor exec(2);
  roman::Config cfg;
  cfg.case_id = 7;
  cfg.dense_reward = true;
  cfg.use_vision = false;  // the ground-truth rule: faster, and the task is the same
  cfg.episode_s = 60;      // the oracle needs about 40 decisions for the first six
  RomanEnv env(cfg, 1, exec);
  // Never pressing the button: six sub-tasks done, return 0.6, truncated.
  auto [ret6, ok6] = episode(env, roman::kButton);
  CAPTURE(ret6);
  REQUIRE(roman::oi_count(env.oi_after_step(0)) == 6);
  REQUIRE(ret6 > 0.5);  // what the old rule (return > 0.5) called a success
  CHECK_FALSE(ok6);
  CHECK(env.truncated()[0]);
  CHECK(env.progress(0) == doctest::Approx(6.0 / 8));  // six sub-tasks of seven, not home
  // The whole chain and the hand home: a success (1 + 7 x 0.1).
  auto [ret7, ok7] = episode(env, -1);
  CAPTURE(ret7);
  CHECK(ok7);
  CHECK(ret7 == doctest::Approx(1.7).epsilon(1e-5));
  CHECK(env.progress(0) == doctest::Approx(1.0));
}

TEST_CASE("progress: the case's sub-tasks done, on hand-made OI states") {
  comp::ObjectsOfInterest oi{};
  CHECK(roman::task_progress(oi, 7) == 0.0);
  oi.drawer_open = oi.cover_removed = oi.door_open = 1;
  CHECK(roman::task_progress(oi, 7) == doctest::Approx(3.0 / 8));  // case 7: 7 + home
  CHECK(roman::task_progress(oi, 3) == 0.0);  // case 3's are the last three: none done
  oi.rack_placed = oi.vial_in_rack = oi.rack_on_conveyor = 1;
  CHECK(roman::task_progress(oi, 3) == doctest::Approx(2.0 / 3));  // button not pressed
  oi.button_pressed = 1;
  CHECK(roman::task_progress(oi, 3) == 1.0);
  CHECK(roman::task_success(oi, 3));
  oi.home = 0;
  CHECK(roman::task_progress(oi, 7) == doctest::Approx(7.0 / 8));  // all done, hand away
  oi.home = 1;
  CHECK(roman::task_progress(oi, 7) == 1.0);
  oi.drawer_open = 0;  // case 1 needs the button only; an earlier sub-task undone is not its own
  CHECK(roman::task_progress(oi, 1) == 1.0);
  CHECK(roman::task_progress(oi, 7) == doctest::Approx(6.0 / 8));
  oi.home = 0;
  CHECK(roman::task_progress(oi, 7) == doctest::Approx(6.0 / 8));
}

TEST_CASE("sparse reward: success follows the task state, as the return does") {
  Executor exec(1);
  roman::Config cfg;
  cfg.case_id = 1;
  cfg.use_vision = false;
  cfg.episode_s = 12;
  RomanEnv env(cfg, 1, exec);
  auto [ret, ok] = episode(env, -1);  // Button: the chain done
  CHECK(ok);
  CHECK(ret == 1.0);
  auto [ret0, ok0] = episode(env, roman::kButton);  // never pressed
  CHECK_FALSE(ok0);
  CHECK(ret0 == 0.0);
}
