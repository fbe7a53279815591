#include "engine/error.hpp"

#include <atomic>
#include <cstdio>
#include <cstdlib>

namespace ige {
namespace {
void default_handler(const char* expr, const char* file, int line, const char* msg) {
  std::fprintf(stderr, "ige: internal assertion failed: %s (%s) at %s:%d\n", msg, expr, file, line);
}
std::atomic<AssertHandler> g_handler{&default_handler};
}  // namespace

void set_assert_handler(AssertHandler handler) {
  g_handler.store(handler ? handler : &default_handler);
}

void assert_failed(const char* expr, const char* file, int line, const char* msg) {
  g_handler.load()(expr, file, line, msg);
  std::abort();  // a handler that returns still stops the program
}

}  // namespace ige
