#include <algorithm>
#include <cstdio>
#include <regex>
#include <sstream>

#include "engine/rng.hpp"
#include "systems/llm/prompt.hpp"
#include "systems/llm/rater.hpp"
#include "systems/llm/reply.hpp"

namespace ige::llm {
namespace {

// ROMAN's sub-tasks, in the order the skills must run, and the skill that does each.
constexpr const char* kRomanStates[] = {"drawer_open",   "cover_removed", "door_open",
                                        "rack_placed",   "vial_in_rack",  "rack_on_conveyor",
                                        "button_pressed"};
constexpr const char* kRomanSkills[] = {"Pull",       "PickDrop", "RotateOpen", "PickPlace",
                                        "PickInsert", "Push",     "Button"};

std::string between(const std::string& s, const std::string& a, const std::string& b) {
  size_t i = s.find(a);
  if (i == std::string::npos) return {};
  i += a.size();
  size_t j = s.find(b, i);
  return s.substr(i, j == std::string::npos ? std::string::npos : j - i);
}

std::vector<std::string> listed_actions(const std::string& prompt) {
  std::vector<std::string> out;
  size_t i = prompt.find(kStateEnd);
  if (i == std::string::npos) return out;
  std::istringstream in(prompt.substr(i + std::string(kStateEnd).size()));
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("- ", 0) == 0) out.push_back(line.substr(2));
  return out;
}

struct Answer {
  std::vector<float> ratings;
  std::string reasoning;
  std::string error;
};

// DeepSea: the goal is reachable only while the columns left to go do not exceed the rows left.
Answer rate_grid(const std::smatch& agent, const std::smatch& goal,
                 const std::vector<std::string>& actions) {
  Answer a;
  int x = std::stoi(agent[1]), y = std::stoi(agent[2]);
  int gx = std::stoi(goal[1]), gy = std::stoi(goal[2]);
  int cols = gx - x, rows = gy - y;
  float right = 0, stay = 0;
  if (cols <= 0) {
    right = stay = 1;  // in the goal column: both actions keep it (down-right clamps)
    a.reasoning = "The agent is already in the goal column, so either move keeps it there.";
  } else if (cols == rows) {
    right = 1, stay = 0;
    a.reasoning = "The agent needs a right move on every remaining row to reach the goal.";
  } else if (cols < rows) {
    right = 1, stay = 0.5f;
    a.reasoning = "The agent has spare rows; moving right still brings it closer to the goal.";
  } else {
    right = stay = 0;
    a.reasoning = "The goal can no longer be reached from here.";
  }
  for (const auto& name : actions) {
    if (name == "down-right" || name == "right")
      a.ratings.push_back(right);
    else if (name == "down" || name == "left")
      a.ratings.push_back(stay);
    else
      a.error = "unknown DeepSea action '" + name + "'";
  }
  return a;
}

// `first`: the case's first sub-task (case c runs the last c skills; the earlier sub-tasks are
// done at the start and are not the agent's business, even if a skill disturbs them). Once the
// case's sub-tasks are all done the episode is not over until the whole chain is (and, in case 7,
// the hand is home), so the skill rated then is the oracle's (scenes/roman/task.cpp): the first
// unfinished sub-task of the whole chain, or Button, whose plan ends with the hand back home.
Answer rate_roman(const std::string& state, const std::vector<std::string>& actions, int first) {
  Answer a;
  int next = -1, any = -1;
  for (int k = 0; k < 7; ++k) {
    std::string tok = std::string(kRomanStates[k]) + "=";
    size_t i = state.find(tok);
    if (i == std::string::npos) {
      a.error = std::string("the ROMAN state text has no ") + kRomanStates[k];
      return a;
    }
    bool done = state.compare(i + tok.size(), 4, "true") == 0;
    if (!done && next < 0 && k >= first) next = k;
    if (!done && any < 0) any = k;
  }
  if (next < 0 && any >= 0) {
    next = any;
    a.reasoning = std::string("The case's sub-tasks are done, but ") + kRomanStates[next] +
                  " was undone; the " + kRomanSkills[next] + " skill does it again.";
  } else if (next < 0) {
    next = 6;
    a.reasoning =
        "Every sub-task is done; the episode ends once the hand is back at its start, which the "
        "Button skill's plan ends with.";
  } else
    a.reasoning = std::string("The first unfinished sub-task is ") + kRomanStates[next] +
                  ", which the " + kRomanSkills[next] + " skill does.";
  for (const auto& name : actions) {
    int k = -1;
    for (int j = 0; j < 7; ++j)
      if (name == kRomanSkills[j]) k = j;
    if (k < 0) a.error = "unknown ROMAN skill '" + name + "'";
    a.ratings.push_back(k == next ? 1.0f : 0.0f);
  }
  return a;
}

std::string fmt(float x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", static_cast<double>(x));
  return buf;
}

class RulesRater final : public Rater {
 public:
  RulesRater(double error_rate, uint64_t seed) : error_rate_(error_rate), seed_(seed) {}
  std::string backend() const override { return "rules"; }
  std::string model() const override { return "rules-v1"; }
  void rate(std::span<const RateRequest> requests, const std::vector<std::string>& actions,
            std::span<RateReply> out, const ReplyCallback& on_reply) override {
    for (size_t i = 0; i < requests.size(); ++i) {
      RateReply& r = out[i];
      r.attempts = 1;
      r.text = rules_reply_text(requests[i], error_rate_, seed_);
      ParsedReply p = parse_reply(r.text, actions);
      r.ok = p.ok;
      r.ratings = std::move(p.ratings);
      r.error = p.ok ? "" : "rules rater: " + p.error + " (reply: " + r.text + ")";
      if (on_reply) on_reply(i, r);
    }
  }

