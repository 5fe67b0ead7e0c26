// MessagePack encoder/decoder. Encoding picks the smallest format for each
// value, as the Python msgpack packer does; all multi-byte fields are big-endian.
#include "clap/bridge/msgpack.h"

#include <bit>
#include <cstring>

namespace clap::bridge {

namespace {
[[noreturn]] void fail(const std::string& m) { throw MsgpackError("msgpack: " + m); }

template <class T>
void put_be(Bytes& out, T v) {
  for (int i = static_cast<int>(sizeof(T)) - 1; i >= 0; --i)
    out.push_back(static_cast<std::uint8_t>((static_cast<std::uint64_t>(v) >> (8 * i)) & 0xFF));
}

void put_len(Bytes& out, std::size_t n, std::uint8_t fix_base, std::size_t fix_max, std::uint8_t f8,
             std::uint8_t f16, std::uint8_t f32) {
  if (fix_base != 0 && n <= fix_max) {
    out.push_back(static_cast<std::uint8_t>(fix_base | n));
  } else if (f8 != 0 && n <= 0xFF) {
    out.push_back(f8);
    out.push_back(static_cast<std::uint8_t>(n));
  } else if (n <= 0xFFFF) {
    out.push_back(f16);
    put_be<std::uint16_t>(out, static_cast<std::uint16_t>(n));
  } else if (n <= 0xFFFFFFFFull) {
    out.push_back(f32);
    put_be<std::uint32_t>(out, static_cast<std::uint32_t>(n));
  } else {
    fail("object too large to encode");
  }
}

struct Reader {
  std::span<const std::uint8_t> b;
  std::size_t pos = 0;
  void need(std::size_t n) const {
    if (b.size() - pos < n)
      fail("truncated input: need " + std::to_string(n) + " bytes at offset " + std::to_string(pos));
  }
  std::uint64_t be(std::size_t n) {
    need(n);
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < n; ++i) v = (v << 8) | b[pos++];
    return v;
  }
  Value read(int depth);
  Bytes raw(std::size_t n) {
    need(n);
    Bytes out(b.begin() + static_cast<std::ptrdiff_t>(pos), b.begin() + static_cast<std::ptrdiff_t>(pos + n));
    pos += n;
    return out;
  }
  Value array(std::size_t n, int depth) {
    if (n > b.size() - pos) fail("array length " + std::to_string(n) + " exceeds the input");
    Array a;
    a.reserve(n);
    for (std::size_t i = 0; i < n; ++i) a.push_back(read(depth + 1));
    return Value(std::move(a));
  }
  Value map(std::size_t n, int depth) {
    if (n > (b.size() - pos) / 2) fail("map length " + std::to_string(n) + " exceeds the input");
    Map m;
    m.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      Value k = read(depth + 1);
      Value v = read(depth + 1);
      m.emplace_back(std::move(k), std::move(v));
    }
    return Value(std::move(m));
  }
};

