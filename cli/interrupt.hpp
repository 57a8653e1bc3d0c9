#pragma once
// SIGINT/SIGTERM for every command that can be interrupted (docs/cli.md, exit 3): while a
// StopOnSignal is alive, a signal only sets the flag, and the command stops at its next check,
// keeps what it has done and exits 3. The one place flexid installs these handlers.
#include <atomic>

namespace flexid::cli {

/// Set by SIGINT or SIGTERM while a StopOnSignal is alive.
std::atomic<bool>& stop_flag();
inline bool stop_requested() { return stop_flag().load(std::memory_order_relaxed); }

/// Installs the handlers (and clears the flag); the destructor restores the previous ones.
class StopOnSignal {
 public:
  StopOnSignal();
  ~StopOnSignal();
  StopOnSignal(const StopOnSignal&) = delete;
  StopOnSignal& operator=(const StopOnSignal&) = delete;

 private:
  void (*previous_int_)(int);
  void (*previous_term_)(int);
};

}  // namespace flexid::cli
