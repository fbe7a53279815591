#pragma once
/// Declared access, checked. While a system runs (Schedule::run, and each member of a substep
/// loop), this thread names the running system's AccessSet; every column access (Table::column,
/// so World::column too) and every BatchEnv buffer accessor asks it whether the system declared
/// the component: a mutable access needs it in `writes`, a const one in `reads` or `writes`. An
/// undeclared access fails through IGE_ASSERT's handler, naming the system and the component.
/// Outside any system (reset, tests, apps reading state) nothing is checked.
///
/// The check is on in every build: outside systems it is one thread-local pointer test, inside a
/// bit test in the system's precomputed sets.
#include <cstdint>
#include <string>
#include <vector>

#include "engine/component.hpp"

namespace ige {

/// What one system may touch, as bitsets over component ids (built once, when it is added).
class AccessSet {
 public:
  AccessSet() = default;
  /// `exclusive`: the system may touch every component (see SystemDesc::exclusive).
  AccessSet(std::string system, const std::vector<ComponentId>& reads,
            const std::vector<ComponentId>& writes, bool exclusive);

  const std::string& system() const { return system_; }
  bool exclusive() const { return exclusive_; }
  /// Declared in reads or writes (or the system is exclusive).
  bool may_read(ComponentId id) const { return exclusive_ || test(read_bits_, id); }
  /// Declared in writes (or the system is exclusive).
  bool may_write(ComponentId id) const { return exclusive_ || test(write_bits_, id); }

 private:
  static bool test(const std::vector<uint64_t>& bits, ComponentId id) {
    size_t w = id >> 6;
    return w < bits.size() && ((bits[w] >> (id & 63)) & 1) != 0;
  }
  std::string system_;
  std::vector<uint64_t> read_bits_;   // reads and writes
  std::vector<uint64_t> write_bits_;  // writes
  bool exclusive_ = false;
};

namespace detail {
inline thread_local const AccessSet* t_running = nullptr;
[[noreturn]] void access_violation(const AccessSet& running, ComponentId id, bool write);
}  // namespace detail

/// The access set of the system running on this thread; null outside systems.
inline const AccessSet* running_system() {
  return detail::t_running;
}

/// Names `running` as the system running on this thread for the scope's lifetime, then restores
/// the previous one (scopes nest: a substep loop's members inside the loop's node).
class RunningSystemScope {
 public:
  explicit RunningSystemScope(const AccessSet* running) : previous_(detail::t_running) {
    detail::t_running = running;
  }
  ~RunningSystemScope() { detail::t_running = previous_; }
  RunningSystemScope(const RunningSystemScope&) = delete;
  RunningSystemScope& operator=(const RunningSystemScope&) = delete;

 private:
  const AccessSet* previous_;
};

/// Asserts that the running system, if any, declared component `id`: in its writes when `write`,
/// in its reads or writes otherwise.
inline void check_access(ComponentId id, bool write) {
  const AccessSet* running = detail::t_running;
  if (running != nullptr && !(write ? running->may_write(id) : running->may_read(id)))
    detail::access_violation(*running, id, write);
}
/// check_access for component (or buffer tag) T.
template <class T>
void check_access(bool write) {
  if (detail::t_running != nullptr) check_access(component_id<T>(), write);
}

}  // namespace ige
