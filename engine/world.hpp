#pragma once
/// The World: the batch of env instances. It owns the archetype tables; a scene creates its tables
/// once (capacity fixed up front), so nothing allocates inside a step. A row is addressed by its
/// table and index (env e owns rows [e * rows_per_env, (e + 1) * rows_per_env) of a per-env
/// table); rows are never created or destroyed after that, so there are no entity ids.
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "engine/component.hpp"
#include "engine/snapshot.hpp"
#include "engine/table.hpp"

namespace ige {

using TableId = uint32_t;

class World {
 public:
  explicit World(int num_envs);

  int num_envs() const { return num_envs_; }

  /// A table with `rows_per_env` rows of components Cs... in every env instance.
  template <class... Cs>
  TableId create_table(std::string name, int rows_per_env) {
    return add_table(std::move(name), {component_id<Cs>()...}, rows_per_env, false);
  }
  /// A table of `rows` rows shared by all env instances (stored once).
  template <class... Cs>
  TableId create_shared_table(std::string name, int rows) {
    return add_table(std::move(name), {component_id<Cs>()...}, rows, true);
  }

  /// The one table that holds T (asserts when none or several do): where a system that names T
  /// finds its rows (engine/env_system.hpp).
  template <class T>
  TableId table_of() const {
    return table_holding(component_id<T>());
  }
  TableId table_holding(ComponentId id) const;

  Table& table(TableId id) { return *tables_[id]; }
  const Table& table(TableId id) const { return *tables_[id]; }
  size_t table_count() const { return tables_.size(); }

  /// Column T of table `id`, all envs. Inside a system (Schedule::run) T must be in the system's
  /// writes; read through the const overload what it only reads (engine/access.hpp).
  template <class T>
  std::span<T> column(TableId id) {
    return tables_[id]->column<T>();
  }
  /// Read-only column T of table `id`, all envs. Inside a system T must be in its reads or writes.
  template <class T>
  std::span<const T> column(TableId id) const {
    return static_cast<const Table&>(*tables_[id]).column<T>();
  }

  /// Hash of every column of every table, in table and column order; equal for equal states.
  uint64_t state_hash() const;
  /// Every column of every table (with the table and component names, so a snapshot of another
  /// scene or build is refused), for ige train's resume file.
  void save(ByteWriter& w) const;
  /// Restores what save() wrote; throws UsageError when the tables or columns differ.
  void load(ByteReader& r);
  /// The rows env `env` owns in every per-env table (shared tables are left out), as raw bytes in
  /// table and column order: one env's state, for a resume that replays its episode.
  void save_env(int env, std::string& out) const;
  /// Restores what save_env wrote for an env of this World's layout (asserts the size).
  void load_env(int env, std::string_view bytes);
  /// Hash of the rows env `env` owns (equal for equal rows).
  uint64_t env_hash(int env) const;
  /// Bytes of component storage per env instance: per-env rows plus the shared rows / num_envs.
  double bytes_per_env() const;

 private:
  TableId add_table(std::string name, std::vector<ComponentId> components, int rows, bool shared);

  int num_envs_;
  std::vector<std::unique_ptr<Table>> tables_;
};

}  // namespace ige
