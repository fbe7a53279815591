#pragma once
/// Archetype tables: one contiguous, 64-byte aligned array per component column.
///
/// A per-env table holds the rows of *all* env instances, env-major: env e owns rows
/// [e * rows_per_env, (e + 1) * rows_per_env). Thousands of tiny envs are therefore one table with
/// long columns, and a system over an env range touches one contiguous slice of each column.
/// A shared table holds rows that every env instance sees, stored once. A row is addressed by
/// (table, row); tables are made once, with fixed capacities, and rows are never added or removed,
/// so no entity ids are handed out.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/access.hpp"
#include "engine/component.hpp"
#include "engine/error.hpp"

namespace ige {

class Table {
 public:
  Table(std::string name, std::vector<ComponentId> components, int num_envs, int rows_per_env,
        bool shared);
  Table(const Table&) = delete;
  Table& operator=(const Table&) = delete;
  Table(Table&&) = default;
  Table& operator=(Table&&) = default;

  const std::string& name() const { return name_; }
  bool shared() const { return shared_; }
  size_t rows() const { return rows_; }
  int rows_per_env() const { return rows_per_env_; }
  bool has(ComponentId id) const { return column_index(id) >= 0; }
  const std::vector<ComponentId>& components() const { return components_; }

  /// The whole column of component T (asserts the table has it). Inside a system, T must be in
  /// the system's writes (engine/access.hpp).
  template <class T>
  std::span<T> column() {
    const ComponentId id = component_id<T>();
    check_access(id, /*write=*/true);
    return {column_data<T>(id), rows_};
  }
  /// Read-only column T. Inside a system, T must be in the system's reads or writes.
  template <class T>
  std::span<const T> column() const {
    const ComponentId id = component_id<T>();
    check_access(id, /*write=*/false);
    return {column_data<T>(id), rows_};
  }
  /// The slice of column T owned by envs [env_begin, env_end) (checked like column<T>()).
  template <class T>
  std::span<T> env_slice(int env_begin, int env_end) {
    auto all = column<T>();
    size_t rpe = static_cast<size_t>(rows_per_env_);
    return all.subspan(static_cast<size_t>(env_begin) * rpe,
                       static_cast<size_t>(env_end - env_begin) * rpe);
  }

  /// Bytes of component data per row (all columns).
  size_t row_bytes() const;
  /// Raw bytes of column c, for hashing and snapshots.
  std::span<const std::byte> column_bytes(size_t c) const;
  /// Writable raw bytes of column c, for restoring a snapshot (outside any system).
  std::span<std::byte> column_bytes_mut(size_t c);

 private:
  struct AlignedFree {
    void operator()(std::byte* p) const;
  };
  int column_index(ComponentId id) const;
  template <class T>
  T* column_data(ComponentId id) const {
    int c = column_index(id);
    IGE_ASSERT(c >= 0, "table has no such component column");
    return reinterpret_cast<T*>(columns_[static_cast<size_t>(c)].get());
  }

  std::string name_;
  std::vector<ComponentId> components_;  // sorted
  std::vector<std::unique_ptr<std::byte[], AlignedFree>> columns_;
  size_t rows_ = 0;
  int rows_per_env_ = 0;
  bool shared_ = false;
};

}  // namespace ige
