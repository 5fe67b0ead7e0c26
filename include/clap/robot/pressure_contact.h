// Adapts a pressure::PressureSource (the board over serial, a replay) to the
// Z1Robot's contact dependency: the eq. (1) state at the observation's time.
// Header-only so clap_robot does not link the pressure library; a stale or
// missing reading comes back kUnknown from the source, never held.
#pragma once

#include <memory>

#include "clap/pressure/source.h"
#include "clap/robot/z1_robot.h"

namespace clap::robot {

inline ContactFn contact_from(std::shared_ptr<pressure::PressureSource> source) {
  return [source = std::move(source)](double host_time_s) { return source->sample_at(host_time_s).reading(); };
}

}  // namespace clap::robot
