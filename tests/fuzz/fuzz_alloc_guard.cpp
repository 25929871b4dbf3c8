// fuzz_alloc_guard.cpp: replaces the global operator new in the plain fuzz drivers so that one
// allocation above kFuzzAllocationCap fails (see fuzz_common.h). Left out of sanitizer builds,
// whose runtimes own operator new and bound memory themselves.
#include <cstdlib>
#include <new>

#include "fuzz_common.h"

#if defined(__SANITIZE_ADDRESS__)
#define PONY_FUZZ_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer)
#define PONY_FUZZ_SANITIZED 1
#endif
#endif

#ifndef PONY_FUZZ_SANITIZED
// libstdc++ builds new[], delete[] and the nothrow forms on these.
void* operator new(std::size_t n) {
  if (n > pony::fuzz::kFuzzAllocationCap) {
    pony::fuzz::g_allocation_cap_hit = true;
    throw std::bad_alloc();
  }
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#endif
