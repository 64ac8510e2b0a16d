// A small checked binary format for values passed between our own processes (util/isolate.hpp:
// a child reads a file and sends what it read to the parent). Never stored: writer and reader
// are the same build, so the layout is native and there is no compatibility to keep.
//
// The reader treats the bytes as hostile (the child that wrote them may have been taken over by
// the file it read): every read is bounds-checked, a vector's length is checked against the
// bytes that remain before anything is allocated, and every failure is an InputError naming the
// source and the byte offset. A buffer starts with a magic number, the format version and a
// kind tag ("model", "features"), and must be consumed exactly (finish()). The data of a vector
// of numbers starts at a multiple of 8 bytes (zero padding) and is copied in one block.
#pragma once
#include <array>
#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "util/error.hpp"

namespace wmscene::util::wire {

constexpr uint32_t kMagic = 0x57534D57;  // "WMSW" read as little-endian bytes
constexpr uint32_t kVersion = 1;

// Writer and Reader both have operator() (put / get), so one function template listing a
// struct's fields in order serves both directions:
//   template <class IO, class P> void fields(IO& io, P& p) { io(p.a); io(p.b); }
// with P = const S when writing and S when reading; IO::kReading tells them apart where a
// field needs more than io(x) (e.g. an object made by a validating factory).
class Writer {
 public:
  static constexpr bool kReading = false;
  // The bytes go to sink(data, n) in blocks (large vectors directly, the rest gathered into
  // about 1 MiB) instead of staying in memory; finish() sends what is left.
  using Sink = std::function<void(const char*, size_t)>;
  explicit Writer(const std::string& kind, Sink sink = {}) : sink_(std::move(sink)) {
    put(kMagic);
    put(kVersion);
    put(kind);
  }

  template <class T>
  std::enable_if_t<std::is_arithmetic_v<T>> put(T v) {
    if constexpr (std::is_same_v<T, bool>) {
      put(uint8_t(v ? 1 : 0));
    } else {
      char b[sizeof(T)];
      std::memcpy(b, &v, sizeof(T));
      append(b, sizeof(T));
    }
  }
  void put(const std::string& s) {
    put(uint64_t(s.size()));
    append(s.data(), s.size());
  }
  template <class T>
  void put(const std::vector<T>& v) {
    put(uint64_t(v.size()));
    if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
      // The data starts at a multiple of 8 (zero padding), so a reader can copy it as T.
      static const char zeros[8] = {};
      append(zeros, (8 - size() % 8) % 8);
      append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
    } else {
      for (const auto& x : v) put(x);
    }
  }
  template <class T, size_t N>
  void put(const std::array<T, N>& a) {
    for (const auto& x : a) put(x);
  }
  template <class T>
  void operator()(const T& v) {
    put(v);
  }

  size_t size() const { return sent_ + out_.size(); }  // bytes written so far
  // Without a sink: the bytes.
  std::string take() { return std::move(out_); }
  void finish() {
    if (sink_ && !out_.empty()) {
      sink_(out_.data(), out_.size());
      sent_ += out_.size();
      out_.clear();
    }
  }

 private:
  static constexpr size_t kBlock = size_t(1) << 20;
  void append(const char* p, size_t n) {
    if (sink_ && n >= kBlock) {
      finish();
      sink_(p, n);
      sent_ += n;
      return;
    }
    out_.append(p, n);
    if (sink_ && out_.size() >= kBlock) finish();
  }
  std::string out_;
  size_t sent_ = 0;
  Sink sink_;
};

class Reader {
 public:
  static constexpr bool kReading = true;
  // where names the source in messages, e.g. "model.h5: wire result".
  Reader(std::string_view bytes, const std::string& kind, std::string where)
      : p_(bytes.data()), n_(bytes.size()), where_(std::move(where)) {
    uint32_t magic = 0, version = 0;
    get(magic);
    if (magic != kMagic) fail("not a wmscene wire buffer (bad magic number)");
    get(version);
    if (version != kVersion) fail("wire format version " + std::to_string(version) + " is not " + std::to_string(kVersion));
    std::string k;
    get(k, 64);
    if (k != kind) fail("holds a '" + k + "', expected a '" + kind + "'");
  }

