// The offline rules rater: DeepSea and ROMAN states, tasks without rules, and its error models
// (flips, llm-like, jitter, systematic).
// service (cache, de-duplicated misses, replay).
#include <doctest/doctest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/registry.hpp"
#include "systems/llm/dictionary.hpp"
#include "systems/llm/prefill.hpp"
#include "systems/llm/prompt.hpp"
#include "systems/llm/rater.hpp"
#include "systems/llm/rating_service.hpp"
#include "systems/llm/reply.hpp"
#include "tests/systems/llm/llm_fixtures.hpp"

using namespace ige;
using namespace ige::llm;
using namespace ige::llm::test;

TEST_CASE("the rules rater reads DeepSea states from the prompt text") {
  RatedTask t = deep_task(8);
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "8"}}, 1, exec);
  env->reset(0);
  auto rater = make_rules_rater(t.rules, 0.0, 1);
  std::vector<RateRequest> req{
      {system_prompt(t, PromptStyle::kDirect),
       state_prompt(t, env->capability<StateTexts>()->state_text(0), PromptStyle::kDirect)},
      {"", state_prompt(t, "Grid size: 8 x 8. Agent position: x=0, y=3. Goal position: x=7, y=7.",
                        PromptStyle::kDirect)},
      {"", state_prompt(t, "Grid size: 8 x 8. Agent position: x=7, y=5. Goal position: x=7, y=7.",
                        PromptStyle::kChainOfThought)}};
  std::vector<RateReply> rep(req.size());
  rater->rate(req, kDeep, rep);
  REQUIRE(rep[0].ok);
  CHECK(rep[0].ratings == std::vector<float>{0.0f, 1.0f});  // on the diagonal: down-right
  REQUIRE(rep[1].ok);
  CHECK(rep[1].ratings == std::vector<float>{0.0f, 0.0f});  // the goal is out of reach
  REQUIRE(rep[2].ok);
  CHECK(rep[2].ratings == std::vector<float>{1.0f, 1.0f});  // in the goal column
  CHECK(rep[2].text.find('\n') != std::string::npos);       // CoT: reasoning, then JSON
}

TEST_CASE("the rules rater rates ROMAN: the first unfinished sub-task's skill") {
  RatedTask t = roman_task();
  auto rater = make_rules_rater(t.rules, 0.0, 1);
  for (int done = 0; done < 7; ++done) {
    std::vector<RateRequest> req{{"", state_prompt(t, roman_state(done), PromptStyle::kDirect)}};
    std::vector<RateReply> rep(1);
    rater->rate(req, kRoman, rep);
    REQUIRE(rep[0].ok);
    for (int k = 0; k < 7; ++k)
      CHECK(rep[0].ratings[static_cast<size_t>(k)] == (k == done ? 1.0f : 0.0f));
  }
}

TEST_CASE("the rules rater rates Button once every sub-task is done but the hand is not home") {
  // Case 7's last step: all seven OI states true, the hand away from its start. The oracle
  // (scenes/roman/task.cpp) picks Button, whose plan ends at home; a rater that rated every skill
  // 0 here left LLM-argmax a seven-way tie and IGE no guidance.
  RatedTask t = roman_task(7);
  auto rater = make_rules_rater(t.rules, 0.0, 1);
  std::vector<RateRequest> req{{system_prompt(t, PromptStyle::kDirect),
                                state_prompt(t, roman_state(7), PromptStyle::kDirect)},
                               {"", state_prompt(t, roman_state(7), PromptStyle::kChainOfThought)}};
  std::vector<RateReply> rep(req.size());
  rater->rate(req, kRoman, rep);
  for (const auto& r : rep) {
    REQUIRE(r.ok);
    for (int k = 0; k < 7; ++k)
      CHECK(r.ratings[static_cast<size_t>(k)] == (k == 6 ? 1.0f : 0.0f));  // Button
  }
  // A case whose own sub-tasks are done while an earlier one was undone: the oracle redoes it.
  RatedTask t2 = roman_task(2);
  auto rater2 = make_rules_rater(t2.rules, 0.0, 1);
  std::string s = roman_state(7);
  s.replace(s.find("drawer_open=true"), 16, "drawer_open=false");
  std::vector<RateRequest> req2{{"", state_prompt(t2, s, PromptStyle::kDirect)}};
  std::vector<RateReply> rep2(1);
  rater2->rate(req2, kRoman, rep2);
  REQUIRE(rep2[0].ok);
  for (int k = 0; k < 7; ++k)
    CHECK(rep2[0].ratings[static_cast<size_t>(k)] == (k == 0 ? 1.0f : 0.0f));  // Pull
}

