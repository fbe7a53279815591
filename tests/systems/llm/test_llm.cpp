// The LLM system: reply parser, prompts, the rules rater, the SQLite dictionary and the rating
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

using namespace ige;
using namespace ige::llm;
namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kDeep = {"down", "down-right"};
const std::vector<std::string> kRoman = {"Pull",       "PickDrop", "RotateOpen", "PickPlace",
                                         "PickInsert", "Push",     "Button"};

std::string tmp_file(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("ige-test-" + std::to_string(::getpid()) + "-" + name);
  for (const char* s : {"", "-wal", "-shm"}) fs::remove(p.string() + s);
  return p.string();
}

TaskInfo deep_task(int n) {
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", std::to_string(n)}}, 1, exec);
  return env->task();
}

// One prompt per DeepSea cell the agent can stand on before the last row (x <= y < n - 1), row
// by row; `xy` (optional) gets the cells in the same order.
std::vector<RateRequest> deep_requests(const TaskInfo& t, int n,
                                       std::vector<std::pair<int, int>>* xy = nullptr) {
  std::vector<RateRequest> req;
  const std::string goal = std::to_string(n - 1);
  for (int y = 0; y < n - 1; ++y)
    for (int x = 0; x <= y; ++x) {
      if (xy) xy->emplace_back(x, y);
      req.push_back(
          {"", state_prompt(t,
                            "Agent position: x=" + std::to_string(x) + ", y=" + std::to_string(y) +
                                ". Goal position: x=" + goal + ", y=" + goal + ".",
                            PromptStyle::kDirect)});
    }
  return req;
}

// ROMAN's task (its rules rate within the case); made once per case: an env costs a Bullet world.
TaskInfo roman_task(int case_id = 7) {
  static std::map<int, TaskInfo> made;
  if (!made.count(case_id)) {
    Executor exec(1);
    made[case_id] =
        make_env("roman", {{"case", std::to_string(case_id)}, {"perception", "truth"}}, 1, exec)
            ->task();
  }
  return made[case_id];
}

std::string roman_state(int done) {
  static const char* names[] = {"drawer_open",  "cover_removed",    "door_open",     "rack_placed",
                                "vial_in_rack", "rack_on_conveyor", "button_pressed"};
  std::string s = "Hand at (0.30, 0.10, 0.40) m. ";
  for (int k = 0; k < 7; ++k)
    s += std::string(names[k]) + "=" + (k < done ? "true" : "false") + " ";
  return s + "visible=drawer,box,door";
}

}  // namespace

TEST_CASE("parse_reply finds the ratings in bare JSON, prose and code fences") {
  auto r = parse_reply(R"({"ratings": {"down": 0.2, "down-right": 1}})", kDeep);
  REQUIRE(r.ok);
  CHECK(r.ratings == std::vector<float>{0.2f, 1.0f});
  r = parse_reply(
      "Sure! Here you go:\n```json\n{\"ratings\": {\"down-right\": 0.9, \"down\": 0.1}}\n```\nGood "
      "luck {:",
      kDeep);
  REQUIRE(r.ok);
  CHECK(r.ratings == std::vector<float>{0.1f, 0.9f});
  // Chain of thought with a brace in the reasoning: the last object with "ratings" wins.
  r = parse_reply(
      "Think: set {a, b} matters. {\"note\": 1}\n{\"ratings\": {\"down\": 0, \"down-right\": 1, "
      "\"extra\": 5}}",
      kDeep);
  REQUIRE(r.ok);
  CHECK(r.ratings == std::vector<float>{0.0f, 1.0f});
}

TEST_CASE("parse_reply rejects prose, a missing action, out-of-range and non-numbers") {
  CHECK_FALSE(parse_reply("I think down-right is best.", kDeep).ok);
  auto r = parse_reply(R"({"ratings": {"down": 0.5}})", kDeep);
  CHECK_FALSE(r.ok);
  CHECK(r.error.find("down-right") != std::string::npos);
  CHECK_FALSE(parse_reply(R"({"ratings": {"down": 1.5, "down-right": 0}})", kDeep).ok);
  CHECK_FALSE(parse_reply(R"({"ratings": {"down": -0.1, "down-right": 0}})", kDeep).ok);
  CHECK_FALSE(parse_reply(R"({"ratings": {"down": "high", "down-right": 0}})", kDeep).ok);
  CHECK_FALSE(parse_reply(R"({"ratings": [0, 1]})", kDeep).ok);
  CHECK_FALSE(parse_reply(R"({"rating": {"down": 0, "down-right": 1}})", kDeep).ok);
}

