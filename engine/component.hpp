#pragma once
/// Component type ids. A component is a trivially copyable struct; its id is assigned on first use
/// (process-wide, thread-safe) and names a column in any table that holds it.
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <type_traits>
#include <typeinfo>

namespace ige {

using ComponentId = uint32_t;

struct ComponentInfo {
  size_t size = 0;
  size_t align = 0;
  const char* name = "";
  const void* default_value = nullptr;  // bytes of T{} copied into every new row
};

namespace detail {
ComponentId register_component(const ComponentInfo& info);
}
/// Size, alignment and (mangled) name of a registered component id.
const ComponentInfo& component_info(ComponentId id);

/// The id of component type T. Components must be trivially copyable: tables move them as bytes
/// and the state hash reads them as bytes, so they must also have no padding.
template <class T>
ComponentId component_id() {
  static_assert(std::is_trivially_copyable_v<T>, "components are plain structs");
  static const T kDefault{};
  static const ComponentId id =
      detail::register_component(ComponentInfo{sizeof(T), alignof(T), typeid(T).name(), &kDefault});
  return id;
}

}  // namespace ige
