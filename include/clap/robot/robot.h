// The one contract every arm backend implements: the MuJoCo simulation
// (sim::SimRobot) and the real Unitree Z1 (robot::Z1Robot). Data flows one
// way: sensors -> Observation -> policy -> executor -> Robot.
//
// Lifecycle: construct (configuration errors throw) -> reset() -> repeated
// observe()/step() -> destroy. In the control loop nothing throws: step()
// reports problems through StepStatus.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clap/common/types.h"

namespace clap::robot {

// One RGB frame, row-major, top row first, 3 bytes a pixel.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  // height * width * 3
  bool empty() const { return rgb.empty(); }
};

// The decoded pressure reading at an observation's timestamp (eq. 1).
struct ContactReading {
  ContactRegime regime = ContactRegime::kUnknown;
  double voltage_v = 0.0;  // the board signal the regime was decoded from
  double age_s = 1e9;      // how old the underlying sample is at the observation
  bool held() const { return is_held(regime); }  // h_t; kUnknown is never held
};

// What a policy sees at one 30 Hz tick (eq. 2 builds its state from q and the
// contact reading or the command, depending on the variant's semantics).
struct Observation {
  double time_s = 0.0;                  // robot clock at the camera exposure
  JointVector q{};                      // measured joint angles, rad
  SuctionCode suction_command = SuctionCode::kRelease;  // last command executed
  ContactReading contact;               // decoded pressure, synchronised to time_s
  Image third_person;                   // head camera (D435, third-person)
  Image wrist;                          // wrist camera (D435)
  Image fovea;                          // head camera's window around the cup (sim/fovea.h), when configured
  std::string instruction;              // task text; never names a colour
  // Simulation only, empty on a real arm: the scene's ground truth at this
  // tick, as data::Episode::privileged_state's row (cup tip xyz, pad x, y,
  // yaw, then per block x, y, z, yaw). Read by nothing that claims to run on
  // the real arm: the recorder, and the diagnostic upper bound of
  // policy::ModelConfig::true_object_positions.
  std::vector<float> ground_truth;
};

// One control-period command: absolute joint targets and the cup code.
struct Action {
  JointVector q_target{};
  SuctionCode suction = SuctionCode::kRelease;
};

enum class StepStatus {
  kOk,
  kClipped,         // a target was outside the joint limits and was clipped
  kFault,           // the backend cannot continue (lost link, e-stop, sim blow-up)
};

struct StepResult {
  StepStatus status = StepStatus::kOk;
  Action applied;   // what was actually sent after clipping: this is what gets logged
};

// Known before connecting (LeRobot's habit): what observations look like.
struct RobotSchema {
  std::string name;
  int image_width = 0;
  int image_height = 0;
  JointVector q_min{};
  JointVector q_max{};
  double control_hz = kControlHz;
};

class Robot {
 public:
  virtual ~Robot() = default;
  Robot() = default;
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;

  virtual RobotSchema schema() const = 0;
  // The latest observation (cameras, joints, synchronised contact reading).
  virtual Observation observe() = 0;
  // Applies one action for one control period (1 / control_hz) and returns
  // what was applied. The simulator advances physics; the real arm paces
  // itself against the wall clock.
  virtual StepResult step(const Action& action) = 0;
};

}  // namespace clap::robot
