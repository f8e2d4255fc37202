// Replacement global allocation functions that count calls per thread. Eigen's aligned
// allocations go through malloc directly (handmade_aligned_malloc / posix_memalign), so a test
// that must also catch Eigen heap use defines EIGEN_RUNTIME_NO_MALLOC or checks
// Eigen::internal::set_is_malloc_allowed; our guard covers operator new (std containers,
// std::function, strings) which is where accidental allocations usually come from.
#include "support/alloc_guard.hpp"

#include <cstdlib>
#include <new>

namespace {
thread_local std::size_t g_count = 0;

void* counted_alloc(std::size_t n) {
  ++g_count;
  if (n == 0) n = 1;
  if (void* p = std::malloc(n)) return p;
  throw std::bad_alloc();
}

void* counted_aligned_alloc(std::size_t n, std::size_t align) {
  ++g_count;
  if (n == 0) n = 1;
  void* p = nullptr;
  if (posix_memalign(&p, align < sizeof(void*) ? sizeof(void*) : align, n) == 0) return p;
  throw std::bad_alloc();
}
}  // namespace

namespace flytrap::test {
std::size_t thread_allocation_count() noexcept { return g_count; }
}  // namespace flytrap::test

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void* operator new(std::size_t n, std::align_val_t a) { return counted_aligned_alloc(n, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_aligned_alloc(n, static_cast<std::size_t>(a)); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