TEST_CASE("prompts name every action and carry phi(s); versions differ by style") {
  TaskInfo t = deep_task(8);
  std::string p = state_prompt(t, "Agent position: x=0, y=0.", PromptStyle::kDirect);
  CHECK(p.find("- down\n") != std::string::npos);
  CHECK(p.find("- down-right") != std::string::npos);
  CHECK(p.find("Agent position: x=0, y=0.") != std::string::npos);
  CHECK(system_prompt(t, PromptStyle::kDirect).find(t.goal) != std::string::npos);
  CHECK(system_prompt(t, PromptStyle::kChainOfThought).find("step by step") != std::string::npos);
  CHECK(prompt_version(PromptStyle::kDirect) != prompt_version(PromptStyle::kChainOfThought));
}

TEST_CASE("the rules rater reads DeepSea states from the prompt text") {
  TaskInfo t = deep_task(8);
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "8"}}, 1, exec);
  env->reset(0);
  auto rater = make_rules_rater(t.rules, 0.0, 1);
  std::vector<RateRequest> req{
      {system_prompt(t, PromptStyle::kDirect),
       state_prompt(t, env->state_text(0), PromptStyle::kDirect)},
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
  TaskInfo t = roman_task();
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
  TaskInfo t = roman_task(7);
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
  TaskInfo t2 = roman_task(2);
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
    TaskInfo t = roman_task(c);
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
  TaskInfo t = deep_task(8);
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
  TaskInfo t = deep_task(64);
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
  TaskInfo t = deep_task(64);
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
  TaskInfo r = roman_task(7);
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
  TaskInfo t = deep_task(16);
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
std::string file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void sql(const std::string& path, const char* statement) {
  sqlite3* db = nullptr;
  REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
  REQUIRE(sqlite3_exec(db, statement, nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_close(db);
}
int user_version(const std::string& path) {
  sqlite3* db = nullptr;
  sqlite3_stmt* st = nullptr;
  REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
  REQUIRE(sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &st, nullptr) == SQLITE_OK);
  REQUIRE(sqlite3_step(st) == SQLITE_ROW);
  int v = sqlite3_column_int(st, 0);
  sqlite3_finalize(st);
  sqlite3_close(db);
  return v;
}
// Opening `path` for writing fails with a UsageError (exit 2: the user gives another file) whose
// message holds `words`, and the file is unchanged.
void refused_untouched(const std::string& path, const std::string& words) {
  const std::string before = file_bytes(path);
  std::string msg;
  try {
    Dictionary d(path);
  } catch (const UsageError& e) {
    msg = e.what();
  }
  CHECK_MESSAGE(msg.find(words) != std::string::npos, msg);
  CHECK(msg.find("left untouched") != std::string::npos);
  CHECK(file_bytes(path) == before);
  CHECK_FALSE(std::filesystem::exists(path + "-wal"));
}
}  // namespace

TEST_CASE("dictionary: a file that is not one, or of a newer schema, is refused and untouched") {
  std::string text = tmp_file("notes.txt");
  std::ofstream(text) << "these are my notes, not a database\n";
  refused_untouched(text, "not an SQLite file");

  std::string other = tmp_file("other.sqlite");
  sql(other, "CREATE TABLE people(name TEXT); INSERT INTO people VALUES('ada')");
  refused_untouched(other, "without a ratings table");

  std::string newer = tmp_file("newer.sqlite");
  { Dictionary d(newer); }
  CHECK(user_version(newer) == Dictionary::kSchemaVersion);
  sql(newer, "PRAGMA journal_mode=DELETE; PRAGMA user_version=7");
  refused_untouched(newer, "newer ige (schema 7");

  // A dictionary from before the version mark (user_version 0) opens and gets the mark.
  std::string old = tmp_file("old.sqlite");
  { Dictionary d(old); }
  sql(old, "PRAGMA user_version=0");
  { Dictionary d(old); }
  CHECK(user_version(old) == Dictionary::kSchemaVersion);
}

TEST_CASE("dictionary: stores, reloads, counts; rejects out-of-range ratings") {
  std::string path = tmp_file("dict.sqlite");
  DictKey key{"deepsea/paper", "abc", "v1"};
  {
    Dictionary d(path);
    d.add_context(key, "system");
    d.insert(key, kDeep, {{5, "s5", {0.0f, 1.0f}}, {9, "s9", {0.5f, 0.25f}}}, "rules", "rules-v1");
    CHECK_THROWS_AS(d.insert(key, kDeep, {{11, "s11", {2.0f, 0.0f}}}, "rules", "rules-v1"),
                    RuntimeFailure);
  }
  Dictionary d(path, true);
  DictStats s = d.stats();
  CHECK(s.states == 2);
  CHECK(s.entries == 4);
  std::map<uint64_t, std::vector<float>> got;
  d.load(key, kDeep, [&](uint64_t k, const std::vector<float>& r) { got[k] = r; });
  CHECK(got.size() == 2);
  CHECK(got[9] == std::vector<float>{0.5f, 0.25f});
  int rows = 0;
  d.dump([&](const DictRow& r) {
    ++rows;
    CHECK(r.backend == "rules");
  });
  CHECK(rows == 4);
  CHECK_THROWS_AS(Dictionary(tmp_file("missing.sqlite"), true), RuntimeFailure);
}

namespace {
// The rules rater behind another backend name (so the service treats it as remote), counting
// the prompts it is asked.
class CountingRemote final : public Rater {
 public:
  CountingRemote(std::unique_ptr<Rater> inner, int* asked) : inner_(std::move(inner)), n_(asked) {}
  std::string backend() const override { return "remote-test"; }
  std::string model() const override { return "m"; }
  void rate(std::span<const RateRequest> requests, const std::vector<std::string>& actions,
            std::span<RateReply> out, const ReplyCallback& on_reply) override {
    *n_ += static_cast<int>(requests.size());
    inner_->rate(requests, actions, out, on_reply);
  }

 private:
  std::unique_ptr<Rater> inner_;
  int* n_;
};
}  // namespace

TEST_CASE("rating service: a remote rater is not asked for what a run sharing the file stored") {
  std::string path = tmp_file("shared-svc.sqlite");
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "8"}}, 4, exec);
  env->reset(3);
  std::vector<uint64_t> keys(4);
  std::vector<float> ra(8), rb(8);
  std::vector<uint8_t> found(4);
  int asked_a = 0, asked_b = 0;
  auto remote = [&](int* n) {
    return std::make_unique<CountingRemote>(make_rules_rater(env->task().rules, 0, 1), n);
  };
  // Both open the file while it is empty; A rates the start state first.
  RatingService a(env->task(), PromptStyle::kDirect, remote(&asked_a), path);
  RatingService b(env->task(), PromptStyle::kDirect, remote(&asked_b), path);
  env->state_keys(keys);
  a.lookup(*env, keys, exec, ra, found);
  CHECK(asked_a == 1);
  b.lookup(*env, keys, exec, rb, found);
  CHECK(asked_b == 0);  // read back from the file, not asked
  CHECK(b.counters().shared_hits == 1);
  CHECK(b.counters().queries == 0);
  CHECK(rb == ra);
  for (int i = 0; i < 4; ++i) CHECK(found[static_cast<size_t>(i)] == 1);
}

