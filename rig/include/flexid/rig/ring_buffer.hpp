#pragma once
// Lock-free single-producer single-consumer ring buffer of trivially copyable items, fixed
// capacity (a power of two), allocated once. push() from the real-time loop, pop() from the
// writer thread; acquire/release on the indices is the only synchronization.
#include <atomic>
#include <cstddef>
#include <memory>
#include <new>
#include <stdexcept>
#include <type_traits>

namespace flexid::rig {

template <typename T>
class SpscRing {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  explicit SpscRing(std::size_t capacity_pow2) : mask_(capacity_pow2 - 1) {
    if (capacity_pow2 < 2 || (capacity_pow2 & mask_) != 0) {
      throw std::invalid_argument("SpscRing: capacity must be a power of two >= 2");
    }
    items_ = std::make_unique<T[]>(capacity_pow2);
  }
  std::size_t capacity() const { return mask_ + 1; }

  /// Producer. false when full (the item is not stored; the caller counts it).
  bool push(const T& item) {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_cache_ > mask_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ > mask_) return false;
    }
    items_[head & mask_] = item;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }
  /// Consumer. false when empty.
  bool pop(T& item) {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    item = items_[tail & mask_];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }
  std::size_t size() const {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
  }

 private:
  std::size_t mask_;
  std::unique_ptr<T[]> items_;
  // Producer and consumer indices on separate cache lines (no false sharing).
  alignas(64) std::atomic<std::size_t> head_{0};
  std::size_t tail_cache_ = 0;  // Producer's view of tail_.
  alignas(64) std::atomic<std::size_t> tail_{0};
  std::size_t head_cache_ = 0;  // Consumer's view of head_.
};

}  // namespace flexid::rig
