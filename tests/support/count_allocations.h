// Test helper: replaces global operator new/delete to count allocations. Include it in exactly
// one translation unit of a test executable (it defines the replacement functions).
// GCC 12 flags free() inside a replacement operator delete as mismatched when it inlines the
// pair (a false positive: both replacements use malloc/free).
#pragma once
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cstdlib>
#include <new>

namespace shelly::test {
inline std::atomic<long> g_allocations{0};
}  // namespace shelly::test

void* operator new(std::size_t size) {
  ++shelly::test::g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
