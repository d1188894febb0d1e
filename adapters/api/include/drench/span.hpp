#pragma once
// drench::span<T>: the contiguous view the adapter API takes and returns (#size values of T at data()).
// Its own type rather than std::span, so that one libdrench.so serves C++17 and C++20 solvers alike with
// the same symbols. It converts from anything with data() and size() (std::vector, std::array, std::span)
// and from {pointer, size}; under C++20 it is a contiguous, borrowed range, so std::span<T> and
// std::span<const T> take it as it is (std::span<const double> x = state.x0).
#include <cstddef>
#include <type_traits>
#include <utility>
#if __cplusplus >= 202002L && __has_include(<ranges>)
#include <ranges>
#define DRENCH_SPAN_IS_A_BORROWED_RANGE 1
#endif

namespace drench {

template <class T>
class span {
  template <class U>
  static constexpr bool compatible = std::is_convertible_v<U (*)[], T (*)[]>;  // adds const, never drops it

 public:
  using element_type = T;
  using value_type = std::remove_cv_t<T>;
  using size_type = std::size_t;
  using pointer = T*;
  using reference = T&;
  using iterator = T*;

  constexpr span() noexcept = default;
  constexpr span(T* data, std::size_t size) noexcept : data_(data), size_(size) {}
  template <class U, std::size_t N, class = std::enable_if_t<compatible<U>>>
  constexpr span(U (&array)[N]) noexcept : data_(array), size_(N) {}
  // Any contiguous container or view: std::vector, std::array, std::span, drench::span<non-const T>.
  template <class C, class U = std::remove_pointer_t<decltype(std::declval<C&>().data())>,
            class = std::enable_if_t<!std::is_array_v<std::remove_reference_t<C>> && compatible<U> &&
                                     std::is_convertible_v<decltype(std::declval<C&>().size()), std::size_t>>>
  constexpr span(C&& c) noexcept(noexcept(c.data()) && noexcept(c.size()))
      : data_(c.data()), size_(c.size()) {}

  constexpr T* data() const noexcept { return data_; }
  constexpr std::size_t size() const noexcept { return size_; }
  constexpr std::size_t size_bytes() const noexcept { return size_ * sizeof(T); }
  constexpr bool empty() const noexcept { return size_ == 0; }
  constexpr T& operator[](std::size_t i) const noexcept { return data_[i]; }
  constexpr T& front() const noexcept { return data_[0]; }
  constexpr T& back() const noexcept { return data_[size_ - 1]; }
  constexpr T* begin() const noexcept { return data_; }
  constexpr T* end() const noexcept { return data_ + size_; }
  constexpr span first(std::size_t n) const noexcept { return {data_, n}; }
  constexpr span subspan(std::size_t offset, std::size_t n) const noexcept { return {data_ + offset, n}; }

 private:
  T* data_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace drench

#ifdef DRENCH_SPAN_IS_A_BORROWED_RANGE
namespace std::ranges {
template <class T>
inline constexpr bool enable_borrowed_range<drench::span<T>> = true;
}  // namespace std::ranges
#endif
