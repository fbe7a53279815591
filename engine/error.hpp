#pragma once
/// Errors in two tiers (see STYLE.md):
///  - IGE_ASSERT: invariants; stays on in every build type; its handler can be swapped by tests.
///  - UsageError (bad input: the message names the flag or key and what to change) and
///    RuntimeFailure (a file, network or library failing) exceptions: only at the edges
///    (argument and file parsing, I/O); the command line turns them into exit codes 2 and 1.
#include <stdexcept>
#include <string>

namespace ige {

/// Called when an IGE_ASSERT fails. The default prints and aborts; tests install one that throws.
using AssertHandler = void (*)(const char* expr, const char* file, int line, const char* msg);
void set_assert_handler(AssertHandler handler);
[[noreturn]] void assert_failed(const char* expr, const char* file, int line, const char* msg);

/// Thrown for a bad command-line flag or config value; `what()` names the flag and what is allowed.
/// The command line turns it into exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Thrown for a failure outside the program's control (file, network, library) at the edges.
class RuntimeFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace ige

#define IGE_ASSERT(expr, msg)                                          \
  do {                                                                 \
    if (!(expr)) ::ige::assert_failed(#expr, __FILE__, __LINE__, msg); \
  } while (0)
