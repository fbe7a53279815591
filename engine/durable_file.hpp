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

/// A file that grows by whole lines (a run's metrics.csv): each append is one write(2) of whole
/// lines, and sync() makes what was appended durable (fsync). A kill between syncs can lose the
/// lines since the last one, never tear an earlier line. Throws RuntimeFailure naming the file.
class AppendFile {
 public:
  AppendFile() = default;
  /// Opens `path` for appending (created when missing).
  explicit AppendFile(const std::filesystem::path& path);
  ~AppendFile();
  AppendFile(AppendFile&& o) noexcept;
  AppendFile& operator=(AppendFile&& o) noexcept;
  AppendFile(const AppendFile&) = delete;
  AppendFile& operator=(const AppendFile&) = delete;

  bool is_open() const { return fd_ >= 0; }
  void append(const std::string& text);
  void sync();

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace ige
