// SPDX-License-Identifier: Apache-2.0
// Allocation counter for "steady state allocates nothing" tests: replaces every global
// operator new / delete form with malloc / free and counts allocations while armed.
//
// Include this header in exactly ONE source file of a test binary: it defines the replacement
// allocation functions ([replacement.functions]), which must exist once per program and may
// not be inline. Every form is replaced (plain, nothrow, array, align_val_t; sized and unsized
// delete), so whatever form a library call picks (std::stable_sort's buffer uses the nothrow
// new, for instance), new and delete come from the same pair and AddressSanitizer sees no
// alloc-dealloc mismatch. Counting covers every thread of the process.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>

namespace mocap::alloc_test {

inline std::atomic<bool> g_count_allocations{false};
inline std::atomic<int64_t> g_allocations{0};

// Counts the allocations made (by any thread) between construction and count() / the end of
// its scope. Not nestable: one counter at a time.
class AllocationCounter {
 public:
  AllocationCounter() {
    g_allocations = 0;
    g_count_allocations = true;
  }
  ~AllocationCounter() { g_count_allocations = false; }
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;

  // Stops counting and returns the allocations seen.
  int64_t Stop() {
    g_count_allocations = false;
    return g_allocations.load();
  }
};

namespace alloc_counter_internal {

inline void* Allocate(std::size_t size) noexcept {
  if (g_count_allocations.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  }
  return std::malloc(size == 0 ? 1 : size);
}

inline void* AllocateAligned(std::size_t size, std::align_val_t alignment) noexcept {
  if (g_count_allocations.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  }
  // aligned_alloc wants the size to be a multiple of the alignment.
  const std::size_t align = static_cast<std::size_t>(alignment);
  const std::size_t rounded = ((size == 0 ? 1 : size) + align - 1) / align * align;
  return std::aligned_alloc(align, rounded);
}

}  // namespace alloc_counter_internal
}  // namespace mocap::alloc_test

// GCC flags free() on memory from a replaced operator new as mismatched, although every
// replacement below allocates with malloc / aligned_alloc and frees with free.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

void* operator new(std::size_t size) {
  if (void* p = mocap::alloc_test::alloc_counter_internal::Allocate(size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  if (void* p = mocap::alloc_test::alloc_counter_internal::Allocate(size)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  return mocap::alloc_test::alloc_counter_internal::Allocate(size);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  return mocap::alloc_test::alloc_counter_internal::Allocate(size);
}
void* operator new(std::size_t size, std::align_val_t alignment) {
  if (void* p = mocap::alloc_test::alloc_counter_internal::AllocateAligned(size, alignment))
    return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t alignment) {
  if (void* p = mocap::alloc_test::alloc_counter_internal::AllocateAligned(size, alignment))
    return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return mocap::alloc_test::alloc_counter_internal::AllocateAligned(size, alignment);
}
void* operator new[](std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return mocap::alloc_test::alloc_counter_internal::AllocateAligned(size, alignment);
}

void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }

#pragma GCC diagnostic pop
