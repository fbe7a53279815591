#pragma once
/// Whole files: writing one so that a crash or kill leaves either the old file or the new one,
/// never a torn one (the text goes to PATH.tmp, is fsync'ed, and is renamed over PATH), and
/// reading one back.
#include <filesystem>
#include <string>

namespace ige {

/// Throws ige::RuntimeFailure naming the file when writing, syncing or renaming fails.
void write_file_durably(const std::filesystem::path& path, const std::string& text);

/// The whole file's bytes into `out`; false (out empty) when it cannot be opened.
bool read_whole_file(const std::filesystem::path& path, std::string& out);

}  // namespace ige
