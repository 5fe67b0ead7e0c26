// Endpoint statistics and threshold placement (characterise.h).
#include "clap/pressure/characterise.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "clap/pressure/sensor_model.h"

namespace clap::pressure {
namespace {

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - static_cast<double>(lo));
}

Endpoint endpoint(const std::vector<double>& v, const char* name) {
  if (v.size() < 30) {
    throw std::invalid_argument(std::string(name) + " endpoint: " + std::to_string(v.size()) +
                                " usable samples, need at least 30 (record longer, check the sensor)");
  }
  return {percentile(v, 0.5), percentile(v, 0.01), percentile(v, 0.99), v.size()};
}

}  // namespace

std::vector<double> usable_voltages(const std::vector<TimedSample>& samples) {
  std::vector<double> v;
  for (const auto& t : samples) {
    if (t.sample.at_rail() || t.sample.regime == ContactRegime::kUnknown) continue;
    v.push_back(t.sample.voltage_uv * 1e-6);
  }
  return v;
}

Characterisation characterise(const std::vector<double>& sealed_v, const std::vector<double>& ambient_v) {
  Characterisation c;
  c.sealed = endpoint(sealed_v, "sealed");
  c.ambient = endpoint(ambient_v, "ambient");
  const double span = c.ambient.median_v - c.sealed.median_v;
  if (span <= 0 || c.sealed.high_v >= c.ambient.low_v) {
    throw std::invalid_argument("the sealed and ambient readings overlap (sealed 99th percentile " +
                                std::to_string(c.sealed.high_v) + " V, ambient 1st percentile " +
                                std::to_string(c.ambient.low_v) +
                                " V): the circuit does not separate the regimes; check pump, cup and tube");
  }
  const double tau_l = c.sealed.high_v + kInsideFraction * span;
  const double tau_h = c.ambient.low_v - kInsideFraction * span;
  c.thresholds = {voltage_to_microvolts(tau_l), voltage_to_microvolts(tau_h)};
  if (!clap_thresholds_valid(&c.thresholds)) {
    throw std::invalid_argument("the endpoints are too noisy to leave room for a leaking band between them");
  }
  return c;
}

Characterisation characterise_sweep(const std::vector<double>& voltages) {
  if (voltages.size() < 60) throw std::invalid_argument("recording too short to hold both endpoints");
  // The 5th and 95th percentiles stand for the two endpoints; samples within
  // a quarter of the range of either belong to it, the rest (leaks and the
  // transients between) are neither endpoint and are left out.
  const double lo = percentile(voltages, 0.05), hi = percentile(voltages, 0.95);
  const double band = 0.25 * (hi - lo);
  std::vector<double> sealed, ambient;
  for (double v : voltages) {
    if (v <= lo + band) sealed.push_back(v);
    else if (v >= hi - band) ambient.push_back(v);
  }
  return characterise(sealed, ambient);
}

}  // namespace clap::pressure
