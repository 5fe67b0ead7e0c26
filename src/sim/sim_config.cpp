#include "clap/sim/sim_config.h"

#include "clap/sim/camera_geometry.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace clap::sim {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("SimConfig: " + what);
}

}  // namespace

int SimConfig::steps_per_control() const {
  return static_cast<int>(std::lround(kControlPeriodS / timestep_s));
}

void SimConfig::validate() const {
  require(std::isfinite(timestep_s) && timestep_s > 0 && timestep_s <= 0.01,
          "timestep_s must be in (0, 0.01] s");
  require(std::abs(steps_per_control() * timestep_s - kControlPeriodS) < 1e-9,
          "timestep_s must divide the 30 Hz control period into an integer number of steps");
  require(pressure_hz > 0 && pressure_hz <= 1.0 / timestep_s + 1e-9,
          "pressure_hz must be positive and at most the physics rate");
  require(image_width >= 0 && image_height >= 0 && (image_width == 0) == (image_height == 0),
          "image_width and image_height must both be 0 (no images) or both positive");
  require(is_valid_fovea_zoom(fovea_zoom) && (fovea_zoom == 0.0 || image_width > 0),
          "fovea_zoom must be 0 (no fovea) or in [1, 16] with images on");
  require(block_mass_kg > 0, "block_mass_kg must be positive");
  require(block_friction > 0, "block_friction must be positive");
  require(tool.flange_offset_m >= 0 && tool.cup_length_m > 0, "tool offsets must be positive");
  require(cup.lip_radius_m > 0.002 && cup.lip_radius_m < 0.04,
          "cup.lip_radius_m must be in (2, 40) mm (the block face is 80 mm)");
  require(cup.lip_samples >= 8, "cup.lip_samples must be at least 8");
  require(cup.face_gap_m > 0, "cup.face_gap_m must be positive");
  require(cup.seal_max_tilt_deg > 0 && cup.seal_max_tilt_deg < 45, "cup.seal_max_tilt_deg out of range");
  require(cup.press_force_n >= 0, "cup.press_force_n must be non-negative");
  require(cup.relift_clearance_m > cup.face_gap_m, "cup.relift_clearance_m must exceed face_gap_m");
  require(cup.seal_failure_probability >= 0 && cup.seal_failure_probability <= 1,
          "cup.seal_failure_probability must be in [0, 1]");
  require(0 <= cup.open_vacuum && cup.open_vacuum < cup.leak_vacuum_min &&
              cup.leak_vacuum_min <= cup.leak_vacuum_max && cup.leak_vacuum_max < 1,
          "cup vacuum levels must satisfy 0 <= open < leak_min <= leak_max < 1");
  require(cup.rise_time_constant_s > 0 && cup.release_time_constant_s > 0,
          "cup time constants must be positive");
  require(cup.pump_vacuum_pa > 0 && cup.peel_factor > 0, "cup holding parameters must be positive");
  require(cup.hold_release_vacuum > 0 && cup.hold_release_vacuum < 1,
          "cup.hold_release_vacuum must be in (0, 1)");
  require(cup.weld_timeconst_s >= 2 * timestep_s,
          "cup.weld_timeconst_s must be at least two physics steps (MuJoCo stability)");
  require(cup.weld_dampratio > 0, "cup.weld_dampratio must be positive");
  require(cup.weld_impedance > 0 && cup.weld_impedance < 1, "cup.weld_impedance must be in (0, 1)");
  for (int i = 0; i < kNumArmJoints; ++i)
    require(servo.kp[i] > 0 && servo.damping[i] >= 0, "servo gains must be positive");
  require(servo.armature >= 0, "servo.armature must be non-negative");
  require(circuit.sealed_v < circuit.ambient_v && circuit.noise_std_v >= 0 &&
              clap_thresholds_valid(&circuit.thresholds),
          "circuit characterisation must have sealed_v < ambient_v and 0 < tau_l < tau_h");
}

}  // namespace clap::sim
