// openpi-client's numpy convention over msgpack (msgpack_numpy.py):
//   array:  {b"__ndarray__": True, b"data": <raw bytes>, b"dtype": "<f4", b"shape": [..]}
//   scalar: {b"__npgeneric__": True, b"data": <python scalar>, b"dtype": "<f4"}
// with the keys written as msgpack bin (Python bytes). Reading accepts str keys
// too, and reads the dtype back (any byte order, bool/int/uint/float kinds)
// rather than assuming float32. Data is C-order (row-major).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clap/bridge/msgpack.h"

namespace clap::bridge {

struct NdArray {
  std::string dtype;                // numpy dtype.str, e.g. "<f4", "|u1", ">f8"
  std::vector<std::int64_t> shape;  // C order
  Bytes data;                       // prod(shape) * itemsize bytes
  std::int64_t size() const;        // number of elements
};

// Element kind and size of a dtype string; throws MsgpackError for anything
// that is not a plain bool/int/uint/float dtype (numpy's "V", "O", "c" refused,
// as openpi's packer refuses them).
struct DtypeInfo {
  char kind;        // 'b', 'i', 'u', 'f'
  int itemsize;     // bytes
  bool big_endian;
};
DtypeInfo parse_dtype(const std::string& dtype);

NdArray make_f32(std::vector<std::int64_t> shape, const std::vector<float>& values);
NdArray make_f64(std::vector<std::int64_t> shape, const std::vector<double>& values);
NdArray make_u8(std::vector<std::int64_t> shape, std::vector<std::uint8_t> values);

Value to_value(const NdArray& a);
bool is_ndarray(const Value& v);
bool is_npgeneric(const Value& v);
// Throws MsgpackError naming the missing/bad field or a data size that does
// not match shape x itemsize.
NdArray ndarray_from(const Value& v);
// Every element as double, whatever the dtype (float16 included).
std::vector<double> to_doubles(const NdArray& a);
// A number, a bool, or an __npgeneric__ scalar as double; throws otherwise.
double scalar_from(const Value& v);

}  // namespace clap::bridge
