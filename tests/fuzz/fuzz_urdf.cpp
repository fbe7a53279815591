// Fuzz target: the URDF loader (systems/physics/urdf.cpp: urdfdom, then our checks) on any bytes
// as the robot file. Bad input must be a UsageError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "engine/error.hpp"
#include "systems/physics/physics.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string xml(reinterpret_cast<const char*>(data), size);
  try {
    (void)ige::physics::parse_urdf(xml, "fuzz.urdf");
  } catch (const ige::UsageError&) {
  }
  return 0;
}
