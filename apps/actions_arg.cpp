#include "apps/actions_arg.hpp"

#include <cerrno>
#include <cstdlib>

#include "engine/error.hpp"

namespace ige::app {

std::vector<int32_t> parse_actions(const std::string& text, int num_actions,
                                   const std::vector<std::string>& names) {
  std::string allowed = "0.." + std::to_string(num_actions - 1);
  if (!names.empty()) {
    allowed += " (";
    for (size_t i = 0; i < names.size(); ++i)
      allowed += (i ? ", " : "") + std::to_string(i) + " = " + names[i];
    allowed += ")";
  }
  std::vector<int32_t> out;
  size_t pos = 0;
  if (text.empty())
    throw UsageError("--actions: empty list; allowed: comma-separated action indices " + allowed);
  while (pos <= text.size()) {
    size_t comma = text.find(',', pos);
    std::string tok =
        text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    errno = 0;
    long v = std::strtol(tok.c_str(), &end, 10);
    if (tok.empty() || *end != '\0' || errno == ERANGE)
      throw UsageError("--actions: '" + tok +
                       "' is not an action index; allowed: comma-separated " + "action indices " +
                       allowed);
    if (v < 0 || v >= num_actions)
      throw UsageError("--actions: action " + tok +
                       " is outside the action space; allowed: " + allowed);
    out.push_back(static_cast<int32_t>(v));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

}  // namespace ige::app
