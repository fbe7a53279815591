#include "engine/schedule.hpp"

#include <algorithm>
#include <chrono>

#include "engine/error.hpp"

namespace ige {
namespace {
bool intersects(const std::vector<ComponentId>& a, const std::vector<ComponentId>& b) {
  for (ComponentId x : a)
    if (std::find(b.begin(), b.end(), x) != b.end()) return true;
  return false;
}
void add_unique(std::vector<ComponentId>& to, const std::vector<ComponentId>& from) {
  for (ComponentId c : from)
    if (std::find(to.begin(), to.end(), c) == to.end()) to.push_back(c);
}
// Profile slots are fixed up front so the counters never move while systems run.
constexpr int kMaxSlots = 256;
}  // namespace

bool conflicts(const SystemDesc& a, const SystemDesc& b) {
  return a.exclusive || b.exclusive || intersects(a.writes, b.writes) ||
         intersects(a.writes, b.reads) || intersects(a.reads, b.writes);
}

int Schedule::new_slot(const SystemDesc& system) {
  if (!slot_ns_) {
    slot_ns_ = std::make_unique<std::atomic<int64_t>[]>(kMaxSlots);
    slot_capacity_ = kMaxSlots;
    for (int i = 0; i < kMaxSlots; ++i) slot_ns_[i].store(0);
  }
  IGE_ASSERT(static_cast<int>(slot_names_.size()) < slot_capacity_,
             "a schedule holds at most 256 systems and substep members");
  slot_names_.push_back(system.name);
  slot_access_.emplace_back(system.name, system.reads, system.writes, system.exclusive);
  return static_cast<int>(slot_names_.size()) - 1;
}

void Schedule::add(SystemDesc system) {
  IGE_ASSERT(static_cast<bool>(system.fn), "a system needs a function");
  slot_of_system_.push_back(new_slot(system));
  loop_of_system_.push_back(-1);
  systems_.push_back(std::move(system));
  built_ = false;
}

void Schedule::add_substeps(std::string name, int count, std::vector<SystemDesc> body) {
  IGE_ASSERT(count >= 1, "a substep loop runs at least once");
  IGE_ASSERT(!body.empty(), "a substep loop needs systems");
  auto loop = std::make_unique<Loop>();
  loop->count = count;
  SystemDesc node;
  node.name = std::move(name);
  node.grain = 1 << 30;
  for (const SystemDesc& s : body) {
    IGE_ASSERT(static_cast<bool>(s.fn), "a system needs a function");
    IGE_ASSERT(s.every >= 1 && s.offset >= 0 && s.offset < s.every,
               "a substep member runs every >= 1 substeps at an offset in [0, every)");
    add_unique(node.reads, s.reads);
    add_unique(node.writes, s.writes);
    node.env_local = node.env_local && s.env_local;
    node.balance = node.balance || s.balance;
    node.exclusive = node.exclusive || s.exclusive;
    node.grain = std::min(node.grain, s.grain);
  }
  // A component both read and written by the loop is a write.
  std::erase_if(node.reads, [&](ComponentId c) {
    return std::find(node.writes.begin(), node.writes.end(), c) != node.writes.end();
  });
  const Loop* l = loop.get();
  node.fn = [this, l](int b, int e) { run_loop(*l, b, e); };
  add(std::move(node));  // the node's slot comes before its members'
  for (const SystemDesc& s : body) loop->slot.push_back(new_slot(s));
  loop->members = std::move(body);
  loop_of_system_.back() = static_cast<int>(loops_.size());
  loops_.push_back(std::move(loop));
}

const std::vector<SystemDesc>& Schedule::substep_members(int system) const {
  static const std::vector<SystemDesc> kNone;
  int l = loop_of_system_[static_cast<size_t>(system)];
  return l < 0 ? kNone : loops_[static_cast<size_t>(l)]->members;
}

// Every system call goes through here: the thread names the running system (its slot's access
// set) for the access check, and restores the caller's (a substep loop's node) afterwards.
void Schedule::call(const SystemDesc& s, int slot, int b, int e) const {
  RunningSystemScope running(&slot_access_[static_cast<size_t>(slot)]);
  if (!profiling_) {
    s.fn(b, e);
    return;
  }
  auto t0 = std::chrono::steady_clock::now();
  s.fn(b, e);
  auto ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0)
          .count();
  slot_ns_[slot].fetch_add(ns, std::memory_order_relaxed);
}

