#pragma once
/// Recording a run: the one sink for everything a run folder holds, each file written through
/// the durable writers (engine/durable_file.hpp), so a crash or kill leaves whole files:
///   DIR/config.json            what was run (scene, flags, training config, provenance)
///   DIR/metrics.csv            one row per evaluation (runner/metrics.hpp)
///   DIR/updates.csv            one row per PPO update (runner/metrics.hpp)
///   DIR/checkpoint/policy.json the trained actor-critic (trainers/checkpoint.hpp), and
///   DIR/checkpoint/policy.npz  its weights for NumPy (runner/npz.hpp)
///   DIR/checkpoint/resume.bin  the whole training state at an update boundary
///   DIR/checkpoint/final.bin   a finished run's last state (to extend it)
///   DIR/summary.json           how it ended
/// Only the writing rank records: a RunRecord made with `writer` false writes nothing, except,
/// for a run split over MPI ranks, its own rank's state: each rank r writes
/// checkpoint/resume.rank<r>.<slot>.bin (and final.rank<r>.<slot>.bin), two slots taken in turn,
/// and once every rank has written, rank 0 points resume.bin (final.bin) at that slot. A kill
/// while the ranks write leaves the last complete set named.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/comm.hpp"
#include "engine/durable_file.hpp"
#include "trainers/checkpoint.hpp"
#include "trainers/ppo.hpp"

namespace ige::run {

class RunRecord {
 public:
  /// `comm`: the run's ranks when it is split over several (each then keeps its own state).
  RunRecord(const std::string& dir, bool writer, Comm* comm = nullptr);

  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path resume_file() const { return dir_ / "checkpoint" / "resume.bin"; }
  /// A finished run's last state, which `--resume DIR --env-steps N` extends.
  std::filesystem::path final_file() const { return dir_ / "checkpoint" / "final.bin"; }
  std::filesystem::path summary_file() const { return dir_ / "summary.json"; }

  /// Creates the folder (UsageError naming --out when it cannot) and removes a stale
  /// summary.json, which must not speak for this run.
  void open();
  void write_config(const nlohmann::json& config);
  /// metrics.csv rewritten whole with `rows` (none, or a resumed run's), then appended to.
  void start_metrics(const std::vector<train::MetricsRow>& rows);
  void add_metrics(const train::MetricsRow& row);
  /// updates.csv: a new file, or (`resume`) the old one cut back to the updates at or before
  /// `env_steps`, then appended to.
  void start_updates(bool resume, int64_t env_steps);
  void add_update(const train::UpdateStats& s);
  /// policy.json and policy.npz.
  void save_checkpoint(const train::ActorCritic& ac, const train::CheckpointInfo& info);
  /// The resume file's bytes (`final`: the finished run's final.bin), this rank's for a split
  /// run; false when there is none. UsageError when the file is of a run split over another
  /// number of ranks (naming the mpirun command that resumes it).
  bool read_resume(std::string& bytes, bool final = false);
  /// Syncs the CSVs (their rows up to here are then durable, as the state is), then writes the
  /// resume file.
  void save_resume(const std::string& bytes);
  void remove_resume();
  /// A finished run: the resume file goes, its final state is kept as final.bin.
  void save_final(const std::string& bytes);
  void write_summary(const nlohmann::json& summary);

 private:
  // A split run's state files: this rank's in `slot`, then (after every rank's) the pointer.
  void save_ranks(const char* kind, const std::string& bytes);
  void remove_kind(const char* kind) const;

  std::filesystem::path dir_;
  bool writer_;
  Comm* comm_ = nullptr;  // several ranks
  AppendFile metrics_, updates_;
};

/// Makes sure a new run may write into `dir`: a folder that holds another run (its config.json,
/// metrics.csv or summary.json) is refused with UsageError naming what to do (--force to start
/// over, `ige train --resume DIR` for an interrupted run), unless `force`, which deletes that
/// run's files (config, CSVs, summary, checkpoint/, the dictionary in it) first. A missing or
/// empty folder, or one with only other files, is fine.
void claim_run_folder(const std::string& dir, bool force);

/// A run folder name no earlier run has: `base` with "-YYYYmmdd-HHMMSS" (local time), and "-2",
/// "-3", ... after it when that exists too (CleanRL names its runs by time the same way).
std::string unique_run_folder(const std::string& base);

/// summary.json of the run in `dir` (null when missing or not JSON).
nlohmann::json read_summary(const std::string& dir);
/// Whether the run in `dir` finished (its summary.json says "completed": true).
bool run_completed(const std::string& dir);

}  // namespace ige::run
