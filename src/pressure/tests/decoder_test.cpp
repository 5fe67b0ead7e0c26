// FrameDecoder: framing, CRC, resynchronisation, sequence gaps, clock unwrap.
#include <gtest/gtest.h>

#include <random>

#include "clap/pressure/decoder.h"

namespace clap::pressure {
namespace {

clap_sample_frame sample(std::uint16_t seq, std::uint32_t t_us, std::uint16_t adc,
                         clap_regime r = CLAP_REGIME_LEAKING, std::uint8_t flags = 0) {
  return clap_sample_frame{seq, t_us, adc, static_cast<std::uint8_t>(r), flags};
}

struct Collect {
  FrameDecoder d;
  std::vector<BoardSample> got;
  Collect() {
    d.on_sample([this](const BoardSample& s) { got.push_back(s); });
  }
};

TEST(Crc16, MatchesTheCcittFalseCheckValue) {
  const std::uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(clap_crc16(check, sizeof check), 0x29B1);  // the catalogue's check value
}

TEST(AdcConversion, FollowsTheDatasheetTransfer) {
  EXPECT_EQ(clap_adc_to_uv(0), 0);
  EXPECT_EQ(clap_adc_to_uv(1), 1074);        // 1.1 V / 1024
  EXPECT_EQ(clap_adc_to_uv(1023), 1098925);  // 1023 * 1.1e6 / 1024
  EXPECT_TRUE(clap_adc_at_rail(0));
  EXPECT_TRUE(clap_adc_at_rail(1023));
  EXPECT_FALSE(clap_adc_at_rail(4));  // a sealed line: a few counts above the rail
}

TEST(FrameDecoder, RoundTripsSampleFieldsByteByByte) {
  Collect c;
  const auto f = encode_sample(sample(7, 123456789u, 512, CLAP_REGIME_OPEN, CLAP_FLAG_OVERRUN));
  ASSERT_EQ(f.size(), 16u);
  for (auto b : f) c.d.feed(&b, 1);
  ASSERT_EQ(c.got.size(), 1u);
  EXPECT_EQ(c.got[0].seq, 7);
  EXPECT_EQ(c.got[0].t_us, 123456789u);
  EXPECT_EQ(c.got[0].adc, 512);
  EXPECT_EQ(c.got[0].voltage_uv, clap_adc_to_uv(512));
  EXPECT_EQ(c.got[0].regime, ContactRegime::kOpen);
  EXPECT_EQ(c.got[0].flags, CLAP_FLAG_OVERRUN);
}

TEST(FrameDecoder, ResynchronisesAfterGarbageAndCountsCrcFailures) {
  Collect c;
  std::vector<std::uint8_t> stream = {0x00, 0xA5, 0x5A, 0x01, 0x0A, 0x11, 0xA5, 0xA5};  // fake header, cut
  auto good1 = encode_sample(sample(1, 1000, 100));
  auto bad = encode_sample(sample(2, 2000, 100));
  bad[8] ^= 0x40;  // corrupt payload
  auto good2 = encode_sample(sample(3, 3000, 100));
  stream.insert(stream.end(), good1.begin(), good1.end());
  stream.insert(stream.end(), bad.begin(), bad.end());
  stream.insert(stream.end(), good2.begin(), good2.end());
  c.d.feed(stream);
  ASSERT_EQ(c.got.size(), 2u);
  EXPECT_EQ(c.got[0].seq, 1);
  EXPECT_EQ(c.got[1].seq, 3);
  EXPECT_GE(c.d.stats().crc_errors, 2u);  // the fake header and the corrupted frame
  EXPECT_EQ(c.d.stats().seq_gaps, 1u);    // seq 2 was lost
  EXPECT_EQ(c.d.stats().samples_lost, 1u);
}

TEST(FrameDecoder, FindsAFrameThatStartsInsideATruncatedOne) {
  Collect c;
  auto cut = encode_sample(sample(1, 1000, 100));
  cut.resize(9);  // truncated mid-payload
  auto good = encode_sample(sample(2, 4333, 100));
  cut.insert(cut.end(), good.begin(), good.end());
  c.d.feed(cut);
  ASSERT_EQ(c.got.size(), 1u);
  EXPECT_EQ(c.got[0].seq, 2);
}

TEST(FrameDecoder, CountsSequenceGapsAcrossTheU16Wrap) {
  Collect c;
  for (std::uint16_t s : {65534, 65535, 0, 1, 5}) c.d.feed(encode_sample(sample(s, 1000u + s, 10)));
  EXPECT_EQ(c.d.stats().seq_gaps, 1u);
  EXPECT_EQ(c.d.stats().samples_lost, 3u);
}

TEST(FrameDecoder, UnwrapsTheBoardClockAndDetectsARestart) {
  Collect c;
  c.d.feed(encode_sample(sample(0, 0xFFFFF000u, 10)));
  c.d.feed(encode_sample(sample(1, 0x00000200u, 10)));  // wrapped: +0x1200 us
  ASSERT_EQ(c.got.size(), 2u);
  EXPECT_EQ(c.got[1].board_time_us - c.got[0].board_time_us, 0x1200);
  c.d.feed(encode_sample(sample(0, 0x00000100u, 10)));  // went back 256 us: a reboot
  EXPECT_EQ(c.d.stats().restarts, 1u);
  EXPECT_EQ(c.got[2].board_time_us, 0x100);
}

TEST(FrameDecoder, RejectsWellFramedNonsense) {
  Collect c;
  auto f = encode_sample(sample(1, 1, 2000));  // adc beyond 10 bits, valid CRC
  c.d.feed(f);
  std::vector<std::uint8_t> unknown(CLAP_FRAME_MAX_BYTES);
  const std::uint8_t payload[3] = {1, 2, 3};
  unknown.resize(clap_frame_pack(0x42, payload, 3, unknown.data()));
  c.d.feed(unknown);
  EXPECT_TRUE(c.got.empty());
  EXPECT_EQ(c.d.stats().malformed, 2u);
}

TEST(FrameDecoder, SurvivesRandomBytesAndRecoversAfterThem) {
  Collect c;
  std::mt19937 rng(42);
  std::vector<std::uint8_t> noise(100000);
  for (auto& b : noise) b = static_cast<std::uint8_t>(rng() & 0xFF);
  c.d.feed(noise);
  const auto before = c.got.size();
  c.d.feed(encode_sample(sample(9, 9, 9)));
  c.d.feed(encode_sample(sample(10, 10, 9)));
  ASSERT_GE(c.got.size(), before + 1);
  EXPECT_EQ(c.got.back().seq, 10);
}

TEST(CommandFrames, EncoderRefusesInvertedThresholds) {
  EXPECT_THROW(encode_set_thresholds({220000, 10000}), std::invalid_argument);
  EXPECT_THROW(encode_set_thresholds({10000, 10000}), std::invalid_argument);
  EXPECT_EQ(encode_set_thresholds({10000, 220000}).size(), 14u);
}

}  // namespace
}  // namespace clap::pressure
