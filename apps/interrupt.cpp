#include "apps/interrupt.hpp"

#include <unistd.h>

namespace ige::app {
namespace {

volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_signal(int sig) {
  if (g_signal != 0) _exit(128 + sig);  // the second one: at once
  g_signal = sig;
  static const char msg[] =
      "\nige: stopping at the end of the current update (again to quit at once)\n";
  [[maybe_unused]] ssize_t w = ::write(2, msg, sizeof msg - 1);
}

}  // namespace

InterruptGuard::InterruptGuard() {
  g_signal = 0;
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGINT, &sa, &old_int_);
  sigaction(SIGTERM, &sa, &old_term_);
}

InterruptGuard::~InterruptGuard() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

bool InterruptGuard::requested() {
  return g_signal != 0;
}

int InterruptGuard::exit_code() {
  return g_signal != 0 ? 128 + g_signal : 0;
}

}  // namespace ige::app
