// Health rules, clock mapping with known drift, and the 300 Hz -> 30 Hz rule.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "clap/pressure/contact_state.h"
#include "clap/pressure/source.h"

namespace clap::pressure {
namespace {

BoardSample board_sample(std::uint16_t seq, std::int64_t t_us, ContactRegime r, std::uint16_t adc = 100,
                         std::uint8_t flags = 0) {
  BoardSample s;
  s.seq = seq;
  s.board_time_us = t_us;
  s.t_us = static_cast<std::uint32_t>(t_us);
  s.adc = adc;
  s.voltage_uv = clap_adc_to_uv(adc);
  s.regime = r;
  s.flags = flags;
  return s;
}

TEST(ContactState, FieldsFollowEq2) {
  const auto c = assess(board_sample(1, 0, ContactRegime::kSealed, 4), 1.0, 1.003, false);
  EXPECT_EQ(c.health, Health::kOk);
  EXPECT_TRUE(c.held());
  EXPECT_EQ(c.u(), 0.0);  // u_t = 1 - h_t
  EXPECT_NEAR(c.age_s, 0.003, 1e-12);
  EXPECT_NEAR(c.voltage_v, clap_adc_to_uv(4) * 1e-6, 1e-12);
  const auto l = assess(board_sample(1, 0, ContactRegime::kLeaking), 1.0, 1.003, false);
  EXPECT_FALSE(l.held());
  EXPECT_EQ(l.u(), 1.0);
  EXPECT_EQ(l.reading().regime, ContactRegime::kLeaking);
}

TEST(ContactState, StaleRailAndCrcBurstAreUnknownAndNeverHeld) {
  const auto sealed = board_sample(1, 0, ContactRegime::kSealed, 4);
  const auto stale = assess(sealed, 1.0, 1.0 + kStaleAfterS + 1e-4, false);
  EXPECT_EQ(stale.health, Health::kStale);
  EXPECT_EQ(stale.regime, ContactRegime::kUnknown);
  EXPECT_FALSE(stale.held());
  EXPECT_EQ(stale.u(), 1.0);
  const auto fresh = assess(sealed, 1.0, 1.0 + kStaleAfterS - 1e-4, false);
  EXPECT_TRUE(fresh.held());
  // The board marks rail samples unknown already; the host does not trust the regime either.
  const auto rail = assess(board_sample(1, 0, ContactRegime::kSealed, 0, CLAP_FLAG_RAIL_FAULT), 1.0, 1.001, false);
  EXPECT_EQ(rail.health, Health::kRail);
  EXPECT_FALSE(rail.held());
  const auto crc = assess(sealed, 1.0, 1.001, true);
  EXPECT_EQ(crc.health, Health::kCrcBurst);
  EXPECT_FALSE(crc.held());
}

// Synthetic stream: board at 300 Hz with a crystal error, host receive =
// true time + fixed offset + random latency (>= 0).
struct Stream {
  double drift;      // host seconds per board second - 1
  double offset_s;
  std::vector<TimedSample> samples;
  std::vector<double> true_host;  // host time of the sampling instant
  Stream(double drift_ppm, double offset, int n, unsigned seed) : drift(drift_ppm * 1e-6), offset_s(offset) {
    std::mt19937 rng(seed);
    std::exponential_distribution<double> latency(1.0 / 0.002);  // mean 2 ms
    for (int i = 0; i < n; ++i) {
      const std::int64_t t_us = static_cast<std::int64_t>(std::llround(i * 1e6 / 300.0));
      const double host_true = offset + t_us * 1e-6 * (1 + drift);
      const ContactRegime r = (i / 30) % 2 == 0 ? ContactRegime::kSealed : ContactRegime::kLeaking;
      samples.push_back({board_sample(static_cast<std::uint16_t>(i), t_us, r), host_true + 0.0002 + latency(rng)});
      true_host.push_back(host_true);
    }
  }
};

TEST(ClockMap, RecoversOffsetAndDriftFromTheLowerEnvelope) {
  for (double ppm : {-200.0, 0.0, 150.0}) {
    Stream s(ppm, 1000.0, 300 * 10, 5);
    ClockMap m;
    for (const auto& t : s.samples) m.add(t.sample.board_time_us * 1e-6, t.host_time_s);
    EXPECT_NEAR(m.drift(), ppm * 1e-6, 20e-6) << ppm << " ppm";
    // Mapped times land within a fraction of a millisecond of the truth
    // (the envelope keeps the minimum latency, 0.2 ms here).
    for (std::size_t i = s.samples.size() / 2; i < s.samples.size(); i += 97) {
      EXPECT_NEAR(m.to_host(s.samples[i].sample.board_time_us * 1e-6), s.true_host[i], 0.0006);
    }
  }
}

TEST(Synchroniser, PicksTheLatestSampleBeforeEachCameraFrame) {
  Stream s(100.0, 50.0, 300 * 4, 9);
  Synchroniser sync;
  for (const auto& t : s.samples) sync.push(t);
  int checked = 0;
  for (double cam = 51.0; cam < 53.9; cam += 1.0 / 30.0) {
    const ContactState c = sync.state_at(cam);
    ASSERT_EQ(c.health, Health::kOk);
    // The truth: the last sample whose true sampling instant is <= cam.
    std::size_t k = 0;
    while (k + 1 < s.true_host.size() && s.true_host[k + 1] <= cam) ++k;
    // Within one sample (0.6 ms mapping error vs a 3.3 ms period).
    EXPECT_LE(std::abs(static_cast<int>(c.seq) - static_cast<int>(k)), 1) << cam;
    EXPECT_EQ(c.regime, s.samples[c.seq].sample.regime);
    EXPECT_GE(c.age_s, -1e-9);
    EXPECT_LT(c.age_s, 1.0 / 300 + 0.001);
    ++checked;
  }
  EXPECT_GT(checked, 80);
}

TEST(Synchroniser, UnknownBeforeAnyDataAndAfterTheStreamStops) {
  Stream s(0.0, 10.0, 300, 2);
  Synchroniser sync;
  EXPECT_EQ(sync.state_at(10.0).health, Health::kNoData);
  for (const auto& t : s.samples) sync.push(t);
  const double last = s.true_host.back();
  EXPECT_EQ(sync.state_at(last + 0.010).health, Health::kOk);
  const auto stale = sync.state_at(last + 0.025);
  EXPECT_EQ(stale.health, Health::kStale);
  EXPECT_FALSE(stale.held());
}

TEST(Synchroniser, ACrcBurstMakesTheStateUnknownForAWindow) {
  Stream s(0.0, 10.0, 300, 3);
  Synchroniser sync;
  for (const auto& t : s.samples) sync.push(t);
  const double t = s.true_host[200];
  sync.note_crc_error(t - 0.02);
  EXPECT_EQ(sync.state_at(t).health, Health::kOk);  // one error is not a burst
  sync.note_crc_error(t - 0.01);
  sync.note_crc_error(t - 0.005);
  EXPECT_EQ(sync.state_at(t).health, Health::kCrcBurst);
  EXPECT_EQ(sync.state_at(t).regime, ContactRegime::kUnknown);
  EXPECT_EQ(sync.state_at(t - 0.005 + kCrcBurstWindowS + 0.003).health, Health::kOk);
}

TEST(ReplaySource, UsesTheSameLatestBeforeRule) {
  std::vector<TimedSample> v;
  v.push_back({board_sample(0, 0, ContactRegime::kOpen), 1.000});
  v.push_back({board_sample(1, 3333, ContactRegime::kSealed, 4), 1.0033});
  ReplayPressureSource src(v);
  EXPECT_EQ(src.sample_at(0.99).regime, ContactRegime::kUnknown);
  EXPECT_EQ(src.sample_at(1.002).regime, ContactRegime::kOpen);
  EXPECT_EQ(src.sample_at(1.004).regime, ContactRegime::kSealed);
  EXPECT_EQ(src.sample_at(1.04).regime, ContactRegime::kUnknown);  // stale
  EXPECT_EQ(src.latest().regime, ContactRegime::kSealed);
}

}  // namespace
}  // namespace clap::pressure
