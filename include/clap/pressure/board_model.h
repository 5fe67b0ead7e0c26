// What the pressure board does to a voltage, for the simulator: quantise it
// as the ATmega328P's ADC does (1.1 V internal reference, 10 bits), apply the
// firmware's rail rule and eq. (1) through the same shared C functions, and
// return the same ContactState the serial path produces. So a simulated cup
// and the real board can only differ in the voltage, never in the decoding.
#pragma once

#include <cmath>
#include <cstdint>

#include "clap/pressure/contact_state.h"
#include "clap/pressure/frame.h"

namespace clap::pressure {

// ADC count of an input voltage: floor(V * 1024 / 1.1 V), clamped to 0..1023
// (ATmega328P datasheet, single-ended conversion). Negative or NaN reads 0.
inline std::uint16_t adc_count(double volts) {
  if (!(volts > 0)) return 0;
  const double c = std::floor(volts * 1024.0 / (CLAP_ADC_VREF_UV * 1e-6));
  return static_cast<std::uint16_t>(c >= CLAP_ADC_MAX ? CLAP_ADC_MAX : c);
}

// The board's per-sample decision for a count (firmware/pressure_board/src/board.c):
// a rail count is unknown and flagged, anything else is eq. (1) on its microvolts.
inline BoardSample board_decode(std::uint16_t adc, const clap_thresholds& t) {
  BoardSample s;
  s.adc = adc;
  s.voltage_uv = clap_adc_to_uv(adc);
  if (clap_adc_at_rail(adc)) {
    s.flags = CLAP_FLAG_AT_RAIL;
    s.regime = ContactRegime::kUnknown;
  } else {
    s.regime = static_cast<ContactRegime>(clap_classify_uv(s.voltage_uv, &t));  // eq. (1)
  }
  return s;
}

// A fresh simulated reading of `volts` (age 0) as the runtime would see it.
inline ContactState simulated_state(double volts, const clap_thresholds& t, double time_s) {
  return assess(board_decode(adc_count(volts), t), time_s, time_s, false);
}

}  // namespace clap::pressure
