// Unitree Z1 forward and inverse kinematics with the suction end-effector.
// No MuJoCo here: the joint table below is the single source the MJCF scene
// (src/sim) is also built from, so the model and FK cannot disagree.
//
// Frames (all right-handed, metres, radians):
//   base    the arm's base frame = the world frame of the simulation (x forward, z up).
//   link06  the last link's frame (joint6 origin, axes of link06). Every FK check is
//           made in this frame (FACTS §2).
//   flange  link06 translated by ToolGeometry::flange_offset_m along link06 x; same axes.
//   tool    the cup's lip centre: flange translated by ToolGeometry::cup_length_m along
//           link06 x; same axes. The cup's approach axis is link06 +x.
//
// Orientation convention: rotation matrices are 3x3 row-major; roll-pitch-yaw are the
// Z1 SDK's posture angles, R = Rz(yaw) * Ry(pitch) * Rx(roll).
//
// Nothing here throws except the explicit validation functions named below.
#pragma once

#include <array>
#include <string>

#include "clap/common/types.h"

namespace clap::kinematics {

// One revolute joint of the Z1, FACTS §2 (from z1.urdf; all joint rpy are 0).
struct JointSpec {
  const char* name;                 // "joint1" .. "joint6"
  const char* child_link;           // "link01" .. "link06"
  std::array<double, 3> origin;     // joint origin in the parent link frame, m
  std::array<double, 3> axis;       // unit axis in the joint (= child) frame
  double lower;                     // rad
  double upper;                     // rad
  double effort;                    // N m
  double child_mass;                // kg, mass of the child link
};

inline constexpr std::array<JointSpec, kNumArmJoints> kZ1Joints{{
    {"joint1", "link01", {0, 0, 0.0585}, {0, 0, 1}, -2.6179939, 2.6179939, 30, 0.67332551},
    {"joint2", "link02", {0, 0, 0.045}, {0, 1, 0}, 0.0, 2.9670597, 60, 1.19132258},
    {"joint3", "link03", {-0.35, 0, 0}, {0, 1, 0}, -2.8797933, 0.0, 30, 0.83940874},
    {"joint4", "link04", {0.218, 0, 0.057}, {0, 1, 0}, -1.5184364, 1.5184364, 30, 0.56404563},
    {"joint5", "link05", {0.07, 0, 0}, {0, 0, 1}, -1.3439035, 1.3439035, 30, 0.38938492},
    {"joint6", "link06", {0.0492, 0, 0}, {1, 0, 0}, -2.7925268, 2.7925268, 30, 0.28875807},
}};
inline constexpr double kZ1BaseMassKg = 0.47247481;
inline constexpr double kZ1JointVelocityLimit = 3.1415;  // rad/s, every joint

JointVector joint_lower_limits();
JointVector joint_upper_limits();
// Component-wise clamp into [lower, upper]; `clipped` (optional) says whether anything moved.
JointVector clamp_to_limits(const JointVector& q, bool* clipped = nullptr);
bool within_limits(const JointVector& q, double tolerance = 1e-9);

// The suction end-effector's constant offsets along link06 x. A measured constant of the
// real tool (Sec. IV-A: FK "agrees ... once its constant tool offset is applied").
struct ToolGeometry {
  double flange_offset_m = 0.051;  // link06 origin -> flange face (the URDF's stator offset)
  double cup_length_m = 0.045;     // flange face -> lip centre (cup + bellows)
  double tool_offset_m() const { return flange_offset_m + cup_length_m; }
};

enum class Frame { kLink06, kFlange, kTool };
const char* to_string(Frame frame);
Frame frame_from_string(const std::string& name);  // throws std::invalid_argument

using Mat3 = std::array<std::array<double, 3>, 3>;  // row-major: m[row][col]

// A rigid transform of a frame in the base frame: p_base = rotation * p_frame + position.
struct Transform {
  Mat3 rotation{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  Vec3 position;
  Vec3 axis_x() const { return {rotation[0][0], rotation[1][0], rotation[2][0]}; }
  Vec3 axis_y() const { return {rotation[0][1], rotation[1][1], rotation[2][1]}; }
  Vec3 axis_z() const { return {rotation[0][2], rotation[1][2], rotation[2][2]}; }
};

// R = Rz(yaw) Ry(pitch) Rx(roll), and back (pitch in [-pi/2, pi/2]; at |pitch| = pi/2
// roll is reported as 0 and the whole rotation about z as yaw).
Mat3 rotation_from_rpy(double roll, double pitch, double yaw);
std::array<double, 3> rpy_from_rotation(const Mat3& r);
Pose to_pose(const Transform& t);       // quaternion w, x, y, z (MuJoCo's convention)
Transform from_pose(const Pose& p);
// Yaw of a pose's rotation about world z (of its x axis projected on the table).
double yaw_of(const Pose& pose);

// Forward kinematics of `frame` at joint angles q (rad). Joint limits are not checked.
Transform forward_kinematics(const JointVector& q, Frame frame = Frame::kTool,
                             const ToolGeometry& tool = {});

// A top-down tool pose: the cup axis (tool x) points straight down (-z of the base),
// and tool z points along yaw in the horizontal plane: rpy = (0, pi/2, yaw).
// Position is the lip centre in metres.
Transform top_down_pose(double x, double y, double z, double yaw);

struct IkOptions {
  Frame frame = Frame::kTool;
  ToolGeometry tool;
  int max_iterations = 200;        // per start
  int restarts = 8;                // seeded random restarts after the given seed
  std::uint64_t seed = 0;          // restarts are drawn from this seed (reproducible)
  double damping = 0.02;           // damped least squares lambda
  double position_tolerance_m = 1e-5;
  double rotation_tolerance_rad = 1e-4;
  double orientation_weight_m = 0.1;  // metres of position error that one radian counts as
};

struct IkResult {
  bool success = false;          // both tolerances met and q within the joint limits
  JointVector q{};               // best solution found (within limits even on failure)
  double position_error_m = 0;   // residual of the best solution
  double rotation_error_rad = 0;
  int iterations = 0;            // total over all starts
};

// Damped least-squares IK for a full 6-D target of `options.frame`, joint limits respected
// (iterates are projected into the limits). Starts from `seed_q`, then from seeded random
// joint vectors; returns the best (closest to seed_q among successes). Never throws.
IkResult inverse_kinematics(const Transform& target, const JointVector& seed_q,
                            const IkOptions& options = {});

// The 6x6 geometric Jacobian of `frame` (rows: linear x,y,z then angular x,y,z, base frame).
std::array<std::array<double, kNumArmJoints>, 6> jacobian(const JointVector& q, Frame frame,
                                                          const ToolGeometry& tool = {});

}  // namespace clap::kinematics
