#include "scenes/scene_args.hpp"

#include <cerrno>
#include <cstdio>
#include <cstdlib>

#include "engine/error.hpp"

namespace ige {

std::string arg_string(const SceneArgs& a, const std::string& flag, const std::string& fallback) {
  auto it = a.find(flag);
  return it == a.end() ? fallback : it->second;
}

long long arg_int(const SceneArgs& a, const std::string& flag, long long fallback, long long lo,
                  long long hi) {
  auto it = a.find(flag);
  if (it == a.end()) return fallback;
  const std::string& s = it->second;
  errno = 0;
  char* end = nullptr;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno == ERANGE)
    throw UsageError("--" + flag + ": '" + s + "' is not an integer; allowed: " +
                     std::to_string(lo) + " to " + std::to_string(hi));
  if (v < lo || v > hi)
    throw UsageError("--" + flag + ": " + s + " is out of range; allowed: " + std::to_string(lo) +
                     " to " + std::to_string(hi));
  return v;
}

double arg_double(const SceneArgs& a, const std::string& flag, double fallback, double lo,
                  double hi) {
  auto it = a.find(flag);
  if (it == a.end()) return fallback;
  const std::string& s = it->second;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !(v >= lo && v <= hi))
    throw UsageError("--" + flag + ": '" + s + "' is not a number in " + std::to_string(lo) +
                     " to " + std::to_string(hi));
  return v;
}

bool arg_bool(const SceneArgs& a, const std::string& flag, bool fallback) {
  auto it = a.find(flag);
  if (it == a.end()) return fallback;
  if (it->second == "true" || it->second == "1") return true;
  if (it->second == "false" || it->second == "0") return false;
  throw UsageError("--" + flag + ": '" + it->second + "' is not a boolean; allowed: true, false");
}

std::string arg_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string arg_text(bool v) {
  return v ? "true" : "false";
}

}  // namespace ige
