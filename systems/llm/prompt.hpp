#pragma once
/// Prompt templates of the LLM system: a system prompt with the task, goal and constraints, and
/// a per-state prompt that names every action and asks for a rating in [0, 1] for each, as
/// `{"ratings": {"<action>": <number>}}`. The chain-of-thought style asks for reasoning first.
#include <string>
#include <vector>

#include "engine/vecenv.hpp"

namespace ige::llm {

enum class PromptStyle { kDirect, kChainOfThought };

/// The version of the templates below; part of every dictionary key, so changing a template
/// (and bumping this) never replays ratings given to other words.
inline constexpr const char* kPromptVersion = "v1";

/// "v1" or "v1-cot": what the dictionary stores as the prompt version.
std::string prompt_version(PromptStyle style);

/// The system prompt: the role, the task's goal text and the reply contract.
std::string system_prompt(const TaskInfo& task, PromptStyle style);

/// The per-state prompt around phi(s) = `state_text`, naming every action in `task`.
std::string state_prompt(const TaskInfo& task, const std::string& state_text, PromptStyle style);

/// Marker lines that delimit phi(s) inside the state prompt (what a rater reads back).
inline constexpr const char* kStateBegin = "State:\n";
inline constexpr const char* kStateEnd = "\nActions:";

/// A stable 64-bit FNV-1a hash (for the dictionary's context key).
uint64_t fnv1a64(const std::string& s);

}  // namespace ige::llm
