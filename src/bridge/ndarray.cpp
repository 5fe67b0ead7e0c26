#include "clap/bridge/ndarray.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

namespace clap::bridge {

namespace {
[[noreturn]] void fail(const std::string& m) { throw MsgpackError("ndarray: " + m); }

double half_to_double(std::uint16_t h) {
  const int sign = (h >> 15) & 1, exp = (h >> 10) & 0x1F, mant = h & 0x3FF;
  double v;
  if (exp == 0) v = std::ldexp(mant, -24);
  else if (exp == 31) v = mant ? std::nan("") : INFINITY;
  else v = std::ldexp(mant + 1024, exp - 25);
  return sign ? -v : v;
}
}  // namespace

std::int64_t NdArray::size() const {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

DtypeInfo parse_dtype(const std::string& dt) {
  if (dt.size() < 2) fail("bad dtype '" + dt + "'");
  std::size_t i = 0;
  bool big = std::endian::native == std::endian::big;
  if (dt[0] == '<' || dt[0] == '>' || dt[0] == '|' || dt[0] == '=') {
    if (dt[0] == '>') big = true;
    if (dt[0] == '<') big = false;
    i = 1;
  }
  if (i + 2 > dt.size()) fail("bad dtype '" + dt + "'");
  const char kind = dt[i];
  int size = 0;
  try {
    size = std::stoi(dt.substr(i + 1));
  } catch (...) {
    fail("bad dtype '" + dt + "'");
  }
  const bool ok = (kind == 'b' && size == 1) || ((kind == 'i' || kind == 'u') && (size == 1 || size == 2 || size == 4 || size == 8)) ||
                  (kind == 'f' && (size == 2 || size == 4 || size == 8));
  if (!ok) fail("unsupported dtype '" + dt + "' (bool, int, uint and float only)");
  return {kind, size, big};
}

NdArray make_f32(std::vector<std::int64_t> shape, const std::vector<float>& values) {
  NdArray a{"<f4", std::move(shape), Bytes(values.size() * 4)};
  if (a.size() != static_cast<std::int64_t>(values.size())) fail("make_f32: shape does not match value count");
  std::memcpy(a.data.data(), values.data(), a.data.size());
  return a;
}
NdArray make_f64(std::vector<std::int64_t> shape, const std::vector<double>& values) {
  NdArray a{"<f8", std::move(shape), Bytes(values.size() * 8)};
  if (a.size() != static_cast<std::int64_t>(values.size())) fail("make_f64: shape does not match value count");
  std::memcpy(a.data.data(), values.data(), a.data.size());
  return a;
}
NdArray make_u8(std::vector<std::int64_t> shape, std::vector<std::uint8_t> values) {
  NdArray a{"|u1", std::move(shape), std::move(values)};
  if (a.size() != static_cast<std::int64_t>(a.data.size())) fail("make_u8: shape does not match value count");
  return a;
}

Value to_value(const NdArray& a) {
  Array shape;
  for (auto d : a.shape) shape.emplace_back(d);
  Map m;
  m.emplace_back(Value::bin("__ndarray__"), Value(true));
  m.emplace_back(Value::bin("data"), Value(Binary{a.data}));
  m.emplace_back(Value::bin("dtype"), Value(a.dtype));
  m.emplace_back(Value::bin("shape"), Value(std::move(shape)));
  return Value(std::move(m));
}

bool is_ndarray(const Value& v) {
  const Value* f = v.find("__ndarray__");
  return f && f->is_bool() && f->as_bool();
}
bool is_npgeneric(const Value& v) {
  const Value* f = v.find("__npgeneric__");
  return f && f->is_bool() && f->as_bool();
}

NdArray ndarray_from(const Value& v) {
  if (!is_ndarray(v)) fail("not an __ndarray__ map (got " + std::string(v.kind()) + ")");
  NdArray a;
  const Value* dtype = v.find("dtype");
  const Value* data = v.find("data");
  const Value* shape = v.find("shape");
  if (!dtype || !data || !shape) fail("missing dtype, data or shape");
  a.dtype = std::string(dtype->text_or_bytes());
  const DtypeInfo info = parse_dtype(a.dtype);
  for (const auto& d : shape->as_array()) {
    const std::int64_t n = d.as_int();
    if (n < 0) fail("negative dimension in shape");
    a.shape.push_back(n);
  }
  const auto raw = data->text_or_bytes();
  a.data.assign(raw.begin(), raw.end());
  if (static_cast<std::int64_t>(a.data.size()) != a.size() * info.itemsize)
    fail("data has " + std::to_string(a.data.size()) + " bytes, shape x itemsize needs " +
         std::to_string(a.size() * info.itemsize));
  return a;
}

std::vector<double> to_doubles(const NdArray& a) {
  const DtypeInfo info = parse_dtype(a.dtype);
  const bool swap = info.big_endian != (std::endian::native == std::endian::big);
  std::vector<double> out(static_cast<std::size_t>(a.size()));
  for (std::size_t i = 0; i < out.size(); ++i) {
    std::uint8_t b[8];
    std::memcpy(b, a.data.data() + i * info.itemsize, info.itemsize);
    if (swap) std::reverse(b, b + info.itemsize);
    std::uint64_t u = 0;
    std::memcpy(&u, b, info.itemsize);  // little-endian host: low bytes first
    double v = 0;
    switch (info.kind) {
      case 'b': v = b[0] ? 1.0 : 0.0; break;
      case 'u': v = static_cast<double>(u); break;
      case 'i': {
        const int shift = 64 - 8 * info.itemsize;
        v = static_cast<double>(static_cast<std::int64_t>(u << shift) >> shift);
        break;
      }
      case 'f':
        if (info.itemsize == 2) v = half_to_double(static_cast<std::uint16_t>(u));
        else if (info.itemsize == 4) v = std::bit_cast<float>(static_cast<std::uint32_t>(u));
        else v = std::bit_cast<double>(u);
        break;
    }
    out[i] = v;
  }
  return out;
}

double scalar_from(const Value& v) {
  if (v.is_number()) return v.as_double();
  if (v.is_bool()) return v.as_bool() ? 1.0 : 0.0;
  if (is_npgeneric(v)) return scalar_from(v.at("data"));
  fail("expected a number or __npgeneric__ scalar, got " + std::string(v.kind()));
}

}  // namespace clap::bridge
