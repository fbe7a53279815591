#include "engine/table.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <new>

namespace ige {

void Table::AlignedFree::operator()(std::byte* p) const {
  std::free(p);
}

Table::Table(std::string name, std::vector<ComponentId> components, int num_envs, int rows_per_env,
             bool shared)
    : name_(std::move(name)),
      components_(std::move(components)),
      rows_per_env_(rows_per_env),
      shared_(shared) {
  std::sort(components_.begin(), components_.end());
  IGE_ASSERT(std::adjacent_find(components_.begin(), components_.end()) == components_.end(),
             "a component appears twice in one table");
  rows_ = shared ? static_cast<size_t>(rows_per_env)
                 : static_cast<size_t>(rows_per_env) * static_cast<size_t>(num_envs);
  for (ComponentId id : components_) {
    const ComponentInfo& info = component_info(id);
    size_t bytes = std::max<size_t>(64, (info.size * rows_ + 63) / 64 * 64);
    auto* p = static_cast<std::byte*>(std::aligned_alloc(64, bytes));
    if (!p) throw std::bad_alloc();
    std::memset(p, 0, bytes);
    for (size_t r = 0; r < rows_; ++r)
      std::memcpy(p + r * info.size, info.default_value, info.size);
    columns_.emplace_back(p);
  }
}

int Table::column_index(ComponentId id) const {
  auto it = std::lower_bound(components_.begin(), components_.end(), id);
  if (it == components_.end() || *it != id) return -1;
  return static_cast<int>(it - components_.begin());
}

size_t Table::row_bytes() const {
  size_t b = 0;
  for (ComponentId id : components_) b += component_info(id).size;
  return b;
}

std::span<std::byte> Table::column_bytes_mut(size_t c) {
  return {columns_[c].get(), component_info(components_[c]).size * rows_};
}

std::span<const std::byte> Table::column_bytes(size_t c) const {
  return {columns_[c].get(), component_info(components_[c]).size * rows_};
}

}  // namespace ige
