// The three inline Bullet math functions the physics library makes the executable supply to
// Bullet's shared library (systems/physics/world.cpp): Bullet calls them through the PLT, so the
// copy the dynamic linker finds first is the one Bullet computes with. ROMAN's recorded numbers
// were made with the executable's copies; without the pin a change of inlining in the library
// silently hands Bullet back its own (the dynamic arm's trajectories then differ in their last
// bits).
#include <dlfcn.h>
#include <doctest/doctest.h>

#include <string>

namespace {
int in_this_executable() {
  return 0;
}
}  // namespace

TEST_CASE("the executable supplies the Bullet math that Bullet's shared library interposes") {
  Dl_info self{};
  REQUIRE(dladdr(reinterpret_cast<void*>(&in_this_executable), &self) != 0);
  // operator*(const btMatrix3x3&, const btMatrix3x3&), btTransform::operator*(const btTransform&)
  // const, btTransform::inverse() const.
  for (const std::string name :
       {"_ZmlRK11btMatrix3x3S1_", "_ZNK11btTransformmlERKS_", "_ZNK11btTransform7inverseEv"}) {
    CAPTURE(name);
    void* found = dlsym(RTLD_DEFAULT, name.c_str());
    REQUIRE(found != nullptr);
    Dl_info where{};
    REQUIRE(dladdr(found, &where) != 0);
    const std::string library = where.dli_fname ? where.dli_fname : "";
    CAPTURE(library);
    CHECK(where.dli_fbase == self.dli_fbase);
  }
}
