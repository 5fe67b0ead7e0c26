// msgpack bytes against the spec's encodings, round trips, and the numpy
// convention of openpi-client for several dtypes and byte orders.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "clap/bridge/msgpack.h"
#include "clap/bridge/ndarray.h"

using namespace clap::bridge;

TEST(Msgpack, SmallestEncodingsPerSpec) {
  EXPECT_EQ(pack(Value(1)), (Bytes{0x01}));
  EXPECT_EQ(pack(Value(-1)), (Bytes{0xFF}));
  EXPECT_EQ(pack(Value(-33)), (Bytes{0xD0, 0xDF}));
  EXPECT_EQ(pack(Value(300)), (Bytes{0xCD, 0x01, 0x2C}));
  EXPECT_EQ(pack(Value()), (Bytes{0xC0}));
  EXPECT_EQ(pack(Value(true)), (Bytes{0xC3}));
  EXPECT_EQ(pack(Value::float32(1.5f)), (Bytes{0xCA, 0x3F, 0xC0, 0x00, 0x00}));
  EXPECT_EQ(pack(Value(1.5)), (Bytes{0xCB, 0x3F, 0xF8, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(pack(Value("a")), (Bytes{0xA1, 'a'}));
  EXPECT_EQ(pack(Value::bin("ab")), (Bytes{0xC4, 0x02, 'a', 'b'}));
  EXPECT_EQ(pack(Value(Array{Value(1), Value(2)})), (Bytes{0x92, 0x01, 0x02}));
  EXPECT_EQ(pack(Value(std::string(40, 'x')))[0], 0xD9);
}

TEST(Msgpack, RoundTripNestedValues) {
  Map m;
  m.emplace_back(Value("i64"), Value(std::int64_t{-5000000000}));
  m.emplace_back(Value("u64"), Value(std::uint64_t{18000000000000000000ull}));
  m.emplace_back(Value::bin("key"), Value(Array{Value(0.25), Value::float32(2.5f), Value(nullptr)}));
  Array big;
  for (int i = 0; i < 70000; ++i) big.emplace_back(i % 7);
  m.emplace_back(Value("big"), Value(std::move(big)));
  const Value back = unpack(pack(Value(m)));
  EXPECT_EQ(back.at("i64").as_int(), -5000000000);
  EXPECT_EQ(std::get<std::uint64_t>(back.at("u64").storage()), 18000000000000000000ull);
  const auto& arr = back.at("key").as_array();  // a bin key found by its text
  EXPECT_EQ(arr[0].as_double(), 0.25);
  EXPECT_TRUE(arr[1].was_float32());
  EXPECT_EQ(arr[1].as_double(), 2.5);
  EXPECT_TRUE(arr[2].is_nil());
  EXPECT_EQ(back.at("big").as_array().size(), 70000u);
  EXPECT_EQ(back.at("big").as_array()[69999].as_int(), 69999 % 7);
}

TEST(Msgpack, BadInputNamesTheProblem) {
  try {
    unpack(Bytes{0xCD, 0x01});  // uint16 with one byte
    FAIL();
  } catch (const MsgpackError& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
  EXPECT_THROW(unpack(Bytes{0xC7, 0x01, 0x05, 0x00}), MsgpackError);  // ext 8
  EXPECT_THROW(unpack(Bytes{0x01, 0x02}), MsgpackError);              // trailing bytes
  EXPECT_THROW(unpack(Bytes{0xDD, 0xFF, 0xFF, 0xFF, 0xFF}), MsgpackError);  // length beyond the input
  EXPECT_THROW(Value(1).at("x"), MsgpackError);
}

TEST(NdArray, WireFormatUsesBinKeys) {
  const Value v = to_value(make_f32({2}, {1.0f, -2.0f}));
  const Bytes b = pack(v);
  EXPECT_EQ(b[0], 0x84);  // fixmap of 4
  EXPECT_EQ(b[1], 0xC4);  // first key is bin, as Python bytes
  const NdArray a = ndarray_from(unpack(b));
  EXPECT_EQ(a.dtype, "<f4");
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{2}));
  EXPECT_EQ(to_doubles(a), (std::vector<double>{1.0, -2.0}));
}

TEST(NdArray, ReadsTheDtypeBack) {
  auto check = [](const std::string& dtype, Bytes data, std::vector<double> want) {
    NdArray a{dtype, {static_cast<std::int64_t>(want.size())}, std::move(data)};
    const NdArray b = ndarray_from(unpack(pack(to_value(a))));
    EXPECT_EQ(to_doubles(b), want) << dtype;
  };
  check("<f8", [] { Bytes b(8); double d = -0.125; std::memcpy(b.data(), &d, 8); return b; }(), {-0.125});
  check(">f8", Bytes{0x3F, 0xF8, 0, 0, 0, 0, 0, 0}, {1.5});
  check("<f2", Bytes{0x00, 0x3C, 0x00, 0xC0}, {1.0, -2.0});  // binary16 1.0 and -2.0
  check("<i2", Bytes{0xFE, 0xFF, 0x10, 0x00}, {-2.0, 16.0});
  check("|u1", Bytes{0, 255}, {0.0, 255.0});
  check("|b1", Bytes{1, 0}, {1.0, 0.0});
  check("<i8", Bytes{0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF}, {-1.0});
  EXPECT_THROW(parse_dtype("|O8"), MsgpackError);
  EXPECT_THROW(parse_dtype("<c8"), MsgpackError);
  NdArray short_data{"<f4", {3}, Bytes(8)};
  EXPECT_THROW(ndarray_from(to_value(short_data)), MsgpackError);
}

TEST(NdArray, NpGenericScalars) {
  Map m;
  m.emplace_back(Value::bin("__npgeneric__"), Value(true));
  m.emplace_back(Value::bin("data"), Value(0.75));
  m.emplace_back(Value::bin("dtype"), Value("<f8"));
  EXPECT_EQ(scalar_from(unpack(pack(Value(m)))), 0.75);
  EXPECT_THROW(scalar_from(Value("x")), MsgpackError);
}
