#include "engine/component.hpp"

#include <deque>
#include <mutex>

#include "engine/error.hpp"

namespace ige {
namespace {
std::mutex g_mutex;
std::deque<ComponentInfo>& infos() {
  static std::deque<ComponentInfo> v;  // deque: references stay valid as it grows
  return v;
}
}  // namespace

ComponentId detail::register_component(const ComponentInfo& info) {
  std::lock_guard lock(g_mutex);
  infos().push_back(info);
  return static_cast<ComponentId>(infos().size() - 1);
}

const ComponentInfo& component_info(ComponentId id) {
  std::lock_guard lock(g_mutex);
  IGE_ASSERT(id < infos().size(), "unknown component id");
  return infos()[id];
}

}  // namespace ige
