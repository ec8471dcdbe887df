// SPDX-License-Identifier: Apache-2.0
// RingQueue<T>: a FIFO over one contiguous buffer, for the hot paths of acquisition (buffer
// indices of PooledCamera, pending frame sets of the assembler) where std::deque would
// allocate and free a block every few hundred pushes.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

namespace mocap::acquisition {

// Storage is allocated by Reserve() (or by a push onto a full queue, which doubles it), never
// otherwise: a queue reserved for its largest occupancy does not allocate in steady state.
// Not thread-safe; the owner guards it.
template <typename T>
class RingQueue {
 public:
  RingQueue() = default;
  explicit RingQueue(size_t capacity) { Reserve(capacity); }

  bool empty() const { return count_ == 0; }
  size_t size() const { return count_; }
  size_t capacity() const { return items_.size(); }

  // Grows the storage to at least `capacity`, keeping the contents and their order.
  void Reserve(size_t capacity) {
    if (capacity <= items_.size()) return;
    std::vector<T> grown(capacity);
    for (size_t i = 0; i < count_; ++i) grown[i] = (*this)[i];
    items_.swap(grown);
    head_ = 0;
  }

  void Clear() {
    head_ = 0;
    count_ = 0;
  }

  // i = 0 is the front (the oldest element).
  const T& operator[](size_t i) const { return items_[(head_ + i) % items_.size()]; }
  T& operator[](size_t i) { return items_[(head_ + i) % items_.size()]; }
  const T& Front() const { return items_[head_]; }

  void PushBack(const T& value) {
    if (count_ == items_.size()) Reserve(std::max<size_t>(16, 2 * items_.size()));
    items_[(head_ + count_) % items_.size()] = value;
    ++count_;
  }

  // Precondition: !empty().
  T PopFront() {
    T value = items_[head_];
    head_ = (head_ + 1) % items_.size();
    --count_;
    return value;
  }

  bool Contains(const T& value) const {
    for (size_t i = 0; i < count_; ++i) {
      if ((*this)[i] == value) return true;
    }
    return false;
  }

 private:
  std::vector<T> items_;
  size_t head_ = 0;
  size_t count_ = 0;
};

}  // namespace mocap::acquisition
