// Characterising a pneumatic circuit (Sec. III-A): measure the sealed and
// ambient endpoints of the board signal and place tau_l, tau_h "just inside
// the two ends of that range". The endpoints are a property of the pump, cup
// and tube, so a new circuit gets new thresholds; the paper's (0.01 V,
// 0.22 V) sit about 3 % and 7 % of the range inside its endpoints.
//
// Rule: each endpoint's noise band edge is taken (99th percentile of the
// sealed samples, 1st percentile of the ambient ones) and the threshold is
// placed kInsideFraction of the span (median to median) inside that edge.
#pragma once

#include <vector>

#include "clap/pressure/recording.h"

namespace clap::pressure {

inline constexpr double kInsideFraction = 0.03;

struct Endpoint {
  double median_v = 0;
  double low_v = 0;   // 1st percentile
  double high_v = 0;  // 99th percentile
  std::size_t samples = 0;
};

struct Characterisation {
  Endpoint sealed;
  Endpoint ambient;
  clap_thresholds thresholds{};  // proposed tau_l, tau_h in microvolts
};

// Voltages of the usable samples (rail samples and regime-unknown frames are dropped).
std::vector<double> usable_voltages(const std::vector<TimedSample>& samples);

// Throws std::invalid_argument naming the problem: fewer than 30 usable
// samples at an endpoint, or bands that overlap / leave no room for a
// leaking regime between them.
Characterisation characterise(const std::vector<double>& sealed_v, const std::vector<double>& ambient_v);

// One recording holding both endpoints (e.g. sealed, leaking, released):
// the 5th/95th percentiles locate the endpoints; samples within a quarter of
// the range of one are taken as that endpoint, those between are dropped.
Characterisation characterise_sweep(const std::vector<double>& voltages);

}  // namespace clap::pressure
