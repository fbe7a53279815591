#include "runner/record.hpp"

#include <ctime>
#include <fstream>
#include <sstream>

#include "engine/error.hpp"
#include "runner/metrics.hpp"
#include "runner/npz.hpp"

namespace ige::run {
namespace fs = std::filesystem;

RunRecord::RunRecord(const std::string& dir, bool writer) : dir_(dir), writer_(writer) {}

void RunRecord::open() {
  if (!writer_) return;
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw UsageError("--out: cannot create '" + dir_.string() + "': " + ec.message());
  fs::remove(summary_file(), ec);
}

void RunRecord::write_config(const nlohmann::json& config) {
  if (writer_) write_file_durably(dir_ / "config.json", config.dump(2) + "\n");
}

void RunRecord::start_metrics(const std::vector<train::MetricsRow>& rows) {
  if (!writer_) return;
  std::string text = metrics_header();
  for (const auto& r : rows) text += metrics_line(r);
  write_file_durably(dir_ / "metrics.csv", text);
  metrics_ = AppendFile(dir_ / "metrics.csv");
}

void RunRecord::add_metrics(const train::MetricsRow& row) {
  if (!writer_) return;
  metrics_.append(metrics_line(row));
  metrics_.sync();  // one row per evaluation: each is kept as it comes
}

void RunRecord::start_updates(bool resume, int64_t env_steps) {
  if (!writer_) return;
  const fs::path path = dir_ / "updates.csv";
  std::string text = updates_header();
  std::string old;
  if (resume && read_whole_file(path, old)) {
    // Keep the rows the resume file covers; a row past it (written after the last resume file,
    // before a kill) is computed again.
    std::stringstream in(old);
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      const size_t comma = line.find(',');
      if (comma == std::string::npos) continue;
      const size_t next = line.find(',', comma + 1);
      const std::string steps = line.substr(comma + 1, next - comma - 1);
      if (!steps.empty() && std::stoll(steps) <= env_steps) text += line + "\n";
    }
  }
  write_file_durably(path, text);
  updates_ = AppendFile(path);
}

void RunRecord::add_update(const train::UpdateStats& s) {
  if (writer_) updates_.append(update_line(s));  // synced with each resume file and at the end
}

void RunRecord::save_checkpoint(const train::ActorCritic& ac, const train::CheckpointInfo& info) {
  if (!writer_) return;
  train::save_checkpoint(dir_.string(), ac, info);
  write_policy_npz((dir_ / "checkpoint" / "policy.npz").string(), ac);
}

bool RunRecord::read_resume(std::string& bytes, bool final) const {
  return read_whole_file(final ? final_file() : resume_file(), bytes);
}

void RunRecord::save_final(const std::string& bytes) {
  if (!writer_) return;
  write_file_durably(final_file(), bytes);
  remove_resume();
}

void RunRecord::save_resume(const std::string& bytes) {
  if (!writer_) return;
  metrics_.sync();
  updates_.sync();
  std::error_code ec;
  fs::create_directories(resume_file().parent_path(), ec);
  write_file_durably(resume_file(), bytes);
}

void RunRecord::remove_resume() {
  if (!writer_) return;
  std::error_code ec;
  fs::remove(resume_file(), ec);
}

void RunRecord::write_summary(const nlohmann::json& summary) {
  if (!writer_) return;
  metrics_.sync();
  updates_.sync();
  write_file_durably(summary_file(), summary.dump(2) + "\n");
}

void claim_run_folder(const std::string& dir, bool force) {
  const fs::path d(dir);
  const char* files[] = {"config.json",          "metrics.csv",       "updates.csv",
                         "summary.json",         "dictionary.sqlite", "dictionary.sqlite-wal",
                         "dictionary.sqlite-shm"};
  const bool a_run = fs::exists(d / "config.json") || fs::exists(d / "metrics.csv") ||
                     fs::exists(d / "summary.json");
  if (!a_run) return;
  if (!force) {
    if (run_completed(dir))
      throw UsageError(
          "--out: '" + dir +
          "' holds a finished run; give --force to overwrite it, `ige train --resume " + dir +
          " --env-steps N` to extend it, or another --out");
    if (fs::exists(d / "checkpoint" / "resume.bin"))
      throw UsageError("--out: '" + dir + "' holds an interrupted run; `ige train --resume " + dir +
                       "` finishes it, --force starts over");
    throw UsageError("--out: '" + dir +
                     "' holds a run that did not finish and has no resume file; give --force to "
                     "start over, or another --out");
  }
  std::error_code ec;
  for (const char* f : files) fs::remove(d / f, ec);
  fs::remove_all(d / "checkpoint", ec);
  if (ec)
    throw RuntimeFailure("--force: cannot remove the old run in " + dir + ": " + ec.message());
}

std::string unique_run_folder(const std::string& base) {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "-%Y%m%d-%H%M%S", &tm);
  std::string dir = base + stamp;
  for (int k = 2; fs::exists(dir); ++k) dir = base + stamp + "-" + std::to_string(k);
  return dir;
}

nlohmann::json read_summary(const std::string& dir) {
  std::ifstream sf(fs::path(dir) / "summary.json");
  if (!sf) return nullptr;
  nlohmann::json s = nlohmann::json::parse(sf, nullptr, false);
  return s.is_discarded() ? nlohmann::json() : s;
}

bool run_completed(const std::string& dir) {
  const nlohmann::json s = read_summary(dir);
  return s.is_object() && s.contains("completed") && s["completed"] == true;
}

}  // namespace ige::run
