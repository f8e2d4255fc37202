#pragma once
// Counting global operator new (defined in alloc_guard.cpp, linked into every test) and a scope
// guard to assert that a block performs no heap allocation:
//
//   flytrap::test::AllocationGuard guard;
//   solver.solve(...);
//   EXPECT_EQ(guard.allocations(), 0);
//
// Counting is per thread, so a parallel test runner or a background thread cannot pollute it.

#include <cstddef>

namespace flytrap::test {

/// Allocations made by operator new on this thread since the program started.
std::size_t thread_allocation_count() noexcept;

class AllocationGuard {
 public:
  AllocationGuard() noexcept : start_(thread_allocation_count()) {}
  /// Number of operator new calls on this thread since construction.
  [[nodiscard]] std::size_t allocations() const noexcept { return thread_allocation_count() - start_; }

 private:
  std::size_t start_;
};

}  // namespace flytrap::test

/// Assert that `statement` allocates nothing.
#define FLYTRAP_EXPECT_NO_ALLOCATION(statement)                                   \
  do {                                                                            \
    ::flytrap::test::AllocationGuard flytrap_alloc_guard_;                        \
    statement;                                                                    \
    EXPECT_EQ(flytrap_alloc_guard_.allocations(), 0u) << "allocated in: " #statement; \
  } while (0)
