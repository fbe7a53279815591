#include "systems/llm/prompt.hpp"

namespace ige::llm {

std::string prompt_version(PromptStyle style) {
  return style == PromptStyle::kChainOfThought ? std::string(kPromptVersion) + "-cot"
                                               : std::string(kPromptVersion);
}

std::string system_prompt(const TaskInfo& task, PromptStyle style) {
  std::string s =
      "You are an expert assistant guiding a reinforcement-learning agent. For a given state you "
      "rate how desirable each available action is for reaching the goal, on a scale from 0 "
      "(useless or harmful) to 1 (the best next action).\n";
  s += "Task: " + task.goal + "\n";
  s += "Rules for your reply: rate every listed action exactly once with a number between 0 and "
       "1; ";
  if (style == PromptStyle::kChainOfThought)
    s += "first reason step by step in a few sentences, then give the ratings as a JSON object ";
  else
    s += "reply only with a JSON object ";
  s += "of the form {\"ratings\": {\"<action>\": <number>, ...}}.";
  return s;
}

std::string state_prompt(const TaskInfo& task, const std::string& state_text, PromptStyle style) {
  std::string s = kStateBegin + state_text + kStateEnd;
  for (const auto& a : task.action_names) s += "\n- " + a;
  s += "\nRate each action in [0, 1] as {\"ratings\": {";
  for (size_t i = 0; i < task.action_names.size(); ++i)
    s += (i ? ", \"" : "\"") + task.action_names[i] + "\": <number>";
  s += "}}.";
  if (style == PromptStyle::kChainOfThought)
    s += " Think step by step first, then end your reply with the JSON object.";
  return s;
}

uint64_t fnv1a64(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace ige::llm
