#include "systems/llm/reply.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

namespace ige::llm {
namespace {

// Every balanced {...} span that starts at an opening brace, outermost first, tried from the
// last one back: a chain-of-thought reply puts its answer at the end, and prose may hold braces.
std::vector<std::string> json_candidates(const std::string& s) {
  std::vector<std::string> out;
  for (size_t start = 0; start < s.size(); ++start) {
    if (s[start] != '{') continue;
    int depth = 0;
    bool in_str = false, esc = false;
    for (size_t i = start; i < s.size(); ++i) {
      char c = s[i];
      if (in_str) {
        if (esc)
          esc = false;
        else if (c == '\\')
          esc = true;
        else if (c == '"')
          in_str = false;
        continue;
      }
      if (c == '"') in_str = true;
      if (c == '{') ++depth;
      if (c == '}' && --depth == 0) {
        out.push_back(s.substr(start, i - start + 1));
        start = i;  // skip the nested objects of this one
        break;
      }
    }
  }
  return out;
}

}  // namespace

ParsedReply parse_reply(const std::string& reply, const std::vector<std::string>& actions) {
  ParsedReply r;
  auto cands = json_candidates(reply);
  if (cands.empty()) {
    r.error = "no JSON object in the reply";
    return r;
  }
  r.error = "no JSON object with \"ratings\" in the reply";
  for (auto it = cands.rbegin(); it != cands.rend(); ++it) {
    nlohmann::json j = nlohmann::json::parse(*it, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("ratings")) continue;
    const auto& rt = j["ratings"];
    if (!rt.is_object()) {
      r.error = "\"ratings\" is not an object";
      return r;
    }
    std::vector<float> v;
    for (const auto& a : actions) {
      auto f = rt.find(a);
      if (f == rt.end()) {
        r.error = "the reply misses action '" + a + "'";
        return r;
      }
      if (!f->is_number()) {
        r.error = "the rating of '" + a + "' is not a number";
        return r;
      }
      double x = f->get<double>();
      if (!std::isfinite(x) || x < 0.0 || x > 1.0) {
        r.error = "the rating of '" + a + "' is outside [0, 1]";
        return r;
      }
      v.push_back(static_cast<float>(x));
    }
    r.ok = true;
    r.ratings = std::move(v);
    r.error.clear();
    return r;
  }
  return r;
}

}  // namespace ige::llm
