// aligned_allocator.h: a std::allocator replacement giving 64-byte aligned blocks (AVX-512 loads).
#pragma once
#include <cstddef>
#include <cstdlib>
#include <new>

namespace pony {

template <class T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) {}
  T* allocate(size_t n) {
    const size_t bytes = ((n ? n : 1) * sizeof(T) + 63) & ~size_t(63);
    void* p = std::aligned_alloc(64, bytes);
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t) noexcept { std::free(p); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const { return true; }
};

}  // namespace pony