Value Reader::read(int depth) {
  if (depth > kMaxDepth) fail("nesting deeper than " + std::to_string(kMaxDepth));
  need(1);
  const std::size_t at = pos;
  const std::uint8_t t = b[pos++];
  if (t <= 0x7F) return Value(static_cast<std::int64_t>(t));
  if (t >= 0xE0) return Value(static_cast<std::int64_t>(static_cast<std::int8_t>(t)));
  if ((t & 0xF0) == 0x80) return map(t & 0x0F, depth);
  if ((t & 0xF0) == 0x90) return array(t & 0x0F, depth);
  if ((t & 0xE0) == 0xA0) {
    Bytes s = raw(t & 0x1F);
    return Value(std::string(s.begin(), s.end()));
  }
  switch (t) {
    case 0xC0: return Value();
    case 0xC2: return Value(false);
    case 0xC3: return Value(true);
    case 0xC4: return Value(Binary{raw(be(1))});
    case 0xC5: return Value(Binary{raw(be(2))});
    case 0xC6: return Value(Binary{raw(be(4))});
    case 0xCA: {
      auto u = static_cast<std::uint32_t>(be(4));
      return Value::float32(std::bit_cast<float>(u));
    }
    case 0xCB: return Value(std::bit_cast<double>(be(8)));
    case 0xCC: return Value(static_cast<std::int64_t>(be(1)));
    case 0xCD: return Value(static_cast<std::int64_t>(be(2)));
    case 0xCE: return Value(static_cast<std::int64_t>(be(4)));
    case 0xCF: {
      std::uint64_t u = be(8);
      if (u <= static_cast<std::uint64_t>(INT64_MAX)) return Value(static_cast<std::int64_t>(u));
      return Value(u);
    }
    case 0xD0: return Value(static_cast<std::int64_t>(static_cast<std::int8_t>(be(1))));
    case 0xD1: return Value(static_cast<std::int64_t>(static_cast<std::int16_t>(be(2))));
    case 0xD2: return Value(static_cast<std::int64_t>(static_cast<std::int32_t>(be(4))));
    case 0xD3: return Value(static_cast<std::int64_t>(be(8)));
    case 0xD9: { Bytes s = raw(be(1)); return Value(std::string(s.begin(), s.end())); }
    case 0xDA: { Bytes s = raw(be(2)); return Value(std::string(s.begin(), s.end())); }
    case 0xDB: { Bytes s = raw(be(4)); return Value(std::string(s.begin(), s.end())); }
    case 0xDC: return array(be(2), depth);
    case 0xDD: return array(be(4), depth);
    case 0xDE: return map(be(2), depth);
    case 0xDF: return map(be(4), depth);
    default: break;
  }
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%02X", t);
  fail(std::string("unsupported type byte ") + hex + " (ext or reserved) at offset " + std::to_string(at));
}
}  // namespace

void pack_into(const Value& v, Bytes& out) {
  const auto& s = v.storage();
  if (std::holds_alternative<Nil>(s)) {
    out.push_back(0xC0);
  } else if (auto* b = std::get_if<bool>(&s)) {
    out.push_back(*b ? 0xC3 : 0xC2);
  } else if (auto* i = std::get_if<std::int64_t>(&s)) {
    const std::int64_t x = *i;
    if (x >= 0) {
      if (x <= 0x7F) out.push_back(static_cast<std::uint8_t>(x));
      else if (x <= 0xFF) { out.push_back(0xCC); put_be<std::uint8_t>(out, static_cast<std::uint8_t>(x)); }
      else if (x <= 0xFFFF) { out.push_back(0xCD); put_be<std::uint16_t>(out, static_cast<std::uint16_t>(x)); }
      else if (x <= 0xFFFFFFFFll) { out.push_back(0xCE); put_be<std::uint32_t>(out, static_cast<std::uint32_t>(x)); }
      else { out.push_back(0xCF); put_be<std::uint64_t>(out, static_cast<std::uint64_t>(x)); }
    } else {
      if (x >= -32) out.push_back(static_cast<std::uint8_t>(static_cast<std::int8_t>(x)));
      else if (x >= INT8_MIN) { out.push_back(0xD0); put_be<std::uint8_t>(out, static_cast<std::uint8_t>(x)); }
      else if (x >= INT16_MIN) { out.push_back(0xD1); put_be<std::uint16_t>(out, static_cast<std::uint16_t>(x)); }
      else if (x >= INT32_MIN) { out.push_back(0xD2); put_be<std::uint32_t>(out, static_cast<std::uint32_t>(x)); }
      else { out.push_back(0xD3); put_be<std::uint64_t>(out, static_cast<std::uint64_t>(x)); }
    }
  } else if (auto* u = std::get_if<std::uint64_t>(&s)) {
    out.push_back(0xCF);
    put_be<std::uint64_t>(out, *u);
  } else if (auto* d = std::get_if<double>(&s)) {
    if (v.was_float32()) {
      out.push_back(0xCA);
      put_be<std::uint32_t>(out, std::bit_cast<std::uint32_t>(static_cast<float>(*d)));
    } else {
      out.push_back(0xCB);
      put_be<std::uint64_t>(out, std::bit_cast<std::uint64_t>(*d));
    }
  } else if (auto* str = std::get_if<std::string>(&s)) {
    put_len(out, str->size(), 0xA0, 31, 0xD9, 0xDA, 0xDB);
    out.insert(out.end(), str->begin(), str->end());
  } else if (auto* bin = std::get_if<Binary>(&s)) {
    put_len(out, bin->bytes.size(), 0, 0, 0xC4, 0xC5, 0xC6);
    out.insert(out.end(), bin->bytes.begin(), bin->bytes.end());
  } else if (auto* a = std::get_if<Array>(&s)) {
    put_len(out, a->size(), 0x90, 15, 0, 0xDC, 0xDD);
    for (const auto& e : *a) pack_into(e, out);
  } else if (auto* m = std::get_if<Map>(&s)) {
    put_len(out, m->size(), 0x80, 15, 0, 0xDE, 0xDF);
    for (const auto& [k, val] : *m) {
      pack_into(k, out);
      pack_into(val, out);
    }
  }
}

