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
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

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
};

template <class... Cs>
std::vector<ComponentId> ids() {
  return {component_id<Cs>()...};
}

/// True when a and b may not run side by side.
bool conflicts(const SystemDesc& a, const SystemDesc& b);

class Schedule {
 public:
  /// Systems in the order their effects must appear (a later system sees an earlier one's writes
  /// when they conflict).
  void add(SystemDesc system);
  /// Computes the stages; called by run() if needed.
  void build();

  /// Runs every system once over envs [0, num_envs).
  void run(Executor& exec, int num_envs);

  /// stages()[k] lists the indices of the systems in stage k.
  const std::vector<std::vector<int>>& stages();
  const std::vector<SystemDesc>& systems() const { return systems_; }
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
  std::vector<SystemDesc> systems_;
  std::vector<std::vector<int>> stages_;
  bool built_ = false;
  bool fused_ = false;
  bool fusion_allowed_ = true;
};

}  // namespace ige
