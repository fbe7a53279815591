#include "scenes/scene_flags.hpp"

#include <cerrno>
#include <cstdio>
#include <cstdlib>

namespace ige {

long long flag_int(const std::string& flag, const std::string& s, long long lo, long long hi) {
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

double flag_double(const std::string& flag, const std::string& s, double lo, double hi) {
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !(v >= lo && v <= hi))
    throw UsageError("--" + flag + ": '" + s + "' is not a number in " + std::to_string(lo) +
                     " to " + std::to_string(hi));
  return v;
}

bool flag_bool(const std::string& flag, const std::string& s) {
  if (s == "true" || s == "1") return true;
  if (s == "false" || s == "0") return false;
  throw UsageError("--" + flag + ": '" + s + "' is not a boolean; allowed: true, false");
}

std::pair<int, int> flag_size(const std::string& flag, const std::string& s, int min_w, int min_h,
                              int max_w, int max_h, const std::string& example) {
  int w = 0, h = 0;
  char tail = 0;
  if (std::sscanf(s.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < min_w || h < min_h ||
      w > max_w || h > max_h)
    throw UsageError("--" + flag + ": '" + s + "' is not an image size; give WIDTHxHEIGHT, " +
                     std::to_string(min_w) + "x" + std::to_string(min_h) + " to " +
                     std::to_string(max_w) + "x" + std::to_string(max_h) + " (e.g. " + example +
                     ")");
  return {w, h};
}

}  // namespace ige
