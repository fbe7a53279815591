// The ROMAN lab's two noise channels, the skills' closed loop, and the fast arm model against the
// full one.
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "scenes/roman/perception.hpp"
#include "scenes/roman/roman_env.hpp"

using namespace ige;
using roman::RomanEnv;

namespace {

// Oracle decisions on every env; returns the observations after each decision.
std::vector<std::vector<float>> run_oracle(RomanEnv& env, int decisions) {
  std::vector<int32_t> act(static_cast<size_t>(env.num_envs()));
  std::vector<std::vector<float>> obs;
  for (int d = 0; d < decisions; ++d) {
    for (int i = 0; i < env.num_envs(); ++i)
      act[static_cast<size_t>(i)] = roman::oracle_action(env.oi(i));
    env.step(act);
    obs.emplace_back(env.observations().begin(), env.observations().end());
  }
  return obs;
}

// Everything the skills and the physics hold for env i (not the observation).
std::vector<float> physical_state(const RomanEnv& env, int i) {
  std::vector<float> v;
  for (const auto& p : env.body_poses(i)) v.insert(v.end(), p.pos, p.pos + 3);
  const auto& per = env.perception(i);
  for (int o = 0; o < comp::kNumPerceived; ++o) v.insert(v.end(), per.pos[o], per.pos[o] + 3);
  v.push_back(static_cast<float>(env.skill(i).phase));
  return v;
}

// Obs indices of the 18 object-position values (after hand pos, vel and two forces).
constexpr int kPosBegin = 8, kPosEnd = 26;

}  // namespace

TEST_CASE("gating noise reaches the observation's object positions only, about sigma each") {
  Executor exec(2);
  roman::Config quiet, noisy;
  noisy.noise_cm = 2.0;
  RomanEnv a(quiet, 4, exec), b(noisy, 4, exec);
  a.reset(5);
  b.reset(5);
  auto oa = run_oracle(a, 6), ob = run_oracle(b, 6);
  // The skills and the physics never saw it: same states, same perception, same OI states.
  for (int i = 0; i < 4; ++i) {
    CHECK(physical_state(a, i) == physical_state(b, i));
    CHECK(roman::oi_count(a.oi(i)) == roman::oi_count(b.oi(i)));
  }
  double sq = 0;
  int n = 0;
  for (size_t d = 0; d < oa.size(); ++d)
    for (int i = 0; i < 4; ++i)
      for (int k = 0; k < roman::kObsDim; ++k) {
        const size_t j = static_cast<size_t>(i * roman::kObsDim + k);
        const double diff = ob[d][j] - oa[d][j];
        if (k >= kPosBegin && k < kPosEnd) {
          sq += diff * diff;
          ++n;
        } else {
          CHECK(diff == 0.0);  // hand, forces, flags, OI states, visibility: untouched
        }
      }
  const double rms = std::sqrt(sq / n);
  CHECK(rms > 0.017);  // sigma = 0.02 m, 432 draws
  CHECK(rms < 0.023);
  // Fresh at every decision: consecutive observations differ.
  CHECK(ob[4][kPosBegin] != ob[5][kPosBegin]);
}

TEST_CASE("skill noise reaches the skills' estimates only, not the observation") {
  Executor exec(2);
  roman::Config clean, noisy;
  clean.skill_noise_cm = 0;
  noisy.skill_noise_cm = 1.0;
  clean.case_id = noisy.case_id = 2;  // Push then Button: the rack and the button are in view
  RomanEnv a(clean, 4, exec), b(noisy, 4, exec);
  a.reset(9);
  b.reset(9);
  // Before anything moved: the observation holds where the camera saw each object, no noise.
  for (int i = 0; i < 4; ++i) {
    float truth[comp::kNumPerceived][3];
    b.true_positions(i, truth);
    const auto& per = b.perception(i);
    double err = 0;
    for (int o = 0; o < comp::kNumPerceived; ++o)
      for (int k = 0; k < 3; ++k) {
        if (per.visible[o]) CHECK(per.seen[o][k] == truth[o][k]);
        err += std::abs(per.pos[o][k] - truth[o][k]);
      }
    CHECK(err > 0.005);  // the estimates carry the 1 cm noise
    for (int k = 0; k < roman::kObsDim; ++k)
      CHECK(a.observations()[static_cast<size_t>(i * roman::kObsDim + k)] ==
            b.observations()[static_cast<size_t>(i * roman::kObsDim + k)]);
  }
}

TEST_CASE("the estimate of a resting object averages the camera's noise out over frames") {
  Executor exec(1);
  roman::Config cfg;
  cfg.case_id = 1;  // Button only: the door handle stays put
  cfg.skill_noise_cm = 2.0;
  RomanEnv env(cfg, 8, exec);
  env.reset(3);
  auto err = [&] {
    double s = 0;
    for (int i = 0; i < 8; ++i) {
      float truth[comp::kNumPerceived][3];
      env.true_positions(i, truth);
      const auto& p = env.perception(i).pos[roman::kPDoorHandle];
      s += std::hypot(p[0] - truth[roman::kPDoorHandle][0], p[1] - truth[roman::kPDoorHandle][1],
                      p[2] - truth[roman::kPDoorHandle][2]);
    }
    return s / 8;
  };
  const double first = err();  // one measurement: about sigma * 1.6 (3-D)
  std::vector<int32_t> act(8, roman::kButton);
  for (int d = 0; d < 3; ++d) env.step(act);  // 30 more measurements
  CHECK(env.perception(0).samples[roman::kPDoorHandle] >= 30);
  CHECK(err() < 0.5 * first);
}

