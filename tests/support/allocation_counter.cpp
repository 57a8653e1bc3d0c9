// The malloc interposition behind flexid_test/allocation_counter.hpp.
#include "flexid_test/allocation_counter.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define FLEXID_COUNT_MALLOC 0  // ASan owns malloc.
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FLEXID_COUNT_MALLOC 0
#endif
#endif
#ifndef FLEXID_COUNT_MALLOC
#define FLEXID_COUNT_MALLOC 1
#endif

namespace {
// Initial-exec TLS in the executable (this library is static): reading it never allocates, so
// there is no recursion into malloc.
thread_local bool t_counting = false;
thread_local std::size_t t_large_bytes = 0;
thread_local flexid::test::AllocationCount t_count;

inline void count(std::size_t bytes) {
  if (!t_counting) return;
  ++t_count.all;
  if (bytes >= t_large_bytes) ++t_count.large;
}
}  // namespace

#if FLEXID_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) noexcept {
  count(n);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) noexcept {
  count(n * s);
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) noexcept {
  count(n);
  return __libc_realloc(p, n);
}
void* memalign(std::size_t a, std::size_t n) noexcept {
  count(n);
  return __libc_memalign(a, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) noexcept {
  count(n);
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) noexcept {
  count(n);
  *out = __libc_memalign(a, n);
  return *out ? 0 : 12;  // ENOMEM
}
void free(void* p) noexcept { __libc_free(p); }
}
#endif

namespace flexid::test {

bool allocation_counting_available() { return FLEXID_COUNT_MALLOC != 0; }

void start_counting_allocations(std::size_t large_bytes) {
  t_count = {};
  t_large_bytes = large_bytes;
  t_counting = true;
}

AllocationCount stop_counting_allocations() {
  t_counting = false;
  return t_count;
}

}  // namespace flexid::test
