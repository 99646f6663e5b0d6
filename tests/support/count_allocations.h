// Test helper: counts every heap allocation of the test executable — global operator new AND
// the C allocator (malloc, calloc, realloc, aligned_alloc, posix_memalign, memalign), which is
// what Eigen allocates with. Include it in exactly one translation unit of a test executable
// (it defines the replacement functions).
//
// Plain builds interpose the C allocator by defining it here and forwarding to glibc's
// __libc_* entry points. Under ASan/TSan the sanitizer owns malloc, so the sanitizer's own
// allocation hook (__sanitizer_install_malloc_and_free_hooks) counts instead: the counter sees
// the same allocations either way (tests/support's own test checks that both operator new and
// a raw malloc, and an Eigen::VectorXd, are counted).
//
// GCC 12 flags free() inside a replacement operator delete as mismatched when it inlines the
// pair (a false positive: both replacements use malloc/free).
#pragma once
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SHELLY_COUNT_WITH_SANITIZER_HOOK 1
// From the sanitizer runtime's allocator interface (GCC installs no header for it).
extern "C" int __sanitizer_install_malloc_and_free_hooks(
    void (*malloc_hook)(const volatile void*, std::size_t), void (*free_hook)(const volatile void*));
#endif

namespace shelly::test {
/// Every operator new and every C allocation since the start of the process.
inline std::atomic<long> g_allocations{0};
}  // namespace shelly::test

#ifdef SHELLY_COUNT_WITH_SANITIZER_HOOK
namespace shelly::test::internal {
inline void CountMalloc(const volatile void*, std::size_t) { ++g_allocations; }
inline void IgnoreFree(const volatile void*) {}
inline const int kHooksInstalled = __sanitizer_install_malloc_and_free_hooks(CountMalloc, IgnoreFree);
}  // namespace shelly::test::internal
// operator new goes through the sanitizer's malloc, which the hook counts.
#else
extern "C" {
void* __libc_malloc(std::size_t) noexcept;
void* __libc_calloc(std::size_t, std::size_t) noexcept;
void* __libc_realloc(void*, std::size_t) noexcept;
void* __libc_memalign(std::size_t, std::size_t) noexcept;
void __libc_free(void*) noexcept;

void* malloc(std::size_t size) noexcept {
  ++shelly::test::g_allocations;
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  ++shelly::test::g_allocations;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  ++shelly::test::g_allocations;
  return __libc_realloc(p, size);
}
void* memalign(std::size_t alignment, std::size_t size) noexcept {
  ++shelly::test::g_allocations;
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  ++shelly::test::g_allocations;
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) noexcept {
  ++shelly::test::g_allocations;
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
void free(void* p) noexcept { __libc_free(p); }
}  // extern "C"

// operator new: counted once here, then allocated with the uncounted glibc entry point.
void* operator new(std::size_t size) {
  ++shelly::test::g_allocations;
  if (void* p = __libc_malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  ++shelly::test::g_allocations;
  if (void* p = __libc_malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete[](void* p) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t) noexcept { __libc_free(p); }
#endif
