#pragma once
// Counting the heap allocations a piece of code makes, for the tests that show a hot path does
// not allocate (tests/rig/no_allocation_test.cpp: the 1 kHz loop; tests/ident: the fits'
// iterations). Linking flexid_test_allocation_counter interposes malloc and friends for the
// test binary (forwarding to glibc's __libc_* entry points, as Drake's LimitMalloc does);
// allocations are counted on the calling thread only. Eigen's heap and operator new go through
// malloc too, so they are seen.
#include <cstddef>
#include <utility>

namespace flexid::test {

/// False in sanitizer builds, whose runtime owns malloc: there nothing is counted.
bool allocation_counting_available();

struct AllocationCount {
  long all = 0;    ///< Every malloc, calloc, realloc and aligned allocation.
  long large = 0;  ///< Those of at least the large_bytes given.
};

void start_counting_allocations(std::size_t large_bytes);
AllocationCount stop_counting_allocations();

/// Allocations made by this thread while f runs.
template <class F>
AllocationCount allocations_of(F&& f, std::size_t large_bytes = 64 * 1024) {
  start_counting_allocations(large_bytes);
  std::forward<F>(f)();
  return stop_counting_allocations();
}

}  // namespace flexid::test
