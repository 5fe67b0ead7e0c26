// sensor_model.h: the linear transfer and noise the simulator feeds eq. (1).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "clap/pressure/sensor_model.h"

namespace clap::pressure {
namespace {

TEST(SensorModel, EndpointsAreTheCharacterisationWithoutNoise) {
  CircuitCharacterisation c;
  c.noise_std_v = 0.0;
  std::mt19937_64 rng(1);
  EXPECT_DOUBLE_EQ(module_voltage(c, 0.0, rng), c.ambient_v);
  EXPECT_DOUBLE_EQ(module_voltage(c, 1.0, rng), c.sealed_v);
  EXPECT_NEAR(module_voltage(c, 0.5, rng), 0.5 * (c.sealed_v + c.ambient_v), 1e-12);  // linear
  EXPECT_DOUBLE_EQ(module_voltage(c, 2.0, rng), c.sealed_v);    // clamped
  EXPECT_DOUBLE_EQ(module_voltage(c, -1.0, rng), c.ambient_v);  // clamped
}

TEST(SensorModel, DefaultEndpointsSitJustOutsideThePaperThresholds) {
  // Sec. III-A: thresholds "placed just inside the two ends of that range".
  const CircuitCharacterisation c;
  EXPECT_LT(voltage_to_microvolts(c.sealed_v), c.thresholds.tau_low_uv);
  EXPECT_GE(voltage_to_microvolts(c.ambient_v), c.thresholds.tau_high_uv);
  EXPECT_EQ(clap_classify_uv(voltage_to_microvolts(c.sealed_v), &c.thresholds), CLAP_REGIME_SEALED);
  EXPECT_EQ(clap_classify_uv(voltage_to_microvolts(c.ambient_v), &c.thresholds), CLAP_REGIME_OPEN);
}

TEST(SensorModel, NoiseHasTheConfiguredSpreadAndTheSeedRepeats) {
  CircuitCharacterisation c;
  std::mt19937_64 a(7), b(7);
  double sum = 0, sum2 = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double v = module_voltage(c, 0.5, a);
    ASSERT_EQ(v, module_voltage(c, 0.5, b));
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n;
  const double sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.5 * (c.sealed_v + c.ambient_v), 4 * c.noise_std_v / std::sqrt(n));
  EXPECT_NEAR(sd, c.noise_std_v, 0.05 * c.noise_std_v);
}

TEST(SensorModel, NeverNegativeAtTheSealedEnd) {
  CircuitCharacterisation c;
  c.sealed_v = 0.0;
  c.noise_std_v = 0.01;
  std::mt19937_64 rng(3);
  for (int i = 0; i < 1000; ++i) ASSERT_GE(module_voltage(c, 1.0, rng), 0.0);
}

TEST(SensorModel, MicrovoltsRoundToNearest) {
  EXPECT_EQ(voltage_to_microvolts(0.0100004), 10000);
  EXPECT_EQ(voltage_to_microvolts(0.0100006), 10001);
  EXPECT_EQ(voltage_to_microvolts(0.22), 220000);
}

}  // namespace
}  // namespace clap::pressure

// board_model.h: the simulator's path through the board's decoding.
#include "clap/pressure/board_model.h"

namespace clap::pressure {
namespace {

TEST(BoardModel, QuantisesLikeTheAdcAndDecodesLikeTheFirmware) {
  const auto t = clap_default_thresholds();
  EXPECT_EQ(adc_count(0.0), 0);
  EXPECT_EQ(adc_count(-0.1), 0);
  EXPECT_EQ(adc_count(0.004), 3);     // 0.004 * 1024 / 1.1 = 3.72
  EXPECT_EQ(adc_count(2.0), 1023);    // beyond the reference: the top rail
  // Round trip: the count's voltage (integer uV, truncated) plus 1 uV lies inside its step.
  for (std::uint16_t c : {1, 9, 10, 204, 205, 1000}) EXPECT_EQ(adc_count(clap_adc_to_uv(c) * 1e-6 + 1e-6), c);
  EXPECT_EQ(simulated_state(0.004, t, 1.0).regime, ContactRegime::kSealed);
  EXPECT_TRUE(simulated_state(0.004, t, 1.0).held());
  EXPECT_EQ(simulated_state(0.1, t, 1.0).regime, ContactRegime::kLeaking);
  EXPECT_EQ(simulated_state(0.236, t, 1.0).regime, ContactRegime::kOpen);
  // A dead sensor (0 V) is a rail, not a seal.
  const auto dead = simulated_state(0.0, t, 1.0);
  EXPECT_EQ(dead.regime, ContactRegime::kUnknown);
  EXPECT_EQ(dead.health, Health::kRail);
  EXPECT_FALSE(dead.held());
  // Quantisation moves the switching points to the count boundaries: 10 counts = 10.74 mV.
  EXPECT_EQ(simulated_state(0.0107, t, 1.0).regime, ContactRegime::kSealed);   // 9 counts
  EXPECT_EQ(simulated_state(0.0108, t, 1.0).regime, ContactRegime::kLeaking);  // 10 counts
}

}  // namespace
}  // namespace clap::pressure
