// arena.cpp: chunked bump allocation; see arena.h.
#include "autodiff/arena.h"

#include <algorithm>
#include <cstdlib>
#include <new>

namespace pony {

Arena::~Arena() {
  for (auto& c : chunks_) std::free(c.data);
}

void* Arena::allocate(size_t bytes) {
  bytes = (std::max<size_t>(bytes, 1) + kAlign - 1) & ~(kAlign - 1);
  // Walk forward through existing chunks first: after reset() the same sequence of requests
  // lands in the same chunks.
  while (current_ < chunks_.size()) {
    Chunk& c = chunks_[current_];
    if (c.used + bytes <= c.size) {
      void* p = c.data + c.used;
      c.used += bytes;
      return p;
    }
    ++current_;
    if (current_ < chunks_.size()) chunks_[current_].used = 0;
  }
  size_t last = chunks_.empty() ? first_chunk_ : chunks_.back().size;
  size_t size = std::max(bytes, std::max(first_chunk_, last * 2));
  void* mem = std::aligned_alloc(kAlign, size);
  if (!mem) throw std::bad_alloc();
  ++chunk_allocations_;
  chunks_.push_back({static_cast<unsigned char*>(mem), size, bytes});
  current_ = chunks_.size() - 1;
  return mem;
}

void Arena::reset() {
  current_ = 0;
  if (!chunks_.empty()) chunks_[0].used = 0;
  // Later chunks are zeroed lazily as allocate() reaches them.
}

size_t Arena::bytes_reserved() const {
  size_t s = 0;
  for (auto& c : chunks_) s += c.size;
  return s;
}

size_t Arena::bytes_used() const {
  size_t s = 0;
  for (size_t i = 0; i < chunks_.size() && i <= current_; ++i) s += chunks_[i].used;
  return s;
}

}  // namespace pony