TEST_CASE("the rules rater rates ROMAN within the env's task case") {
  // Case 2 (Push, Button): a disturbed drawer is not the case's business; Push is next. Case 7
  // runs the whole chain: Pull first.
  std::string s = roman_state(5);
  s.replace(s.find("drawer_open=true"), 16, "drawer_open=false");
  for (int c : {2, 7}) {
    RatedTask t = roman_task(c);
    auto rater = make_rules_rater(t.rules, 0.0, 1);
    std::vector<RateRequest> req{{"", state_prompt(t, s, PromptStyle::kDirect)}};
    std::vector<RateReply> rep(1);
    rater->rate(req, kRoman, rep);
    REQUIRE(rep[0].ok);
    CHECK(rep[0].ratings[5] == (c == 2 ? 1.0f : 0.0f));  // Push
    CHECK(rep[0].ratings[0] == (c == 2 ? 0.0f : 1.0f));  // Pull
  }
}

TEST_CASE("a task without rules gets a failed rating that says so, not an invented one") {
  RatedTask t = deep_task(8);
  t.rules = nullptr;
  auto rater = make_rules_rater(t.rules, 0.0, 1);
  std::vector<RateRequest> req{{"", state_prompt(t,
                                                 "Agent position: x=0, y=0. Goal position: "
                                                 "x=7, y=7.",
                                                 PromptStyle::kDirect)}};
  std::vector<RateReply> rep(1);
  rater->rate(req, kDeep, rep);
  CHECK_FALSE(rep[0].ok);
  CHECK(rep[0].error.find("no offline rules") != std::string::npos);
}

TEST_CASE("the rules rater's error rate flips about that share of states, the same every time") {
  RatedTask t = deep_task(64);
  auto rater = make_rules_rater(t.rules, 0.3, 7);
  std::vector<RateRequest> req = deep_requests(t, 64);
  std::vector<RateReply> a(req.size()), b(req.size());
  rater->rate(req, kDeep, a);
  auto clean = make_rules_rater(t.rules, 0.0, 7);
  clean->rate(req, kDeep, b);
  int flipped = 0;
  for (size_t i = 0; i < req.size(); ++i) {
    REQUIRE(a[i].ok);
    if (a[i].ratings != b[i].ratings) ++flipped;
    RuleErrors flip;
    flip.model = "flip";
    flip.rate = 0.3;
    CHECK(rules_reply_text(req[i], t.rules, flip, 7) == a[i].text);
  }
  double share = static_cast<double>(flipped) / static_cast<double>(req.size());
  CHECK(share > 0.25);
  CHECK(share < 0.35);
}

