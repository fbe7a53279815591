#include "engine/access.hpp"

#include <cxxabi.h>

#include <algorithm>
#include <cstdlib>
#include <memory>

#include "engine/error.hpp"

namespace ige {
namespace {
std::vector<uint64_t> bitset_of(const std::vector<ComponentId>& ids) {
  ComponentId top = 0;
  for (ComponentId c : ids) top = std::max(top, c);
  std::vector<uint64_t> bits(ids.empty() ? 0 : top / 64 + 1, 0);
  for (ComponentId c : ids) bits[c / 64] |= uint64_t{1} << (c % 64);
  return bits;
}
std::string demangle(const char* mangled) {
  int status = 0;
  std::unique_ptr<char, void (*)(void*)> s(abi::__cxa_demangle(mangled, nullptr, nullptr, &status),
                                           &std::free);
  return status == 0 && s ? std::string(s.get()) : std::string(mangled);
}
}  // namespace

AccessSet::AccessSet(std::string system, const std::vector<ComponentId>& reads,
                     const std::vector<ComponentId>& writes, bool exclusive)
    : system_(std::move(system)), exclusive_(exclusive) {
  std::vector<ComponentId> all = reads;
  all.insert(all.end(), writes.begin(), writes.end());
  read_bits_ = bitset_of(all);
  write_bits_ = bitset_of(writes);
}

void detail::access_violation(const AccessSet& running, ComponentId id, bool write) {
  const std::string component = demangle(component_info(id).name);
  std::string msg = "system '" + running.system() + "' ";
  if (!write)
    msg += "reads " + component + " but declares it in neither its reads nor its writes";
  else if (running.may_read(id))
    msg += "takes mutable access to " + component +
           ", which it declares only in its reads (read it through the const World::column, or "
           "declare the write)";
  else
    msg += "writes " + component + " but does not declare it in its writes";
  assert_failed("the running system declared this access", __FILE__, __LINE__, msg.c_str());
}

}  // namespace ige
