// Test helpers: tiny scenes and a scripted top-down mover built on the real IK and the
// real SimRobot (no mocks). Header-only, tests only.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/sim_robot.h"

namespace clap::sim::testing {

// A P1 scene (one block, pad off to the side) unless more blocks are given.
inline SceneSpec one_block_scene(double x = 0.35, double y = 0.0, double yaw = 0.0) {
  SceneSpec s;
  s.task = Task::kP1;
  s.pad.position = {0.25, 0.28};
  s.blocks.push_back({"block0", {x, y, kBlockEdgeM / 2}, yaw, {0.8f, 0.2f, 0.2f}});
  s.instruction = "put the block on the pad";
  return s;
}

inline SimConfig quiet_config(double seal_failure = 0.0) {
  SimConfig c;
  c.image_width = c.image_height = 0;
  c.cup.seal_failure_probability = seal_failure;
  return c;
}

inline double dist(const Vec3& a, const Vec3& b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

// Drives the lip to a top-down pose in `steps` control periods (joint space, a cosine
// velocity profile: smooth start and stop, as a scripted operator moves), then holds `hold`
// more. Calls `each` after every step if given.
template <class Each>
void move_lip(SimRobot& robot, double x, double y, double z, double yaw, SuctionCode suction, int steps,
              int hold, Each&& each) {
  const JointVector from = robot.last_applied().q_target;
  const auto ik = kinematics::inverse_kinematics(kinematics::top_down_pose(x, y, z, yaw), from);
  ASSERT_TRUE(ik.success) << "IK failed for " << x << "," << y << "," << z << " residual " << ik.position_error_m;
  for (int k = 1; k <= steps + hold; ++k) {
    const double a = k >= steps ? 1.0 : 0.5 - 0.5 * std::cos(M_PI * k / steps);
    robot::Action act;
    for (int i = 0; i < kNumArmJoints; ++i) act.q_target[i] = from[i] + a * (ik.q[i] - from[i]);
    act.suction = suction;
    robot.step(act);
    each();
  }
}

inline void move_lip(SimRobot& robot, double x, double y, double z, double yaw, SuctionCode suction,
                     int steps, int hold = 0) {
  move_lip(robot, x, y, z, yaw, suction, steps, hold, [] {});
}

}  // namespace clap::sim::testing
