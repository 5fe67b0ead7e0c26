// Recordings round-trip through CSV and HDF5; bad files fail with their name.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "clap/pressure/recording.h"

namespace clap::pressure {
namespace {

std::vector<TimedSample> some_samples() {
  std::vector<TimedSample> v;
  for (int i = 0; i < 50; ++i) {
    TimedSample t;
    t.host_time_s = 12345.678901234 + i / 300.0;
    t.sample.seq = static_cast<std::uint16_t>(65530 + i);
    t.sample.board_time_us = (std::int64_t{1} << 32) + i * 3333;
    t.sample.t_us = static_cast<std::uint32_t>(t.sample.board_time_us);
    t.sample.adc = static_cast<std::uint16_t>(i * 20 + 1);
    t.sample.voltage_uv = clap_adc_to_uv(t.sample.adc);
    t.sample.regime = static_cast<ContactRegime>(i % 4);
    t.sample.flags = static_cast<std::uint8_t>(i % 3);
    v.push_back(t);
  }
  return v;
}

class Recording : public ::testing::TestWithParam<const char*> {};

TEST_P(Recording, RoundTripsEveryField) {
  const auto path = (std::filesystem::temp_directory_path() / ("clap_rec_test" + std::string(GetParam()))).string();
  const auto in = some_samples();
  write_recording(path, in);
  const auto out = read_recording(path);
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_DOUBLE_EQ(out[i].host_time_s, in[i].host_time_s);
    EXPECT_EQ(out[i].sample.board_time_us, in[i].sample.board_time_us);
    EXPECT_EQ(out[i].sample.seq, in[i].sample.seq);
    EXPECT_EQ(out[i].sample.adc, in[i].sample.adc);
    EXPECT_EQ(out[i].sample.voltage_uv, in[i].sample.voltage_uv);
    EXPECT_EQ(out[i].sample.regime, in[i].sample.regime);
    EXPECT_EQ(out[i].sample.flags, in[i].sample.flags);
  }
  std::filesystem::remove(path);
}

INSTANTIATE_TEST_SUITE_P(Formats, Recording, ::testing::Values(".csv", ".h5"));

TEST(RecordingErrors, NameTheFileAndTheProblem) {
  const auto dir = std::filesystem::temp_directory_path();
  try {
    read_recording((dir / "x.txt").string());
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("extension"), std::string::npos);
  }
  const auto bad = (dir / "clap_bad_rec.csv").string();
  {
    std::ofstream(bad) << "host_time_s,board_time_us,seq,adc,voltage_v,regime,flags\n1.0,2,3,4000,0.1,1,0\n";
  }
  try {
    read_recording(bad);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("clap_bad_rec.csv"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("out of range"), std::string::npos);
  }
  {
    std::ofstream(bad) << "time,value\n";
  }
  EXPECT_THROW(read_recording(bad), std::runtime_error);
  EXPECT_THROW(read_recording((dir / "does_not_exist.h5").string()), std::runtime_error);
  std::filesystem::remove(bad);
}

}  // namespace
}  // namespace clap::pressure
