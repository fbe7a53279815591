// The reply parser and the prompts.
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
