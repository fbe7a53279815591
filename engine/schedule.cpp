#include "engine/schedule.hpp"

#include <algorithm>

#include "engine/error.hpp"

namespace ige {
namespace {
bool intersects(const std::vector<ComponentId>& a, const std::vector<ComponentId>& b) {
  for (ComponentId x : a)
    if (std::find(b.begin(), b.end(), x) != b.end()) return true;
  return false;
}
}  // namespace

bool conflicts(const SystemDesc& a, const SystemDesc& b) {
  return intersects(a.writes, b.writes) || intersects(a.writes, b.reads) ||
         intersects(a.reads, b.writes);
}

void Schedule::add(SystemDesc system) {
  IGE_ASSERT(static_cast<bool>(system.fn), "a system needs a function");
  systems_.push_back(std::move(system));
  built_ = false;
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

void Schedule::run(Executor& exec, int num_envs) {
  build();
  if (systems_.empty() || num_envs <= 0) return;
  if (fused_) {
    int grain = 1 << 30;
    for (const auto& s : systems_) grain = std::min(grain, s.grain);
    exec.parallel_for(num_envs, grain, [this](int b, int e) {
      for (const auto& stage : stages_)
        for (int i : stage) systems_[static_cast<size_t>(i)].fn(b, e);
    });
    return;
  }
  // Staged: one fork/join per stage; inside a stage every (system, env chunk) pair is a task.
  for (const auto& stage : stages_) {
    if (stage.size() == 1) {
      const SystemDesc& s = systems_[static_cast<size_t>(stage[0])];
      exec.parallel_for(num_envs, s.grain, s.fn);
      continue;
    }
    int chunks = std::max(1, exec.threads());
    int n = static_cast<int>(stage.size()) * chunks;
    exec.parallel_for(n, 1, [&](int b, int e) {
      for (int k = b; k < e; ++k) {
        const SystemDesc& s = systems_[static_cast<size_t>(stage[static_cast<size_t>(k / chunks)])];
        int c = k % chunks;
        int lo = static_cast<int>(static_cast<int64_t>(num_envs) * c / chunks);
        int hi = static_cast<int>(static_cast<int64_t>(num_envs) * (c + 1) / chunks);
        if (lo < hi) s.fn(lo, hi);
      }
    });
  }
}

}  // namespace ige
