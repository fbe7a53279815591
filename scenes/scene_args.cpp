#include "scenes/scene_args.hpp"

#include <cstdio>

#include "scenes/scene_flags.hpp"

namespace ige {

std::string arg_string(const SceneArgs& a, const std::string& flag, const std::string& fallback) {
  auto it = a.find(flag);
  return it == a.end() ? fallback : it->second;
}

long long arg_int(const SceneArgs& a, const std::string& flag, long long fallback, long long lo,
                  long long hi) {
  auto it = a.find(flag);
  return it == a.end() ? fallback : flag_int(flag, it->second, lo, hi);
}

double arg_double(const SceneArgs& a, const std::string& flag, double fallback, double lo,
                  double hi) {
  auto it = a.find(flag);
  return it == a.end() ? fallback : flag_double(flag, it->second, lo, hi);
}

bool arg_bool(const SceneArgs& a, const std::string& flag, bool fallback) {
  auto it = a.find(flag);
  return it == a.end() ? fallback : flag_bool(flag, it->second);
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
