#pragma once
// Fixed-capacity ring buffer: storage is inline (no heap), push overwrites the oldest element
// when full. Index 0 is the oldest element, size()-1 the newest.

#include <array>
#include <cassert>
#include <cstddef>
#include <type_traits>

namespace flytrap {

template <typename T, std::size_t Capacity>
class RingBuffer {
  static_assert(Capacity > 0, "RingBuffer needs a positive capacity");

 public:
  static constexpr std::size_t capacity() noexcept { return Capacity; }
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] bool empty() const noexcept { return size_ == 0; }
  [[nodiscard]] bool full() const noexcept { return size_ == Capacity; }
  void clear() noexcept { head_ = size_ = 0; }

  /// Append; returns true when an old element was overwritten.
  bool push_back(const T& value) noexcept(std::is_nothrow_copy_assignable_v<T>) {
    data_[(head_ + size_) % Capacity] = value;
    if (size_ < Capacity) {
      ++size_;
      return false;
    }
    head_ = (head_ + 1) % Capacity;
    return true;
  }

  /// Remove the oldest element (no-op when empty).
  void pop_front() noexcept {
    if (size_ == 0) return;
    head_ = (head_ + 1) % Capacity;
    --size_;
  }
  /// Remove the newest element (no-op when empty).
  void pop_back() noexcept {
    if (size_ > 0) --size_;
  }

  T& operator[](std::size_t i) noexcept {
    assert(i < size_);
    return data_[(head_ + i) % Capacity];
  }
  const T& operator[](std::size_t i) const noexcept {
    assert(i < size_);
    return data_[(head_ + i) % Capacity];
  }
  T& front() noexcept { return (*this)[0]; }
  const T& front() const noexcept { return (*this)[0]; }
  T& back() noexcept { return (*this)[size_ - 1]; }
  const T& back() const noexcept { return (*this)[size_ - 1]; }

 private:
  std::array<T, Capacity> data_{};
  std::size_t head_ = 0;
  std::size_t size_ = 0;
};

}  // namespace flytrap