  template <class T>
  std::enable_if_t<std::is_arithmetic_v<T>> get(T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      uint8_t b = 0;
      get(b);
      if (b > 1) fail("a flag is " + std::to_string(b) + ", not 0 or 1");
      v = b == 1;
    } else {
      need(sizeof(T), "a value");
      std::memcpy(&v, p_ + pos_, sizeof(T));
      pos_ += sizeof(T);
    }
  }
  template <class T>
  T get() {
    T v{};
    get(v);
    return v;
  }
  void get(std::string& s, size_t max_len = SIZE_MAX) {
    const size_t len = length(1, "a string");
    if (len > max_len) fail("a string of " + std::to_string(len) + " bytes is longer than " + std::to_string(max_len));
    s.assign(p_ + pos_, len);
    pos_ += len;
  }
  template <class T>
  void get(std::vector<T>& v) {
    if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
      uint64_t len = 0;
      get(len);
      const size_t pad = (8 - pos_ % 8) % 8;
      need(pad, "padding");
      for (size_t i = 0; i < pad; ++i)
        if (p_[pos_ + i] != 0) fail("padding that is not zero");
      pos_ += pad;
      if (len > (n_ - pos_) / sizeof(T))
        fail("truncated: a vector of " + std::to_string(len) + " elements runs past the end");
      const char* src = p_ + pos_;
      if (reinterpret_cast<uintptr_t>(src) % alignof(T) == 0) {
        const T* first = reinterpret_cast<const T*>(src);  // aligned: copied without zero-filling first
        v.assign(first, first + len);
      } else {
        v.resize(static_cast<size_t>(len));
        if (len > 0) std::memcpy(v.data(), src, static_cast<size_t>(len) * sizeof(T));
      }
      pos_ += static_cast<size_t>(len) * sizeof(T);
    } else {
      // Each element takes at least one byte, so the length is capped by what remains.
      const size_t len = length(1, "a list");
      v.clear();
      v.reserve(len);
      for (size_t i = 0; i < len; ++i) get(v.emplace_back());
    }
  }
  template <class T, size_t N>
  void get(std::array<T, N>& a) {
    for (auto& x : a) get(x);
  }
  template <class T>
  void operator()(T& v) {
    get(v);
  }
  // A count of elements that take at least min_bytes each: checked against what remains.
  size_t count(size_t min_bytes, const char* what) { return length(min_bytes, what); }

  // InputError unless every byte was read.
  void finish() const {
    if (pos_ != n_) fail(std::to_string(n_ - pos_) + " bytes left over after the last field");
  }
  [[noreturn]] void fail(const std::string& why) const {
    throw InputError(where_ + ": " + why + " (at byte " + std::to_string(pos_) + " of " + std::to_string(n_) + ")");
  }
  const std::string& where() const { return where_; }

 private:
  void need(size_t bytes, const char* what) const {
    if (bytes > n_ - pos_) fail(std::string("truncated: ") + what + " needs " + std::to_string(bytes) + " bytes, " + std::to_string(n_ - pos_) + " left");
  }
  // A length prefix, checked against the bytes left (elem_bytes each) before any allocation.
  size_t length(size_t elem_bytes, const char* what) {
    uint64_t len = 0;
    get(len);
    if (len > (n_ - pos_) / elem_bytes)
      fail(std::string("truncated: ") + what + " of " + std::to_string(len) + " elements runs past the end");
    return static_cast<size_t>(len);
  }

  const char* p_;
  size_t n_;
  size_t pos_ = 0;
  std::string where_;
};

// A vector of structs, element by element through f(io, element); min_bytes: the fewest bytes
// one element takes on the wire (caps the count a reader accepts by what remains).
template <class IO, class V, class F>
void list(IO& io, V& v, size_t min_bytes, F&& f) {
  if constexpr (IO::kReading) {
    const size_t n = io.count(min_bytes, "a list");
    v.clear();
    v.reserve(n);
    for (size_t i = 0; i < n; ++i) f(io, v.emplace_back());
  } else {
    io.put(uint64_t(v.size()));
    for (auto& x : v) f(io, x);
  }
}

}  // namespace wmscene::util::wire