TEST_CASE("closed loop: PickInsert from a 2 cm wrong vial estimate still inserts it") {
  Executor exec(2);
  roman::Config cfg;
  cfg.case_id = 3;  // PickInsert is next, the vial in view
  RomanEnv env(cfg, 20, exec);
  env.reset(21);
  // A stale estimate: 2 cm off along x and y, as if from one bad frame. The plan starts from it;
  // the camera's measurements must pull the approach back onto the vial.
  for (int i = 0; i < 20; ++i) {
    auto& per = const_cast<comp::Perception&>(env.perception(i));
    per.pos[roman::kPVial][0] += 0.02f;
    per.pos[roman::kPVial][1] -= 0.02f;
    per.samples[roman::kPVial] = 1;
  }
  std::vector<int32_t> act(20, roman::kPickInsert);
  std::vector<uint8_t> ok(20, 0);
  for (int d = 0; d < 10; ++d) {
    env.step(act);
    for (int i = 0; i < 20; ++i) ok[static_cast<size_t>(i)] |= env.oi_after_step(i).vial_in_rack;
  }
  int n = 0;
  for (auto v : ok) n += v;
  CHECK(n >= 19);
}

TEST_CASE("a vial grasped 8 mm off centre, set down on the holder's rim, is searched into it") {
  // A confident wrong estimate (64 samples, 8 mm off along y, inside the noise gate, so the
  // camera's frames barely move it): the hand grasps the vial off its
  // centre, and the vial's bottom lands on the holder's wall instead of in it. The skill feels it
  // set down short of its goal and tries again a few millimetres aside. In both arm models.
  Executor exec(2);
  for (auto arm : {roman::ArmMode::kKinematic, roman::ArmMode::kDynamic}) {
    CAPTURE(arm == roman::ArmMode::kKinematic);
    roman::Config cfg;
    cfg.case_id = 3;  // PickInsert is next, the vial in view
    cfg.arm = arm;
    constexpr int n = 10;
    RomanEnv env(cfg, n, exec);
    env.reset(5);
    for (int i = 0; i < n; ++i) {
      auto& per = const_cast<comp::Perception&>(env.perception(i));
      per.pos[roman::kPVial][1] += 0.008f;
      per.samples[roman::kPVial] = 64;
    }
    std::vector<int32_t> act(n, roman::kPickInsert);
    std::vector<uint8_t> ok(n, 0);
    int searched = 0;
    for (int d = 0; d < 20; ++d) {
      env.step(act);
      for (int i = 0; i < n; ++i) ok[static_cast<size_t>(i)] |= env.oi_after_step(i).vial_in_rack;
    }
    for (int i = 0; i < n; ++i) searched += env.skill(i).searches > 0;
    int in = 0;
    for (auto v : ok) in += v;
    CAPTURE(searched);
    CHECK(in >= n - 1);
    CHECK(searched >= 2);  // the error was there to be found (closing fingers centre some)
  }
}

TEST_CASE("the kinematic arm model against the dynamic one: the oracle over cases 1-7") {
  // Four episodes per case and model from the same seeds. The fast model may miss where the full
  // one does not (it shoves what it touches), but by little: the README's 100-episode grid has
  // them within 0.01 per case.
  Executor exec(2);
  int wins[2] = {0, 0};
  for (int c = 1; c <= 7; ++c)
    for (int m = 0; m < 2; ++m) {
      roman::Config cfg;
      cfg.case_id = c;
      cfg.arm = m == 0 ? roman::ArmMode::kKinematic : roman::ArmMode::kDynamic;
      RomanEnv env(cfg, 4, exec);
      env.reset(40 + static_cast<uint64_t>(c));
      std::vector<int32_t> act(4);
      std::vector<uint8_t> ok(4, 0);
      for (int d = 0; d < 90; ++d) {
        for (int i = 0; i < 4; ++i) act[static_cast<size_t>(i)] = roman::oracle_action(env.oi(i));
        env.step(act);
        int all = 0;
        for (int i = 0; i < 4; ++i)
          all += ok[static_cast<size_t>(i)] |= env.terminated()[static_cast<size_t>(i)];
        if (all == 4) break;
      }
      for (auto v : ok) wins[m] += v;
    }
  CAPTURE(wins[0]);
  CAPTURE(wins[1]);
  CHECK(wins[1] >= 27);           // the full model: 28 episodes
  CHECK(wins[0] >= wins[1] - 1);  // the fast one within about 0.05
}
