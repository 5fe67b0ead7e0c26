// z1 wire codec: the packed structs are the wire image, so encoding is a copy;
// decoding checks the length (and a command's 0xFE 0xFF header) before trusting bytes.
#include "clap/robot/z1_protocol.h"

#include <cstring>

namespace clap::robot::z1 {

std::string_view to_string(ArmFsmState s) {
  switch (s) {
    case ArmFsmState::kInvalid: return "INVALID";
    case ArmFsmState::kPassive: return "PASSIVE";
    case ArmFsmState::kJointCtrl: return "JOINTCTRL";
    case ArmFsmState::kCartesian: return "CARTESIAN";
    case ArmFsmState::kMoveJ: return "MOVEJ";
    case ArmFsmState::kMoveL: return "MOVEL";
    case ArmFsmState::kMoveC: return "MOVEC";
    case ArmFsmState::kTrajectory: return "TRAJECTORY";
    case ArmFsmState::kToState: return "TOSTATE";
    case ArmFsmState::kSaveState: return "SAVESTATE";
    case ArmFsmState::kTeach: return "TEACH";
    case ArmFsmState::kTeachRepeat: return "TEACHREPEAT";
    case ArmFsmState::kCalibration: return "CALIBRATION";
    case ArmFsmState::kSetTraj: return "SETTRAJ";
    case ArmFsmState::kBackToStart: return "BACKTOSTART";
    case ArmFsmState::kNext: return "NEXT";
    case ArmFsmState::kLowCmd: return "LOWCMD";
  }
  return "?";
}

SendCmd make_command(ArmFsmState state, bool track) {
  SendCmd c;
  std::memset(&c, 0, sizeof c);
  c.head[0] = kHead0;
  c.head[1] = kHead1;
  c.state = state;
  c.track = track ? 1 : 0;
  return c;
}

RecvState make_state(ArmFsmState state) {
  RecvState s;
  std::memset(&s, 0, sizeof s);
  s.head[0] = kHead0;
  s.head[1] = kHead1;
  s.state = state;
  return s;
}

namespace {
template <class T>
std::vector<std::uint8_t> bytes_of(const T& v) {
  std::vector<std::uint8_t> out(sizeof(T));
  std::memcpy(out.data(), &v, sizeof(T));
  return out;
}
template <class T>
std::optional<T> from_bytes(std::span<const std::uint8_t> b, bool check_head) {
  if (b.size() != sizeof(T)) return std::nullopt;
  if (check_head && (b[0] != kHead0 || b[1] != kHead1)) return std::nullopt;
  T v;
  std::memcpy(&v, b.data(), sizeof(T));
  return v;
}
}  // namespace

std::vector<std::uint8_t> encode(const SendCmd& cmd) { return bytes_of(cmd); }
std::vector<std::uint8_t> encode(const RecvState& st) { return bytes_of(st); }
std::optional<SendCmd> decode_command(std::span<const std::uint8_t> bytes) { return from_bytes<SendCmd>(bytes, true); }
// The SDK sets 0xFE 0xFF on commands; what z1_ctrl puts in a state's head is
// not documented, so states are recognised by their exact length alone.
std::optional<RecvState> decode_state(std::span<const std::uint8_t> bytes) { return from_bytes<RecvState>(bytes, false); }

}  // namespace clap::robot::z1