TEST_CASE("rating service: a resumed run's cache and counters, and ratings stored after it") {
  std::string path = tmp_file("resume-svc.sqlite");
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "8"}}, 2, exec);
  std::vector<uint64_t> keys(2);
  std::vector<float> r(4);
  std::vector<uint8_t> found(2);
  const std::vector<int32_t> right = {1, 1};
  int asked = 0;
  auto remote = [&] {
    return std::make_unique<CountingRemote>(make_rules_rater(env->task().rules, 0, 1), &asked);
  };
  ByteWriter saved;
  RatingCounters at_save, unbroken;
  {
    RatingService svc(env->task(), PromptStyle::kDirect, remote(), path);
    env->reset(3);
    env->state_keys(keys);
    svc.lookup(*env, keys, exec, r, found);  // the start state
    svc.save_state(saved);
    at_save = svc.counters();
    env->step(right);
    env->state_keys(keys);
    svc.lookup(*env, keys, exec, r, found);  // (1, 1): rated after the save, then "killed"
    unbroken = svc.counters();
    CHECK(svc.size() == 2);
  }
  CHECK(asked == 2);
  RatingService resumed(env->task(), PromptStyle::kDirect, remote(), path);
  CHECK(resumed.size() == 2);  // the file has both
  ByteReader in(saved.data(), "test");
  resumed.load_state(in);
  CHECK(resumed.size() == 1);  // as at the save
  CHECK(resumed.counters().queries == at_save.queries);
  env->reset(3);
  env->step(right);
  env->state_keys(keys);
  resumed.lookup(*env, keys, exec, r, found);
  CHECK(asked == 2);  // served from the file, not asked again
  CHECK(resumed.counters().queries == unbroken.queries);
  CHECK(resumed.counters().hits == unbroken.hits);
  CHECK(resumed.size() == 2);
  CHECK(found[0] == 1);
  CHECK(r[1] == 1.0f);  // (1, 1) is on the diagonal: right is rated 1
  // A cache the file cannot give back is refused.
  ByteWriter foreign;
  foreign.put_vec(std::vector<uint64_t>{42});
  foreign.put(RatingCounters{});
  ByteReader bad(foreign.data(), "test");
  CHECK_THROWS_AS(resumed.load_state(bad), UsageError);
}