 private:
  double error_rate_;
  uint64_t seed_;
};

}  // namespace

std::string rules_reply_text(const RateRequest& request, double error_rate, uint64_t seed) {
  const std::string& prompt = request.user;
  std::string state = between(prompt, kStateBegin, kStateEnd);
  std::vector<std::string> actions = listed_actions(prompt);
  static const std::regex agent_re(R"(Agent position: x=(\d+), y=(\d+))");
  static const std::regex goal_re(R"(Goal position: x=(\d+), y=(\d+))");
  std::smatch agent, goal;
  Answer a;
  if (std::regex_search(state, agent, agent_re) && std::regex_search(state, goal, goal_re))
    a = rate_grid(agent, goal, actions);
  else if (state.find("drawer_open=") != std::string::npos) {
    static const std::regex case_re(R"(Task case (\d))");
    std::smatch m;
    int first = 0;
    if (std::regex_search(request.system, m, case_re))
      first = std::clamp(7 - std::stoi(m[1]), 0, 6);
    a = rate_roman(state, actions, first);
  } else
    a.error = "the rules rater knows DeepSea and ROMAN states only";
  if (!a.error.empty()) return "I cannot rate this state: " + a.error + ".";
  // The modelled inaccuracy: a fixed share of states is answered the wrong way round.
  Pcg32 rng = Pcg32::from(seed, fnv1a64(prompt));
  if (error_rate > 0 && rng.uniform_double() < error_rate)
    for (auto& x : a.ratings) x = 1.0f - x;
  std::string json = "{\"ratings\": {";
  for (size_t i = 0; i < actions.size(); ++i)
    json += (i ? ", \"" : "\"") + actions[i] + "\": " + fmt(a.ratings[i]);
  json += "}}";
  if (prompt.find("Think step by step") != std::string::npos) return a.reasoning + "\n" + json;
  return json;
}

std::unique_ptr<Rater> make_rules_rater(double error_rate, uint64_t seed) {
  return std::make_unique<RulesRater>(error_rate, seed);
}

}  // namespace ige::llm
