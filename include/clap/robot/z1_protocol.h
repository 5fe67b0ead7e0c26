// The UDP wire format between Unitree's z1_sdk and the `z1_ctrl` process.
//
// Layout read from unitreerobotics/z1_sdk,
// include/unitree_arm_sdk/message/arm_common.h (`#pragma pack(1)`), and the
// header bytes 0xFE 0xFF from the SDK's CtrlComponents constructor. These are
// our own declarations of that layout; the static_asserts pin every size so a
// drift from the SDK's SENDCMD_LENGTH / RECVSTATE_LENGTH fails the build.
//
// Version: this is the layout of the SDK's include/unitree_arm_sdk/message/
// arm_common.h (read at commit 2a627eac), i.e. SDK/z1_ctrl releases whose
// SendCmd carries a `track` flag and whose JointState carries motor states.
// Older releases (include/unitree_arm_sdk/common/arm_common.h) used another
// protocol: an ArmFSMValue field instead of `track`, 16-byte joint states and
// DANCE/GRIPPER states that put LOWCMD at 28. That protocol is NOT spoken
// here: run a z1_ctrl of the matching release.
//
// Direction and ports (FACTS §2): the SDK sends SendCmd to z1_ctrl on 8071 and
// listens for RecvState on 8072 (second arm: 8073 / 8074). Little-endian host
// byte order on the wire (both ends are x86/ARM little-endian Linux).
//
// Units: joint angles rad, velocities rad/s, torques N m, posture metres and
// rad (roll, pitch, yaw, x, y, z of the end frame in the base frame).
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

namespace clap::robot::z1 {

static_assert(std::endian::native == std::endian::little,
              "the z1 wire format is the host layout of a little-endian machine");

inline constexpr std::uint16_t kCtrlPort = 8071;  // z1_ctrl listens here (SDK -> ctrl)
inline constexpr std::uint16_t kSdkPort = 8072;   // the SDK listens here (ctrl -> SDK)
inline constexpr std::uint16_t kCtrlPortArm2 = 8073;
inline constexpr std::uint16_t kSdkPortArm2 = 8074;
inline constexpr double kSdkDtS = 0.002;          // SDK loop, 500 Hz
inline constexpr double kCtrlDtS = 0.004;         // controller loop, 250 Hz
inline constexpr std::uint8_t kHead0 = 0xFE;
inline constexpr std::uint8_t kHead1 = 0xFF;
inline constexpr int kWireJoints = 7;             // joint1..joint6 + gripper (unused here)

// ArmFSMState, an `enum class` with int (4-byte) storage, values in declaration order.
enum class ArmFsmState : std::int32_t {
  kInvalid = 0,
  kPassive = 1,
  kJointCtrl = 2,
  kCartesian = 3,
  kMoveJ = 4,
  kMoveL = 5,
  kMoveC = 6,
  kTrajectory = 7,
  kToState = 8,
  kSaveState = 9,
  kTeach = 10,
  kTeachRepeat = 11,
  kCalibration = 12,
  kSetTraj = 13,
  kBackToStart = 14,
  kNext = 15,
  kLowCmd = 16,
};
std::string_view to_string(ArmFsmState s);

#pragma pack(push, 1)
struct JointCmd {
  float T;    // feed-forward torque, N m
  float W;    // velocity target, rad/s
  float Pos;  // position target, rad
  float K_P;  // position gain
  float K_W;  // velocity (damping) gain
};

struct MotorState {
  std::int8_t temperature;  // deg C
  std::uint8_t error;       // bit flags (phase current, leakage, overheat, jumped)
  std::uint8_t connected;   // bits 6..7: 0 ok, 1 disconnected, 2 CRC error; bits 0..5 reserved
};

struct JointState {
  float T;
  float W;
  float Acc;
  float Pos;
  MotorState state[2];
};

struct Posture {
  double roll, pitch, yaw;  // rad
  double x, y, z;           // m
};

struct TrajCmd {
  std::int32_t traj_type;  // TrajType enum (MoveJ, MoveL, MoveC, Stop)
  Posture posture[2];
  double gripper_pos;
  double max_speed;
  double stop_time;
  std::int32_t traj_order;
};

union ValueUnion {
  char name[10];
  JointCmd joint_cmd[kWireJoints];
  TrajCmd traj_cmd;
};

struct SendCmd {
  std::uint8_t head[2];
  ArmFsmState state;
  std::uint8_t track;  // C++ bool in the SDK: 1 = track jointCmd (JOINTCTRL) / posture[0]
  ValueUnion value;
};

struct RecvState {
  std::uint8_t head[2];
  ArmFsmState state;
  JointState joint_state[kWireJoints];
  Posture cartesian_state;
};
#pragma pack(pop)

static_assert(sizeof(ArmFsmState) == 4);
static_assert(sizeof(JointCmd) == 20);
static_assert(sizeof(MotorState) == 3);
static_assert(sizeof(JointState) == 22);
static_assert(sizeof(Posture) == 48);
static_assert(sizeof(TrajCmd) == 128);
static_assert(sizeof(ValueUnion) == 140);
static_assert(sizeof(SendCmd) == 147);
static_assert(sizeof(RecvState) == 208);
inline constexpr std::size_t kSendCmdLength = sizeof(SendCmd);
inline constexpr std::size_t kRecvStateLength = sizeof(RecvState);

// A zeroed command with the header set.
SendCmd make_command(ArmFsmState state, bool track);
RecvState make_state(ArmFsmState state);

std::vector<std::uint8_t> encode(const SendCmd& cmd);
std::vector<std::uint8_t> encode(const RecvState& st);
// nullopt when the datagram has the wrong length, or for a command the wrong
// 0xFE 0xFF header; a state's head is not checked (z1_ctrl's is undocumented).
// Never throws.
std::optional<SendCmd> decode_command(std::span<const std::uint8_t> bytes);
std::optional<RecvState> decode_state(std::span<const std::uint8_t> bytes);

}  // namespace clap::robot::z1