Bytes pack(const Value& v) {
  Bytes out;
  pack_into(v, out);
  return out;
}

Value unpack(std::span<const std::uint8_t> bytes) {
  Reader r{bytes};
  Value v = r.read(0);
  if (r.pos != bytes.size())
    fail(std::to_string(bytes.size() - r.pos) + " trailing bytes after the object");
  return v;
}

std::string_view Value::kind() const {
  static constexpr std::string_view names[] = {"nil", "bool", "int", "uint", "float", "str", "bin", "array", "map"};
  return names[v_.index()];
}

namespace {
[[noreturn]] void wrong(std::string_view want, const Value& v) {
  fail("expected " + std::string(want) + ", got " + std::string(v.kind()));
}
}  // namespace

bool Value::as_bool() const {
  if (auto* b = std::get_if<bool>(&v_)) return *b;
  wrong("bool", *this);
}
std::int64_t Value::as_int() const {
  if (auto* i = std::get_if<std::int64_t>(&v_)) return *i;
  if (auto* u = std::get_if<std::uint64_t>(&v_)) {
    if (*u > static_cast<std::uint64_t>(INT64_MAX)) fail("integer does not fit int64");
    return static_cast<std::int64_t>(*u);
  }
  wrong("int", *this);
}
double Value::as_double() const {
  if (auto* d = std::get_if<double>(&v_)) return *d;
  if (auto* i = std::get_if<std::int64_t>(&v_)) return static_cast<double>(*i);
  if (auto* u = std::get_if<std::uint64_t>(&v_)) return static_cast<double>(*u);
  wrong("number", *this);
}
const std::string& Value::as_str() const {
  if (auto* s = std::get_if<std::string>(&v_)) return *s;
  wrong("str", *this);
}
const Bytes& Value::as_bin() const {
  if (auto* b = std::get_if<Binary>(&v_)) return b->bytes;
  wrong("bin", *this);
}
const Array& Value::as_array() const {
  if (auto* a = std::get_if<Array>(&v_)) return *a;
  wrong("array", *this);
}
const Map& Value::as_map() const {
  if (auto* m = std::get_if<Map>(&v_)) return *m;
  wrong("map", *this);
}
Array& Value::as_array() {
  if (auto* a = std::get_if<Array>(&v_)) return *a;
  wrong("array", *this);
}
Map& Value::as_map() {
  if (auto* m = std::get_if<Map>(&v_)) return *m;
  wrong("map", *this);
}
std::string_view Value::text_or_bytes() const {
  if (auto* s = std::get_if<std::string>(&v_)) return *s;
  if (auto* b = std::get_if<Binary>(&v_))
    return {reinterpret_cast<const char*>(b->bytes.data()), b->bytes.size()};
  wrong("str or bin", *this);
}
const Value* Value::find(std::string_view key) const {
  const auto* m = std::get_if<Map>(&v_);
  if (!m) return nullptr;
  for (const auto& [k, val] : *m)
    if ((k.is_str() || k.is_bin()) && k.text_or_bytes() == key) return &val;
  return nullptr;
}
const Value& Value::at(std::string_view key) const {
  if (!is_map()) wrong("map", *this);
  if (const Value* v = find(key)) return *v;
  fail("missing key '" + std::string(key) + "'");
}

}  // namespace clap::bridge
