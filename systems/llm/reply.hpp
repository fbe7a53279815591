#pragma once
/// The reply parser: finds the `{"ratings": {...}}` JSON in a reply (bare, in prose or in a code
/// fence) and validates it against the task's actions.
#include <string>
#include <vector>

namespace ige::llm {

struct ParsedReply {
  bool ok = false;
  std::vector<float> ratings;  ///< one per action, in the task's action order, each in [0, 1]
  std::string error;           ///< why the reply was rejected (when !ok)
};

/// Rejects a reply without a JSON object holding "ratings", one that misses an action, or one
/// with a rating that is not a number in [0, 1]. Extra keys are ignored.
ParsedReply parse_reply(const std::string& reply, const std::vector<std::string>& actions);

}  // namespace ige::llm
