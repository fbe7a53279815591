#include "runner/record.hpp"

#include <ctime>
#include <fstream>
#include <sstream>

#include "engine/error.hpp"
#include "runner/metrics.hpp"
#include "runner/npz.hpp"

namespace ige::run {
namespace fs = std::filesystem;

namespace {
// A split run's resume.bin / final.bin: this line, then JSON {"ranks": R, "slot": s}.
constexpr const char* kRanksMagic = "ige split-run state\n";

std::string rank_file(const char* kind, int rank, int slot) {
  return std::string(kind) + ".rank" + std::to_string(rank) + "." + std::to_string(slot) + ".bin";
}
}  // namespace

RunRecord::RunRecord(const std::string& dir, bool writer, Comm* comm)
    : dir_(dir), writer_(writer), comm_(comm && comm->size() > 1 ? comm : nullptr) {}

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

bool RunRecord::read_resume(std::string& bytes, bool final) {
  const fs::path pointer = final ? final_file() : resume_file();
  if (!read_whole_file(pointer, bytes)) return false;
  const std::string magic = kRanksMagic;
  const bool split_file = bytes.compare(0, magic.size(), magic) == 0;
  const int ranks = comm_ ? comm_->size() : 1;
  int had = 1, slot = 0;
  if (split_file) {
    const auto j = nlohmann::json::parse(bytes.substr(magic.size()), nullptr, false);
    if (!j.is_object() || !j.contains("ranks") || !j.contains("slot"))
      throw UsageError("--resume: '" + pointer.string() + "' is damaged");
    had = j["ranks"].get<int>();
    slot = j["slot"].get<int>();
  }
  if (had != ranks)
    throw UsageError(
        "--resume: the run in '" + dir_.string() + "' was " +
        (had > 1 ? "split over " + std::to_string(had) + " MPI ranks" : "one process") +
        "; resume it with `" + (had > 1 ? "mpirun -np " + std::to_string(had) + " " : "") +
        "ige train --resume " + dir_.string() + "`");
  if (!comm_) return true;
  const fs::path mine =
      dir_ / "checkpoint" / rank_file(final ? "final" : "resume", comm_->rank(), slot);
  if (!read_whole_file(mine, bytes))
    throw UsageError("--resume: '" + mine.string() + "' is missing (its rank's state)");
  return true;
}

void RunRecord::save_ranks(const char* kind, const std::string& bytes) {
  // The slot the pointer does not name: the named set stays whole until this one is.
  const fs::path pointer = dir_ / "checkpoint" / (std::string(kind) + ".bin");
  int slot = 0;
  std::string text;
  const std::string magic = kRanksMagic;
  if (read_whole_file(pointer, text) && text.compare(0, magic.size(), magic) == 0) {
    const auto j = nlohmann::json::parse(text.substr(magic.size()), nullptr, false);
    if (j.is_object() && j.value("slot", 1) == 0) slot = 1;
  }
  std::error_code ec;
  fs::create_directories(dir_ / "checkpoint", ec);
  write_file_durably(dir_ / "checkpoint" / rank_file(kind, comm_->rank(), slot), bytes);
  comm_->allgather_strings({""});  // every rank's file is on disk
  if (writer_) {
    const nlohmann::json j{{"ranks", comm_->size()}, {"slot", slot}};
    write_file_durably(pointer, magic + j.dump() + "\n");
  }
}

void RunRecord::remove_kind(const char* kind) const {
  std::error_code ec;
  fs::remove(dir_ / "checkpoint" / (std::string(kind) + ".bin"), ec);
  const std::string prefix = std::string(kind) + ".rank";
  for (const auto& e : fs::directory_iterator(dir_ / "checkpoint", ec))
    if (e.path().filename().string().rfind(prefix, 0) == 0) fs::remove(e.path(), ec);
}

void RunRecord::save_final(const std::string& bytes) {
  if (comm_) {
    save_ranks("final", bytes);
    comm_->allgather_strings({""});  // final.bin names them before the resume files go
    if (writer_) remove_kind("resume");
    return;
  }
  if (!writer_) return;
  write_file_durably(final_file(), bytes);
  remove_resume();
}

void RunRecord::save_resume(const std::string& bytes) {
  if (writer_) {
    metrics_.sync();
    updates_.sync();
  }
  if (comm_) {
    save_ranks("resume", bytes);
    return;
  }
  if (!writer_) return;
  std::error_code ec;
  fs::create_directories(resume_file().parent_path(), ec);
  write_file_durably(resume_file(), bytes);
}

void RunRecord::remove_resume() {
  if (writer_) remove_kind("resume");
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