TEST_CASE("rating service: de-duplicated misses, one query per state, replay counts misses") {
  std::string path = tmp_file("svc.sqlite");
  Executor exec(2);
  auto env = make_env("deepsea", {{"size", "8"}}, 64, exec);
  env->reset(3);
  std::vector<uint64_t> keys(64);
  std::vector<float> r(128);
  std::vector<uint8_t> found(64);
  {
    RatingService svc(env->task(), PromptStyle::kDirect, make_rules_rater(env->task().rules, 0, 1),
                      path);
    env->state_keys(keys);
    svc.lookup(*env, keys, exec, r, found);
    CHECK(svc.counters().queries == 1);  // 64 envs, one start state
    CHECK(svc.counters().hits == 0);
    for (int i = 0; i < 64; ++i) CHECK(found[static_cast<size_t>(i)] == 1);
    CHECK(r[1] == 1.0f);
    std::vector<int32_t> act(64);
    for (int i = 0; i < 64; ++i) act[static_cast<size_t>(i)] = i % 2;
    env->step(act);
    env->state_keys(keys);
    svc.lookup(*env, keys, exec, r, found);
    CHECK(svc.counters().queries == 3);  // two new states
    CHECK(svc.size() == 3);
  }
  // A second service on the same file answers everything from D.
  env->reset(3);
  RatingService again(env->task(), PromptStyle::kDirect, make_rules_rater(env->task().rules, 0, 1),
                      path);
  CHECK(again.size() == 3);
  env->state_keys(keys);
  again.lookup(*env, keys, exec, r, found);
  CHECK(again.counters().queries == 0);
  CHECK(again.counters().hits == 64);
  // Replay: no rater; an unseen state is a miss, never invented.
  RatingService replay(env->task(), PromptStyle::kDirect, nullptr, path);
  std::vector<int32_t> down(64, 0);
  for (int s = 0; s < 3; ++s) env->step(down);
  env->state_keys(keys);
  replay.lookup(*env, keys, exec, r, found);
  CHECK(replay.counters().misses == 64);
  CHECK(found[0] == 0);
  // A different size is another context: nothing shared.
  auto env16 = make_env("deepsea", {{"size", "16"}}, 1, exec);
  RatingService other(env16->task(), PromptStyle::kDirect,
                      make_rules_rater(env16->task().rules, 0, 1), path);
  CHECK(other.size() == 0);
}

TEST_CASE("prefill rates every reachable DeepSea state") {
  std::string path = tmp_file("prefill.sqlite");
  Executor exec(1);
  auto env = make_env("deepsea", {{"size", "10"}}, 1, exec);
  RatingService svc(env->task(), PromptStyle::kDirect, make_rules_rater(env->task().rules, 0, 1),
                    path);
  auto r = prefill(
      [&](int n) {
        return make_env("deepsea", {{"size", "10"}}, n, exec);
      },
      svc, 1, 100000);
  // Rows 0..8 are decision states (the bottom row ends the episode): x <= y there.
  CHECK(r.states_found == 9 * 10 / 2);
  CHECK(r.states_rated == 45);
  CHECK(svc.counters().queries == 45);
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
  TaskInfo t = deep_task(n);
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
  TaskInfo t = roman_task(7);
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
