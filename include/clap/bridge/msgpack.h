// The subset of MessagePack (https://github.com/msgpack/msgpack/blob/master/spec.md)
// the openpi policy server speaks: nil, bool, int (to 64 bits), float32/64,
// str, bin, array and map, plus openpi-client's numpy convention (ndarray.h).
//
// Decoding never trusts a length: a truncated or unsupported input (ext types,
// nesting deeper than kMaxDepth) throws MsgpackError naming the byte offset.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

namespace clap::bridge {

struct MsgpackError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Value;
using Bytes = std::vector<std::uint8_t>;
using Array = std::vector<Value>;
using Map = std::vector<std::pair<Value, Value>>;  // insertion order kept, as Python dicts

struct Nil {};
struct Binary {
  Bytes bytes;
};

// One msgpack object. Integers keep their sign class (int64 / uint64 for values
// above INT64_MAX); floats remember whether they were float32 on the wire.
class Value {
 public:
  using Storage = std::variant<Nil, bool, std::int64_t, std::uint64_t, double, std::string, Binary, Array, Map>;
  Value() : v_(Nil{}) {}
  Value(std::nullptr_t) : v_(Nil{}) {}
  Value(bool b) : v_(b) {}
  Value(int i) : v_(static_cast<std::int64_t>(i)) {}
  Value(std::int64_t i) : v_(i) {}
  Value(std::uint64_t u) : v_(u) {}
  Value(double d) : v_(d) {}
  static Value float32(float f) {
    Value v(static_cast<double>(f));
    v.f32_ = true;
    return v;
  }
  Value(const char* s) : v_(std::string(s)) {}
  Value(std::string s) : v_(std::move(s)) {}
  Value(Binary b) : v_(std::move(b)) {}
  Value(Array a) : v_(std::move(a)) {}
  Value(Map m) : v_(std::move(m)) {}
  static Value bin(std::string_view s) { return Value(Binary{Bytes(s.begin(), s.end())}); }

  bool is_nil() const { return std::holds_alternative<Nil>(v_); }
  bool is_bool() const { return std::holds_alternative<bool>(v_); }
  bool is_int() const { return std::holds_alternative<std::int64_t>(v_) || std::holds_alternative<std::uint64_t>(v_); }
  bool is_float() const { return std::holds_alternative<double>(v_); }
  bool is_number() const { return is_int() || is_float(); }
  bool is_str() const { return std::holds_alternative<std::string>(v_); }
  bool is_bin() const { return std::holds_alternative<Binary>(v_); }
  bool is_array() const { return std::holds_alternative<Array>(v_); }
  bool is_map() const { return std::holds_alternative<Map>(v_); }
  bool was_float32() const { return f32_; }

  // Accessors throw MsgpackError naming the expected and actual kinds.
  bool as_bool() const;
  std::int64_t as_int() const;
  double as_double() const;  // any number
  const std::string& as_str() const;
  const Bytes& as_bin() const;
  const Array& as_array() const;
  const Map& as_map() const;
  Array& as_array();
  Map& as_map();
  // The bytes of a str or a bin (openpi keys may be either).
  std::string_view text_or_bytes() const;

  // Map lookup by key text, matching str and bin keys alike; nullptr if absent.
  const Value* find(std::string_view key) const;
  const Value& at(std::string_view key) const;  // throws naming the key
  std::string_view kind() const;
  const Storage& storage() const { return v_; }

 private:
  Storage v_;
  bool f32_ = false;
};

inline constexpr int kMaxDepth = 64;

Bytes pack(const Value& v);
void pack_into(const Value& v, Bytes& out);
Value unpack(std::span<const std::uint8_t> bytes);  // the whole buffer must be one object

}  // namespace clap::bridge
