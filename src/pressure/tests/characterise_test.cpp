// Threshold placement from measured endpoints (Sec. III-A).
#include <gtest/gtest.h>

#include <random>

#include "clap/pressure/characterise.h"
#include "clap/pressure/sensor_model.h"

namespace clap::pressure {
namespace {

std::vector<double> endpoint_samples(double vacuum_fraction, int n, unsigned seed) {
  CircuitCharacterisation c;  // the default circuit: 0.004 V sealed, 0.236 V ambient
  std::mt19937_64 rng(seed);
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(module_voltage(c, vacuum_fraction, rng));
  return v;
}

TEST(Characterise, ThePaperCircuitGetsThresholdsNearThePapers) {
  const auto c = characterise(endpoint_samples(1.0, 600, 1), endpoint_samples(0.0, 600, 2));
  EXPECT_NEAR(c.sealed.median_v, 0.004, 0.0005);
  EXPECT_NEAR(c.ambient.median_v, 0.236, 0.0005);
  // Just inside the two ends: between each endpoint's noise band and the paper's value +-5 mV.
  EXPECT_GT(c.thresholds.tau_low_uv, voltage_to_microvolts(c.sealed.high_v));
  EXPECT_LT(c.thresholds.tau_high_uv, voltage_to_microvolts(c.ambient.low_v));
  EXPECT_NEAR(c.thresholds.tau_low_uv, 10000, 5000);
  EXPECT_NEAR(c.thresholds.tau_high_uv, 220000, 8000);
  // Every measured sample falls in its own regime under the proposal.
  for (double v : endpoint_samples(1.0, 600, 3)) {
    EXPECT_EQ(clap_classify_uv(voltage_to_microvolts(v), &c.thresholds), CLAP_REGIME_SEALED);
  }
}

TEST(Characterise, ASweepSplitsIntoItsTwoEndpoints) {
  auto v = endpoint_samples(1.0, 300, 4);
  const auto a = endpoint_samples(0.0, 300, 5);
  v.insert(v.end(), a.begin(), a.end());
  const auto leak = endpoint_samples(0.5, 300, 8);  // a leak between the ends is neither endpoint
  v.insert(v.end(), leak.begin(), leak.end());
  const auto c = characterise_sweep(v);
  EXPECT_NEAR(c.thresholds.tau_low_uv, 10000, 5000);
  EXPECT_EQ(c.sealed.samples, 300u);
  EXPECT_EQ(c.ambient.samples, 300u);
}

TEST(Characterise, RefusesOverlappingOrTooShortEndpoints) {
  EXPECT_THROW(characterise(endpoint_samples(0.5, 300, 6), endpoint_samples(0.5, 300, 7)), std::invalid_argument);
  EXPECT_THROW(characterise(endpoint_samples(1.0, 10, 6), endpoint_samples(0.0, 300, 7)), std::invalid_argument);
}

}  // namespace
}  // namespace clap::pressure
