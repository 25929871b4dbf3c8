// arena.h: a bump allocator for a tape's activations, gradients and saved buffers.
//
// reset() keeps every chunk, so a step that allocates the same sizes as the previous one does no
// heap allocation once warm. Blocks are 64-byte aligned (one AVX-512 vector / cache line).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace pony {

class Arena {
 public:
  static constexpr size_t kAlign = 64;
  explicit Arena(size_t first_chunk_bytes = size_t(1) << 20) : first_chunk_(first_chunk_bytes) {}
  ~Arena();
  Arena(const Arena&) = delete;
  Arena& operator=(const Arena&) = delete;

  void* allocate(size_t bytes);
  template <class T>
  T* allocate_array(int64_t n) {
    return static_cast<T*>(allocate(sizeof(T) * static_cast<size_t>(n)));
  }
  // Makes all memory reusable; keeps the chunks.
  void reset();
  size_t bytes_reserved() const;
  size_t bytes_used() const;
  // Number of chunk allocations ever made (a warm step must not increase it).
  size_t chunk_allocations() const { return chunk_allocations_; }

 private:
  struct Chunk {
    unsigned char* data;
    size_t size;
    size_t used;
  };
  std::vector<Chunk> chunks_;
  size_t current_ = 0;
  size_t first_chunk_;
  size_t chunk_allocations_ = 0;
};

}  // namespace pony
