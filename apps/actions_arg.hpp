#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace ige::app {
/// Parses "1,0,1" into action indices, each checked against [0, num_actions); throws UsageError
/// naming --actions and the allowed values.
std::vector<int32_t> parse_actions(const std::string& text, int num_actions,
                                   const std::vector<std::string>& names);
}  // namespace ige::app
