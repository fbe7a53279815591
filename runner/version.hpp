#pragma once
/// Provenance: the version and the git commit this build was made from (`ige --version`, every
/// run's config.json and summary.json, `ige.__version__`). The commit is read at build time
/// (cmake/version.cmake): a hash, with "-dirty" when tracked files differed from it, or "unknown"
/// when built outside a git tree.
#include <nlohmann/json.hpp>
#include <string>

namespace ige::run {

const char* version();     ///< the project version, e.g. "0.1.0"
const char* git_commit();  ///< e.g. "fdde4d1...", "fdde4d1...-dirty" or "unknown"

/// {"version": ..., "git_commit": ...}, as runs record it.
inline nlohmann::json provenance() {
  return {{"version", version()}, {"git_commit", git_commit()}};
}

/// "ige 0.1.0 (commit fdde4d1...)".
inline std::string version_line() {
  return std::string("ige ") + version() + " (commit " + git_commit() + ")";
}

}  // namespace ige::run
