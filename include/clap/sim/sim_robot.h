// The simulated Z1 with the suction end-effector: robot::Robot over MuJoCo 2.2.2.
//
// Model apart from state: each SimRobot compiles its own mjModel from scene_mjcf() (its
// own copy, because eq_active lives in mjModel in 2.2.2) and owns one mjData; both live
// in unique_ptrs with MuJoCo's delete functions. Not copyable, not thread-safe.
//
// Time: physics runs at SimConfig::timestep_s; step() advances exactly one control period
// (1/30 s). The vacuum line is sampled at pressure_hz (board time in microseconds since
// reset) through the module transfer and the eq. (1) decoder, exactly as the real board.
//
// Throws only at construction (bad spec/config, MJCF compile error, images requested but
// no renderer available). In the loop, step() reports through StepStatus.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "clap/common/rng.h"
#include "clap/robot/robot.h"
#include "clap/sim/scene_mjcf.h"
#include "clap/sim/scene_spec.h"
#include "clap/sim/sim_config.h"

struct mjModel_;
struct mjData_;

namespace clap::sim {

// One board sample of the simulated line (what the pressure board would send).
struct PressureSample {
  std::int64_t board_time_us = 0;  // sim time of the sample, microseconds since reset
  double voltage_v = 0.0;          // module signal, noise included
  ContactRegime regime = ContactRegime::kUnknown;  // eq. (1) of voltage_v
};

// What the cup is physically doing (ground truth, before the sensor).
enum class SealState : std::uint8_t { kOpen, kLeaking, kSealed };
const char* to_string(SealState state);

// A stable start: cup pointing straight down, lip 0.22 m above the table at
// x = 0.25 m, y = 0 (inside the reachable workspace, above any two-block stack).
JointVector home_joints();

class SimRobot final : public robot::Robot {
 public:
  SimRobot(const SceneSpec& spec, const SimConfig& config = {});
  ~SimRobot() override;

  // robot::Robot
  robot::RobotSchema schema() const override;
  robot::Observation observe() override;
  // Clips the targets into the joint limits (kClipped), runs one control period, and
  // returns what was applied. kFault if the physics diverged (state is then reset-only).
  robot::StepResult step(const robot::Action& action) override;

  // Blocks back to the spec's poses, arm at q (velocities zero), suction released, line at
  // ambient, pressure stream and board clock restarted, seal-failure stream reseeded.
  void reset(const JointVector& q = home_joints());
  // Advances physics `seconds` (rounded to whole physics steps) holding the last command.
  void settle(double seconds);

  // --- privileged state (judge, scripted expert, recorder, tests) ---------------------
  const SceneSpec& scene() const { return spec_; }
  const SimConfig& config() const { return config_; }
  double time_s() const;                 // sim time since reset
  JointVector q() const;                 // measured joint angles
  robot::Action last_applied() const { return last_applied_; }
  int block_count() const { return static_cast<int>(spec_.blocks.size()); }
  Pose block_pose(int index) const;      // world frame, centre of the cube
  std::vector<Pose> block_poses() const;
  // Teleports a block (velocity zeroed); for tests and scripted set-ups. Throws on a bad index.
  void set_block_pose(int index, const Pose& pose);
  Pose pad_pose() const;                 // centre of the pad's top face
  Pose tool_pose() const;                // the "tool" site (lip centre), MuJoCo's own pose
  // Observation::ground_truth's row now: cup tip xyz, pad x, y, yaw, per block x, y, z, yaw.
  std::vector<float> ground_truth() const;
  int held_block() const { return held_block_; }  // -1 when nothing is welded
  SealState seal_state() const { return seal_; }
  double line_vacuum() const { return vacuum_; }  // 0 ambient .. 1 pump limit
  double lip_coverage() const { return lip_fraction_; }  // lip fraction on the best face, 0..1
  // The cup's normal force on the best face's block, last physics step (N);
  // at or above CupConfig::press_force_n the press counts (sim_robot.cpp, step 2).
  double press_force() const { return press_force_; }
  // The held seal's load, T / F_cap + M / M_cap (> 1 for overload_time_s breaks it); 0 if none.
  double seal_load() const { return held_block_ >= 0 ? last_load_ : 0.0; }
  // The raw 300 Hz stream since reset; samples_since(i) returns samples [i, end).
  std::size_t pressure_sample_count() const { return samples_.size(); }
  const std::vector<PressureSample>& pressure_samples() const { return samples_; }
  std::vector<PressureSample> pressure_samples_since(std::size_t index) const;
  // The latest board sample at the current sim time (kUnknown/age 1e9 before the first).
  robot::ContactReading contact_reading() const;

  const mjModel_* model() const { return model_.get(); }
  const mjData_* data() const { return data_.get(); }

 private:
  struct ModelDeleter { void operator()(mjModel_* m) const; };
  struct DataDeleter { void operator()(mjData_* d) const; };
  struct RenderState;
  struct RenderDeleter { void operator()(RenderState* r) const; };

  void physics_step();
  void update_cup();
  void attach(int block);
  void detach();
  void sample_pressure();

  SceneSpec spec_;
  SimConfig config_;
  std::unique_ptr<mjModel_, ModelDeleter> model_;
  std::unique_ptr<mjData_, DataDeleter> data_;
  std::unique_ptr<RenderState, RenderDeleter> render_;

  // Model ids, resolved once.
  int tool_site_ = -1, cup_body_ = -1, cup_geom_ = -1, cup_contype_ = 0;
  std::vector<int> block_body_, block_geom_, block_qpos_, block_dof_, block_eq_, block_lip_eq_;
  std::array<int, kNumArmJoints> joint_qpos_{}, joint_dof_{};
  std::vector<double> lip_cos_, lip_sin_;  // lip sample directions, fixed

  // Cup and line state.
  robot::Action last_applied_;
  SealState seal_ = SealState::kOpen;
  bool leak_latched_ = false;   // a failed press; cleared by lifting clear of every face
  // The seeded outcome of the current contact (-1: not drawn yet, 0: seals, 1: fails). Drawn
  // once per contact, redrawn only after the lip is lifted clear: a cup resting on a face
  // must not roll the dice again each time its press force crosses the threshold.
  int press_draw_ = -1;
  double lip_fraction_ = 0.0;   // fraction of the lip on the best face, last physics step
  double press_force_ = 0.0;    // cup-on-face normal force, last physics step (N)
  double vacuum_ = 0.0;
  int held_block_ = -1;
  double overload_s_ = 0.0;
  double last_load_ = 0.0;
  bool fault_ = false;          // physics diverged: step() answers kFault until reset()
  Rng seal_rng_;
  Rng noise_rng_;
  std::vector<PressureSample> samples_;
  std::int64_t sample_index_ = 0;  // next board sample k, at k / pressure_hz
  std::int64_t steps_ = 0;     // physics steps since reset
};

}  // namespace clap::sim