// Per env, every substep in order: one env's data (a physics world) stays in cache for the whole
// loop, and members only touch their own env's rows, so the order across envs does not matter.
void Schedule::run_loop(const Loop& loop, int b, int e) const {
  const size_t m = loop.members.size();
  for (int i = b; i < e; ++i)
    for (int k = 0; k < loop.count; ++k) {
      for (size_t j = 0; j < m; ++j) {
        const SystemDesc& s = loop.members[j];
        if (k % s.every == s.offset) call(s, loop.slot[j], i, i + 1);
      }
      if (observer_) {
        RunningSystemScope outside(nullptr);
        observer_(i, k);
      }
    }
}

void Schedule::reset_profile() {
  for (size_t i = 0; i < slot_names_.size(); ++i) slot_ns_[i].store(0);
}

std::vector<std::pair<std::string, double>> Schedule::profile() const {
  std::vector<std::pair<std::string, double>> out;
  for (size_t i = 0; i < slot_names_.size(); ++i)
    out.emplace_back(slot_names_[i], 1e-9 * static_cast<double>(slot_ns_[i].load()));
  return out;
}

void Schedule::build() {
  if (built_) return;
  std::vector<int> stage_of(systems_.size(), 0);
  int nstages = 0;
  for (size_t i = 0; i < systems_.size(); ++i) {
    int s = 0;
    for (size_t j = 0; j < i; ++j)
      if (conflicts(systems_[i], systems_[j])) s = std::max(s, stage_of[j] + 1);
    stage_of[i] = s;
    nstages = std::max(nstages, s + 1);
  }
  stages_.assign(static_cast<size_t>(nstages), {});
  for (size_t i = 0; i < systems_.size(); ++i)
    stages_[static_cast<size_t>(stage_of[i])].push_back(static_cast<int>(i));
  fused_ = fusion_allowed_ && std::all_of(systems_.begin(), systems_.end(),
                                          [](const SystemDesc& s) { return s.env_local; });
  built_ = true;
}

const std::vector<std::vector<int>>& Schedule::stages() {
  build();
  return stages_;
}

void Schedule::run_envs(int env_begin, int env_end) {
  build();
  IGE_ASSERT(std::all_of(systems_.begin(), systems_.end(),
                         [](const SystemDesc& s) { return s.env_local; }),
             "run_envs needs a schedule of env-local systems");
  if (env_begin >= env_end) return;
  for (const auto& stage : stages_)
    for (int i : stage)
      call(systems_[static_cast<size_t>(i)], slot_of_system_[static_cast<size_t>(i)], env_begin,
           env_end);
}

void Schedule::run(Executor& exec, int num_envs) {
  build();
  if (systems_.empty() || num_envs <= 0) return;
  if (fused_) {
    int grain = 1 << 30;
    bool balance = false;
    for (const auto& s : systems_) {
      grain = std::min(grain, s.grain);
      balance = balance || s.balance;
    }
    exec.parallel_for(
        num_envs, grain,
        [this](int b, int e) {
          for (const auto& stage : stages_)
            for (int i : stage)
              call(systems_[static_cast<size_t>(i)], slot_of_system_[static_cast<size_t>(i)], b, e);
        },
        balance);
    return;
  }
  // Staged: one fork/join per stage; inside a stage every (system, env chunk) pair is a task.
  for (const auto& stage : stages_) {
    if (stage.size() == 1) {
      const size_t i = static_cast<size_t>(stage[0]);
      const SystemDesc& s = systems_[i];
      const int slot = slot_of_system_[i];
      exec.parallel_for(
          num_envs, s.grain, [&](int b, int e) { call(s, slot, b, e); }, s.balance);
      continue;
    }
    int chunks = std::max(1, exec.threads());
    int n = static_cast<int>(stage.size()) * chunks;
    exec.parallel_for(n, 1, [&](int b, int e) {
      for (int k = b; k < e; ++k) {
        const size_t i = static_cast<size_t>(stage[static_cast<size_t>(k / chunks)]);
        int c = k % chunks;
        int lo = static_cast<int>(static_cast<int64_t>(num_envs) * c / chunks);
        int hi = static_cast<int>(static_cast<int64_t>(num_envs) * (c + 1) / chunks);
        if (lo < hi) call(systems_[i], slot_of_system_[i], lo, hi);
      }
    });
  }
}

}  // namespace ige
