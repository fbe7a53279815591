#pragma once
/// Systems and their schedule.
///
/// A system is a function over an env range [env_begin, env_end) plus the components it reads and
/// writes. The schedule puts each system in the earliest stage after every earlier system it
/// conflicts with (write/write or read/write on a component), so systems in one stage never
/// conflict and run side by side; each is split over env ranges on the executor.
///
/// Systems flagged `env_local` touch only the rows of the envs in their range (plus shared data
/// they only read). When every system is env-local, the whole schedule runs as one parallel pass:
/// each env chunk runs the stages in order, which keeps every dependency (all are within an env)
/// and pays one fork/join per step instead of one per stage.
///
/// The declarations are checked: while a system runs, every column and output buffer it touches
/// must be in its `writes` (mutable access) or in its `reads` or `writes` (const access); an
/// undeclared access fails through IGE_ASSERT, naming the system and the component
/// (engine/access.hpp). A substep loop's members are each checked against their own declaration.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/access.hpp"
#include "engine/component.hpp"
#include "engine/executor.hpp"

namespace ige {

struct SystemDesc {
  std::string name;
  std::vector<ComponentId> reads;
  std::vector<ComponentId> writes;
  std::function<void(int env_begin, int env_end)> fn;
  bool env_local = true;
  int grain = 64;  ///< smallest env chunk worth a task
  /// Envs of uneven cost (a robot in different skills): chunks of `grain` envs are handed out to
  /// threads as they free up instead of one fixed share per thread. Results do not change.
  bool balance = false;
  /// Inside a substep loop (Schedule::add_substeps): runs on substeps k with
  /// k % every == offset (so every = 100, offset = 99 runs after the 100th, 200th, ... substep).
  int every = 1;
  int offset = 0;
  /// The system may touch every component and output buffer (of its env range, when env-local):
  /// the access check lets it through, and it conflicts with every other system, so it runs in a
  /// stage of its own after every earlier system and before every later one. For systems that
  /// hand an env to code that rewrites all of it (BatchEnv's auto-reset calls the scene's
  /// reset_env). `reads` / `writes` then only document it.
  bool exclusive = false;
};

template <class... Cs>
std::vector<ComponentId> ids() {
  return {component_id<Cs>()...};
}

/// True when a and b may not run side by side (always when either is exclusive).
bool conflicts(const SystemDesc& a, const SystemDesc& b);

class Schedule {
 public:
  Schedule() = default;
  Schedule(const Schedule&) = delete;  // substep loops point back into their schedule
  Schedule& operator=(const Schedule&) = delete;

  /// Systems in the order their effects must appear (a later system sees an earlier one's writes
  /// when they conflict).
  void add(SystemDesc system);
  /// A substep loop as one node of the schedule: per env, `count` substeps, each running `body`
  /// in order (a member with `every` = m only on substeps k with k % m == 0). The node reads and
  /// writes the union of its members' components; it is env-local when all members are and
  /// exclusive when any is. Each member is access-checked against its own declaration. Each env
  /// runs all its substeps before the next env starts (one physics world stays in cache), which
  /// keeps every dependency: members only touch their own env's rows.
  void add_substeps(std::string name, int count, std::vector<SystemDesc> body);
  /// Computes the stages; called by run() if needed.
  void build();

  /// Runs every system once over envs [0, num_envs).
  void run(Executor& exec, int num_envs);
  /// Runs every system once over envs [env_begin, env_end) on the calling thread, stage by stage:
  /// what run() would do to those envs (every system must be env-local). Calls for disjoint env
  /// ranges may run side by side once build() has run (a resume replays each env's episode this
  /// way).
  void run_envs(int env_begin, int env_end);

  /// stages()[k] lists the indices of the systems in stage k.
  const std::vector<std::vector<int>>& stages();
  const std::vector<SystemDesc>& systems() const { return systems_; }
  /// The members of a substep loop, by the loop node's index in systems(); empty for others.
  const std::vector<SystemDesc>& substep_members(int system) const;

  /// Calls `f(env, substep)` after every substep of every substep loop (k = 0 .. count - 1), per
  /// env, on the thread that runs it; empty: none. For code that watches inside a step without
  /// changing it (`ige render --every`, frames between decisions): `f` must only read, and runs
  /// outside the access check (it is no system). Costs one test per substep when empty.
  void set_substep_observer(std::function<void(int env, int substep)> f) {
    observer_ = std::move(f);
  }

  /// Profiling: with it on, every system call (substep members included) adds its wall time to
  /// the system's total (summed over threads). For benches; it costs two clock reads per call.
  void set_profiling(bool on) { profiling_ = on; }
  void reset_profile();
  /// Seconds per system name since the last reset_profile(), in schedule order (loop members
  /// after their loop node, which counts their total).
  std::vector<std::pair<std::string, double>> profile() const;
  bool fused() {
    build();
    return fused_;
  }
  /// Force the staged path even when fusion is possible (tests compare the two).
  void set_fusion(bool allowed) {
    fusion_allowed_ = allowed;
    built_ = false;
  }

 private:
  struct Loop {
    int count = 1;
    std::vector<SystemDesc> members;
    std::vector<int> slot;  // profile slot per member
  };
  void call(const SystemDesc& s, int slot, int b, int e) const;
  void run_loop(const Loop& loop, int b, int e) const;
  int new_slot(const SystemDesc& system);

  std::vector<SystemDesc> systems_;
  std::vector<int> slot_of_system_;           // profile slot per system
  std::vector<int> loop_of_system_;           // index into loops_, or -1
  std::vector<std::unique_ptr<Loop>> loops_;  // stable addresses
  std::vector<std::string> slot_names_;
  std::vector<AccessSet> slot_access_;  // what the system or member of each slot may touch
  std::unique_ptr<std::atomic<int64_t>[]> slot_ns_;  // nanoseconds per slot
  int slot_capacity_ = 0;
  bool profiling_ = false;
  std::function<void(int, int)> observer_;
  std::vector<std::vector<int>> stages_;
  bool built_ = false;
  bool fused_ = false;
  bool fusion_allowed_ = true;
};

}  // namespace ige
