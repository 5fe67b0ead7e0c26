// The XGZP6847A pressure module and the board's analogue front end as the
// simulator sees them (FACTS §3): a linear transfer from line vacuum to the
// board signal the eq. (1) decoder reads, plus sensor noise. The endpoints
// are the circuit's characterisation (pump, cup, tube), configuration with
// defaults just outside the paper's thresholds, as Sec. III-A describes:
// "placed just inside the two ends of that range".
#pragma once

#include <random>

#include "clap/pressure/regime.h"

namespace clap::pressure {

struct CircuitCharacterisation {
  double sealed_v = 0.004;    // board signal with the line at the pump's vacuum limit
  double ambient_v = 0.236;   // board signal with the line at ambient pressure
  double noise_std_v = 0.0015;  // white noise on the signal (module +-2 % FSS, ADC)
  clap_thresholds thresholds = clap_default_thresholds();  // tau_l, tau_h (eq. 1)
};

// vacuum_fraction: 0 = ambient, 1 = the pump's limit (a sealed line).
// Returns the board signal in volts, noise included; never below 0.
template <class Rng>
double module_voltage(const CircuitCharacterisation& c, double vacuum_fraction, Rng& rng) {
  if (vacuum_fraction < 0) vacuum_fraction = 0;
  if (vacuum_fraction > 1) vacuum_fraction = 1;
  const double clean = c.ambient_v + (c.sealed_v - c.ambient_v) * vacuum_fraction;
  std::normal_distribution<double> noise(0.0, c.noise_std_v);
  const double v = clean + noise(rng);
  return v < 0 ? 0 : v;
}

inline int voltage_to_microvolts(double v) { return static_cast<int>(v * 1e6 + (v >= 0 ? 0.5 : -0.5)); }

}  // namespace clap::pressure