TEST_CASE("the llm-like error model: a plausible wrong action rated best, fixed per state") {
  RatedTask t = deep_task(64);
  RuleErrors e;
  e.rate = 0.3;  // model "llm-like" is the default
  auto rater = make_rules_rater(t.rules, e, 7);
  auto again = make_rules_rater(t.rules, e, 7);
  auto other_seed = make_rules_rater(t.rules, e, 8);
  auto clean = make_rules_rater(t.rules, 0.0, 7);
  std::vector<std::pair<int, int>> xy;
  std::vector<RateRequest> req = deep_requests(t, 64, &xy);
  std::vector<RateReply> a(req.size()), b(req.size()), c(req.size()), d(req.size());
  rater->rate(req, kDeep, a);
  again->rate(req, kDeep, b);
  other_seed->rate(req, kDeep, d);
  clean->rate(req, kDeep, c);
  int wrong = 0, differ_by_seed = 0;
  for (size_t i = 0; i < req.size(); ++i) {
    REQUIRE(a[i].ok);
    CHECK(a[i].ratings == b[i].ratings);  // one consistent opinion per (seed, state)
    differ_by_seed += a[i].ratings != d[i].ratings;
    if (a[i].ratings == c[i].ratings) continue;
    ++wrong;
    const bool on_path = xy[i].first == xy[i].second;
    // On the path: "down" (index 0) rated best instead of down-right; off it (the goal out of
    // reach, both 0): down-right rated 1 as if the goal could still be reached.
    if (on_path)
      CHECK(a[i].ratings == std::vector<float>{1.0f, 0.0f});
    else
      CHECK(a[i].ratings == std::vector<float>{0.0f, 1.0f});
  }
  const double share = static_cast<double>(wrong) / static_cast<double>(req.size());
  CHECK(share > 0.25);
  CHECK(share < 0.35);
  CHECK(differ_by_seed > 0);

  // ROMAN: with every state wrong, the skill rated best is a later sub-task's, never the right
  // one, and the right one is rated 0.
  RatedTask r = roman_task(7);
  RuleErrors always;
  always.rate = 1.0;
  auto wrong_rater = make_rules_rater(r.rules, always, 3);
  for (int done = 0; done < 6; ++done) {
    std::vector<RateRequest> q{{"", state_prompt(r, roman_state(done), PromptStyle::kDirect)}};
    std::vector<RateReply> rep(1);
    wrong_rater->rate(q, kRoman, rep);
    REQUIRE(rep[0].ok);
    CHECK(rep[0].ratings[static_cast<size_t>(done)] == 0.0f);
    int best = -1;
    for (int k = 0; k < 7; ++k)
      if (rep[0].ratings[static_cast<size_t>(k)] == 1.0f) best = k;
    CHECK(best > done);
  }
}

TEST_CASE("rating jitter: within [0, 1], seeded per state, off by about sigma") {
  RatedTask t = deep_task(16);
  RuleErrors e;
  e.jitter = 0.1;
  auto rater = make_rules_rater(t.rules, e, 5), again = make_rules_rater(t.rules, e, 5);
  auto clean = make_rules_rater(t.rules, 0.0, 5);
  std::vector<RateRequest> req = deep_requests(t, 16);
  std::vector<RateReply> a(req.size()), b(req.size()), c(req.size());
  rater->rate(req, kDeep, a);
  again->rate(req, kDeep, b);
  clean->rate(req, kDeep, c);
  double sq = 0;
  int n = 0;
  for (size_t i = 0; i < req.size(); ++i) {
    REQUIRE(a[i].ok);
    CHECK(a[i].ratings == b[i].ratings);
    for (size_t k = 0; k < 2; ++k) {
      CHECK(a[i].ratings[k] >= 0.0f);
      CHECK(a[i].ratings[k] <= 1.0f);
      const double dv = a[i].ratings[k] - c[i].ratings[k];
      sq += dv * dv;
      ++n;
    }
  }
  const double rms = std::sqrt(sq / n);  // clamping at 0 and 1 makes it a little under sigma
  CHECK(rms > 0.04);
  CHECK(rms < 0.12);
}

