#pragma once
/// Entities: a 32-bit index plus a 32-bit generation. A destroyed entity's index is reused with a
/// higher generation, so a stale handle is detected instead of aliasing a new entity.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace ige {

struct Entity {
  uint32_t index = ~0u;
  uint32_t generation = 0;
  friend bool operator==(Entity, Entity) = default;
};

/// Env index of entities that all env instances share (stored once).
inline constexpr int32_t kSharedEnv = -1;

/// Where an entity's components live.
struct EntityLocation {
  uint32_t table = ~0u;
  uint32_t row = ~0u;
  int32_t env = kSharedEnv;
};

/// Hands out entity ids and maps them to their table row. Not thread-safe: entities are created
/// and destroyed between steps, never inside one.
class EntityRegistry {
 public:
  Entity create(EntityLocation where);
  void destroy(Entity e);
  bool alive(Entity e) const;
  /// Location of a live entity (asserts on a stale handle).
  const EntityLocation& location(Entity e) const;
  size_t live_count() const { return live_; }

 private:
  std::vector<uint32_t> generation_;
  std::vector<EntityLocation> location_;
  std::vector<uint8_t> alive_;
  std::vector<uint32_t> free_;
  size_t live_ = 0;
};

}  // namespace ige
