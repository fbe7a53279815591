#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include "engine/error.hpp"
#include "tests/common/helpers.hpp"

namespace {
void throwing_handler(const char* expr, const char* file, int line, const char* msg) {
  throw ige::test::AssertFired(std::string(msg) + " (" + expr + ") at " + file + ":" +
                               std::to_string(line));
}
}  // namespace

int main(int argc, char** argv) {
  // Invariant failures become exceptions a test can expect (like Jolt's ExpectAssert).
  ige::set_assert_handler(&throwing_handler);
  doctest::Context ctx(argc, argv);
  return ctx.run();
}
