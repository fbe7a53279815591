#pragma once
/// Binary snapshots of a run's state (ige train's resume file): plain values and arrays appended
/// to a byte string, read back in the same order with every read bounds-checked, so a truncated
/// or foreign file is refused with a message instead of read past its end.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "engine/error.hpp"

namespace ige {

class ByteWriter {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes(&v, sizeof(T));
  }
  /// A length (uint64) and the elements.
  template <class T>
  void put_span(std::span<const T> v) {
    static_assert(std::is_trivially_copyable_v<T>);
    put<uint64_t>(v.size());
    bytes(v.data(), v.size() * sizeof(T));
  }
  template <class C>
  void put_vec(const C& v) {
    put_span(std::span<const typename C::value_type>(v.data(), v.size()));
  }
  void put_string(const std::string& s) { put_span(std::span<const char>(s.data(), s.size())); }
  void bytes(const void* p, size_t n) {
    const auto* b = static_cast<const char*>(p);
    out_.append(b, n);
  }
  const std::string& data() const { return out_; }

 private:
  std::string out_;
};

class ByteReader {
 public:
  /// `what` names the source in errors (e.g. the file).
  ByteReader(std::string_view data, std::string what) : data_(data), what_(std::move(what)) {}

  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    T v;
    bytes(&v, sizeof(T));
    return v;
  }
  /// Reads an array written by put_span into `out`, which must already have its size (a state
  /// of another shape is refused).
  template <class T>
  void get_into(std::span<T> out, const char* field) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto n = get<uint64_t>();
    if (n != out.size())
      fail(std::string(field) + " holds " + std::to_string(n) + " values where this run has " +
           std::to_string(out.size()));
    bytes(out.data(), out.size() * sizeof(T));
  }
  /// Reads an array of any length written by put_span / put_vec.
  template <class C>
  void get_vec(C& out) {
    using T = typename C::value_type;
    static_assert(std::is_trivially_copyable_v<T>);
    const auto n = get<uint64_t>();
    if (n > (data_.size() - pos_) / sizeof(T)) fail("an array runs past the end (truncated?)");
    out.resize(n);
    bytes(out.data(), n * sizeof(T));
  }
  std::string get_string() {
    std::string s;
    get_vec(s);
    return s;
  }
  void bytes(void* p, size_t n) {
    if (n > data_.size() - pos_) fail("it ends early (truncated?)");
    if (n) std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
  }
  bool at_end() const { return pos_ == data_.size(); }
  [[noreturn]] void fail(const std::string& why) const {
    throw UsageError(what_ + " cannot be read: " + why);
  }

 private:
  std::string_view data_;
  size_t pos_ = 0;
  std::string what_;
};

}  // namespace ige
