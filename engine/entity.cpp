#include "engine/entity.hpp"

#include "engine/error.hpp"

namespace ige {

Entity EntityRegistry::create(EntityLocation where) {
  uint32_t index;
  if (!free_.empty()) {
    index = free_.back();
    free_.pop_back();
  } else {
    index = static_cast<uint32_t>(generation_.size());
    generation_.push_back(0);
    location_.emplace_back();
    alive_.push_back(0);
  }
  location_[index] = where;
  alive_[index] = 1;
  ++live_;
  return Entity{index, generation_[index]};
}

void EntityRegistry::destroy(Entity e) {
  IGE_ASSERT(alive(e), "destroy of a dead or stale entity");
  alive_[e.index] = 0;
  ++generation_[e.index];
  free_.push_back(e.index);
  --live_;
}

bool EntityRegistry::alive(Entity e) const {
  return e.index < generation_.size() && alive_[e.index] && generation_[e.index] == e.generation;
}

const EntityLocation& EntityRegistry::location(Entity e) const {
  IGE_ASSERT(alive(e), "location of a dead or stale entity");
  return location_[e.index];
}

}  // namespace ige
