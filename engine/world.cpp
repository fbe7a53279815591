#include "engine/world.hpp"

#include <cstring>

#include "engine/error.hpp"
#include "engine/hash.hpp"

namespace ige {

World::World(int num_envs) : num_envs_(num_envs) {
  IGE_ASSERT(num_envs > 0, "a world needs at least one env instance");
}

TableId World::add_table(std::string name, std::vector<ComponentId> components, int rows,
                         bool shared) {
  IGE_ASSERT(rows >= 0, "negative row count");
  auto id = static_cast<TableId>(tables_.size());
  tables_.push_back(
      std::make_unique<Table>(std::move(name), std::move(components), num_envs_, rows, shared));
  return id;
}

TableId World::table_holding(ComponentId id) const {
  TableId found = static_cast<TableId>(tables_.size());
  for (TableId t = 0; t < tables_.size(); ++t) {
    if (!tables_[t]->has(id)) continue;
    IGE_ASSERT(found == tables_.size(),
               (std::string("tables ") + tables_[found]->name() + " and " + tables_[t]->name() +
                " both hold " + component_info(id).name + ": a system cannot tell which it means")
                   .c_str());
    found = t;
  }
  IGE_ASSERT(found < tables_.size(),
             (std::string("no table holds ") + component_info(id).name).c_str());
  return found;
}

uint64_t World::state_hash() const {
  StateHasher h;
  for (const auto& t : tables_) {
    h.add(t->rows());
    for (size_t c = 0; c < t->components().size(); ++c) {
      auto bytes = t->column_bytes(c);
      h.add_bytes(bytes.data(), bytes.size());
    }
  }
  return h.digest();
}

void World::save(ByteWriter& w) const {
  w.put<uint64_t>(tables_.size());
  for (const auto& t : tables_) {
    w.put_string(t->name());
    w.put<uint64_t>(t->components().size());
    for (size_t c = 0; c < t->components().size(); ++c) {
      w.put_string(component_info(t->components()[c]).name);
      auto bytes = t->column_bytes(c);
      w.put_span(bytes);
    }
  }
}

void World::load(ByteReader& r) {
  if (r.get<uint64_t>() != tables_.size()) r.fail("its scene has another set of tables");
  for (const auto& t : tables_) {
    if (r.get_string() != t->name())
      r.fail("its tables differ from this scene's (" + t->name() + ")");
    if (r.get<uint64_t>() != t->components().size())
      r.fail("table " + t->name() + " has other columns");
    for (size_t c = 0; c < t->components().size(); ++c) {
      if (r.get_string() != component_info(t->components()[c]).name)
        r.fail("table " + t->name() + " has other columns");
      r.get_into(t->column_bytes_mut(c), t->name().c_str());
    }
  }
}

// Env `env` owns rows [env * rows_per_env, (env + 1) * rows_per_env) of every per-env table; its
// state is those slices of every column, in table and column order.
void World::save_env(int env, std::string& out) const {
  out.clear();
  for (const auto& t : tables_) {
    if (t->shared()) continue;
    for (size_t c = 0; c < t->components().size(); ++c) {
      auto bytes = t->column_bytes(c);
      const size_t slice = bytes.size() / static_cast<size_t>(num_envs_);
      out.append(reinterpret_cast<const char*>(bytes.data()) + static_cast<size_t>(env) * slice,
                 slice);
    }
  }
}

void World::load_env(int env, std::string_view in) {
  size_t pos = 0;
  for (auto& t : tables_) {
    if (t->shared()) continue;
    for (size_t c = 0; c < t->components().size(); ++c) {
      auto bytes = t->column_bytes_mut(c);
      const size_t slice = bytes.size() / static_cast<size_t>(num_envs_);
      IGE_ASSERT(pos + slice <= in.size(), "load_env: rows of another World's layout");
      std::memcpy(bytes.data() + static_cast<size_t>(env) * slice, in.data() + pos, slice);
      pos += slice;
    }
  }
  IGE_ASSERT(pos == in.size(), "load_env: rows of another World's layout");
}

uint64_t World::env_hash(int env) const {
  std::string rows;
  save_env(env, rows);
  StateHasher h;
  h.add_bytes(rows.data(), rows.size());
  return h.digest();
}

double World::bytes_per_env() const {
  double total = 0;
  for (const auto& t : tables_) {
    total += static_cast<double>(t->row_bytes()) * static_cast<double>(t->rows());
  }
  return total / num_envs_;
}

}  // namespace ige
