// Configuration of the simulated robot: physics rate, arm servo, the suction cup and its
// vacuum line, cameras. Plain data with a comment per field; validate() is the one place
// that checks it (throws std::invalid_argument naming the bad field).
//
// The cup model (DESIGN.md §3, paper Sec. III-A) in one paragraph: while the driver
// sucks, the lip circle is sampled each physics step against the faces of every block.
// Sealed = the whole lip on one face, flush (tilt < seal_max_tilt_deg) and pressed; leaking =
// sucking with the lip partly on a face, tilted or not pressed; open = free air or release.
// A press that fails to seal (bad geometry, or the seeded seal_failure_probability) latches
// the leak until the lip is lifted clear by relift_clearance_m. The line vacuum follows a
// first-order response toward the regime's level, goes through the module's linear transfer
// with noise (pressure/sensor_model.h) and the shared eq. (1) decoder.
#pragma once

#include <cstdint>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/pressure/sensor_model.h"

namespace clap::sim {

struct CupConfig {
  double lip_radius_m = 0.016;       // lip (sealing ring) radius
  int lip_samples = 24;              // points sampled around the lip circle
  double face_gap_m = 0.002;         // a lip point within this height of a face counts as on it
  double seal_max_tilt_deg = 3.0;    // cup axis vs face normal for a flush seal
  double press_force_n = 1.0;        // cup-on-face normal force that counts as pressed
  double relift_clearance_m = 0.004; // lift the lip this far off every face to clear a latched leak
  double seal_failure_probability = 0.1;  // a good-looking press that still leaks (missed grasps)
  // Line vacuum fraction (0 ambient .. 1 pump limit) each regime settles to.
  double open_vacuum = 0.03;         // sucking in free air
  double leak_vacuum_min = 0.30;     // leaking with almost none of the lip on the face
  double leak_vacuum_max = 0.80;     // leaking with the whole lip on the face (tilted / failed)
  double rise_time_constant_s = 0.015;     // first-order rise toward the regime's level
  double release_time_constant_s = 0.006;  // the driver breaks the vacuum fast on release
  // Holding: force capacity = pump_vacuum_pa * vacuum * pi r^2; moment capacity = that
  // force * lip radius * peel_factor (a bellows lip peels long before it slides).
  double pump_vacuum_pa = 30000.0;
  double peel_factor = 0.2;       // 22 mm off centre, 0.25 kg hangs at 0.8 of capacity
  double hold_release_vacuum = 0.35;  // below this vacuum a held block is let go
  double overload_time_s = 0.010;     // load beyond capacity this long breaks the seal
  // The bellows' rotational compliance: solref (time constant, damping ratio) of the weld
  // that holds the block's orientation (its position is held by a stiff point constraint at
  // the lip) and its impedance (solimp dmin = dmax): an off-centre hold tilts the block,
  // about 2 degrees at 12 mm off centre and 3.5 at 22 mm with the defaults.
  double weld_timeconst_s = 0.3;
  double weld_dampratio = 1.0;
  double weld_impedance = 0.2;
};

struct ServoConfig {
  // Position actuators per joint (N m / rad) and joint damping (N m s / rad); gravity of
  // the arm is compensated like the real controller does (qfrc_applied = bias).
  std::array<double, kNumArmJoints> kp{900, 1200, 900, 300, 200, 100};
  std::array<double, kNumArmJoints> damping{20, 25, 18, 6, 4, 2};
  double armature = 0.05;            // kg m^2 reflected rotor inertia per joint
};

struct SimConfig {
  double timestep_s = 1.0 / 600.0;   // 20 physics steps per 30 Hz control period
  double pressure_hz = 300.0;        // board sample rate (Sec. III-A: up to 300 Hz)
  int image_width = 96;              // 0 = no images (observe() leaves them empty)
  int image_height = 96;
  // 0 = no fovea; else observe() also renders the head camera's window
  // around the cup (sim/fovea.h) at image_width px, this many times the
  // head image's pixel density.
  double fovea_zoom = 0.0;
  double block_mass_kg = 0.25;       // an 80 mm pine cube
  double block_friction = 0.8;
  std::uint64_t seed = 0;            // mixed with SceneSpec::seed for seal failures and noise
  kinematics::ToolGeometry tool;     // flange and cup offsets (FK and MJCF agree)
  CupConfig cup;
  ServoConfig servo;
  pressure::CircuitCharacterisation circuit;  // endpoints, noise, tau_l / tau_h (eq. 1)

  // Physics steps per control period; validate() requires it to be an integer.
  int steps_per_control() const;
  // Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

}  // namespace clap::sim