namespace {

// phi(s) as ROMAN's state_text writes it: the first `done` sub-tasks done, the objects of
// `visible` (a bit per perceived object) shown, the hand where given.
std::string roman_text(int done, int visible, double hand_x = 0.3) {
  static const char* oi[] = {"drawer_open",  "cover_removed",    "door_open",     "rack_placed",
                             "vial_in_rack", "rack_on_conveyor", "button_pressed"};
  static const char* obj[] = {"drawer_handle", "box_cover", "door_handle",
                              "rack",          "vial",      "button"};
  std::string s = "Objects of interest:";
  for (int k = 0; k < 7; ++k) s += std::string(" ") + oi[k] + "=" + (k < done ? "true" : "false");
  s += ". visible=";
  bool first = true;
  for (int k = 0; k < 6; ++k)
    if (visible >> k & 1) s += (first ? "" : ",") + std::string(obj[k]), first = false;
  char buf[128];
  std::snprintf(buf, sizeof buf,
                ". Hand position: x=%.2f y=0.10 z=0.40 (m); distance to start %.2f m.", hand_x,
                hand_x / 3);
  return s + buf;
}

std::vector<float> rate_one(Rater& r, const TaskInfo& t, const std::string& state,
                            const std::vector<std::string>& actions, PromptStyle style) {
  std::vector<RateRequest> q{{"", state_prompt(t, state, style)}};
  std::vector<RateReply> rep(1);
  r.rate(q, actions, rep);
  REQUIRE(rep[0].ok);
  return rep[0].ratings;
}

}  // namespace

TEST_CASE("the systematic error model: a band of DeepSea rows, graded, its share the rate") {
  const int n = 64;
  RatedTask t = deep_task(n);
  std::vector<std::pair<int, int>> xy;
  const std::vector<RateRequest> req = deep_requests(t, n, &xy);  // row by row, every rated cell
  auto clean = make_rules_rater(t.rules, 0.0, 1);
  std::vector<RateReply> c(req.size());
  clean->rate(req, kDeep, c);
  const double states = static_cast<double>(req.size());  // 63 x 64 / 2
  for (double rate : {0.05, 0.1, 0.2}) {
    for (uint64_t seed = 1; seed <= 12; ++seed) {
      CAPTURE(rate);
      CAPTURE(seed);
      RuleErrors e;
      e.model = "systematic";
      e.rate = rate;
      auto rater = make_rules_rater(t.rules, e, seed), again = make_rules_rater(t.rules, e, seed);
      std::vector<RateReply> a(req.size()), b(req.size());
      rater->rate(req, kDeep, a);
      again->rate(req, kDeep, b);
      std::vector<int> hit;
      for (size_t i = 0; i < req.size(); ++i) {
        REQUIRE(a[i].ok);
        CHECK(a[i].ratings == b[i].ratings);  // fixed per (seed, state)
        if (a[i].ratings == c[i].ratings) continue;
        hit.push_back(static_cast<int>(i));
        // Graded: the misread move best with a confidence in [0.55, 0.95), never 0 / 1.
        const bool on_path = xy[i].first == xy[i].second;
        const int misread = on_path ? 0 : 1;  // on the path "down"; off it "down-right"
        const float conf = a[i].ratings[static_cast<size_t>(misread)];
        CHECK(conf >= 0.545f);
        CHECK(conf < 0.955f);
        const float other = a[i].ratings[static_cast<size_t>(1 - misread)];
        CHECK(other == doctest::Approx(c[i].ratings[static_cast<size_t>(1 - misread)] * (1 - conf))
                           .epsilon(0.02));
      }
      // The share of states affected is the rate, to a state (the band's ends are cut in cells).
      CHECK(std::abs(hit.size() - rate * states) <= 1.0);
      // One band: consecutive cells in row order (wrapping from the last row to the first).
      int breaks = 0;
      for (size_t k = 1; k < hit.size(); ++k) breaks += hit[k] != hit[k - 1] + 1;
      CHECK(breaks <= 1);
      if (breaks == 1) {
        CHECK(hit.front() == 0);
        CHECK(hit.back() == static_cast<int>(req.size()) - 1);
      }
      // Chain of thought: half the band, inside the plain prompt's.
      std::vector<RateRequest> cot_req;
      for (const auto& [x, y] : xy)
        cot_req.push_back({"", state_prompt(t,
                                            "Agent position: x=" + std::to_string(x) +
                                                ", y=" + std::to_string(y) +
                                                ". Goal position: x=" + std::to_string(n - 1) +
                                                ", y=" + std::to_string(n - 1) + ".",
                                            PromptStyle::kChainOfThought)});
      std::vector<RateReply> cot(req.size());
      rater->rate(cot_req, kDeep, cot);
      size_t cot_hit = 0;
      for (size_t i = 0; i < req.size(); ++i) {
        REQUIRE(cot[i].ok);
        if (cot[i].ratings == c[i].ratings) continue;
        ++cot_hit;
        CHECK(cot[i].ratings == a[i].ratings);  // a state CoT misrates, the plain prompt does too
      }
      CHECK(std::abs(cot_hit - rate * kCotBandShare * states) <= 1.0);
    }
  }
  // Rate 0: the exact rules.
  RuleErrors zero;
  zero.model = "systematic";
  auto exact = make_rules_rater(t.rules, zero, 3);
  std::vector<RateReply> z(req.size());
  exact->rate(req, kDeep, z);
  for (size_t i = 0; i < req.size(); ++i) CHECK(z[i].ratings == c[i].ratings);
}

