#pragma once
/// Scene flags and the helpers scenes use to parse them (each error names the flag and the
/// allowed values, and becomes exit code 2 at the command line).
#include <map>
#include <string>

namespace ige {

/// Scene flags as given on the command line or in a config file, by flag name without dashes
/// ("variant" -> "paper"). Each scene parses and validates the ones it knows.
using SceneArgs = std::map<std::string, std::string>;

/// Helpers for scenes parsing their SceneArgs (throw UsageError naming `--flag`).
std::string arg_string(const SceneArgs& a, const std::string& flag, const std::string& fallback);
long long arg_int(const SceneArgs& a, const std::string& flag, long long fallback, long long lo,
                  long long hi);
double arg_double(const SceneArgs& a, const std::string& flag, double fallback, double lo,
                  double hi);
bool arg_bool(const SceneArgs& a, const std::string& flag, bool fallback);
/// A default value as help shows it: "0.5", "1000", "true".
std::string arg_text(double v);
std::string arg_text(bool v);

}  // namespace ige