TEST_CASE("the systematic error model on ROMAN: fixed per key, a region of next sub-tasks, rate") {
  RatedTask t = roman_task(7);
  RuleErrors e;
  e.model = "systematic";
  e.rate = 0.2;
  // Every state with sub-tasks left (done 0..6) and any visibility: 7 x 64 states.
  std::vector<std::string> texts;
  std::vector<RuleAnswer> answers;
  for (int done = 0; done < 7; ++done)
    for (int vis = 0; vis < 64; ++vis) {
      texts.push_back(roman_text(done, vis));
      answers.push_back(t.rules(texts.back(), kRoman));
    }
  // Over many seeds the share affected averages the rate (the band's place is uniform).
  double share_sum = 0;
  const int seeds = 400;
  for (int s = 1; s <= seeds; ++s) {
    int hit = 0;
    for (const RuleAnswer& a : answers)
      hit += systematic_affected(a, e, static_cast<uint64_t>(s), false);
    share_sum += static_cast<double>(hit) / static_cast<double>(answers.size());
  }
  CHECK(share_sum / seeds == doctest::Approx(0.2).epsilon(0.1));
  // Through the rater: the same OI states and visibility with the hand elsewhere (another
  // prompt, one dictionary key) answer the same; an affected state rates the skill after the
  // next one best, graded; with every state affected, the next skill is never the best.
  RuleErrors all = e;
  all.rate = 1.0;
  auto rater = make_rules_rater(t.rules, e, 9), wrong = make_rules_rater(t.rules, all, 9);
  int affected = 0;
  for (int done = 0; done < 7; ++done)
    for (int vis : {0, 5, 63}) {
      const auto a1 =
          rate_one(*rater, t, roman_text(done, vis, 0.30), kRoman, PromptStyle::kDirect);
      const auto a2 =
          rate_one(*rater, t, roman_text(done, vis, 0.55), kRoman, PromptStyle::kDirect);
      CHECK(a1 == a2);
      affected += a1[static_cast<size_t>(done)] != 1.0f;
      const auto w = rate_one(*wrong, t, roman_text(done, vis), kRoman, PromptStyle::kDirect);
      const size_t best = static_cast<size_t>(std::max_element(w.begin(), w.end()) - w.begin());
      CHECK(best == static_cast<size_t>(done < 6 ? done + 1 : 5));
      CHECK(w[best] > 0.5f);
      CHECK(w[best] < 1.0f);
      CHECK(w[static_cast<size_t>(done)] < 0.5f);
    }
  for (int done = 0; done < 7; ++done)
    for (int vis = 1; vis < 64; vis += 2)
      affected += rate_one(*rater, t, roman_text(done, vis), kRoman,
                           PromptStyle::kDirect)[static_cast<size_t>(done)] != 1.0f;
  CHECK(affected > 0);
  CHECK(affected < 21 + 7 * 32);
  // All done and home: nothing to misread.
  const auto done_all = rate_one(*wrong, t, roman_text(7, 0), kRoman, PromptStyle::kDirect);
  CHECK(done_all[6] == 1.0f);
}
