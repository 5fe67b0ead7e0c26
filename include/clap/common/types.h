// The few value types every subsystem shares. No behaviour beyond accessors:
// a subsystem that needs more owns it.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "clap/pressure/regime.h"

namespace clap {

inline constexpr int kNumArmJoints = 6;
inline constexpr double kControlHz = 30.0;          // camera and control rate, Sec. III-A
inline constexpr double kControlPeriodS = 1.0 / kControlHz;

// Joint angles q in radians, joint1..joint6 of the Z1 (FACTS §2).
using JointVector = std::array<double, kNumArmJoints>;

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

// A rigid pose in some named frame: position in metres, rotation as a unit
// quaternion (w, x, y, z), MuJoCo's convention.
struct Pose {
  Vec3 position;
  std::array<double, 4> quat_wxyz{1, 0, 0, 0};
};

// The vacuum driver's two codes, eq. (7): 2 = suck, 1 = release (breaks vacuum).
enum class SuctionCode : std::uint8_t { kRelease = 1, kSuck = 2 };

// The paper's three airflow regimes (eq. 1) plus `kUnknown` for a reading that
// cannot be trusted. Values equal the wire values of clap_regime.
enum class ContactRegime : std::uint8_t {
  kSealed = CLAP_REGIME_SEALED,
  kLeaking = CLAP_REGIME_LEAKING,
  kOpen = CLAP_REGIME_OPEN,
  kUnknown = CLAP_REGIME_UNKNOWN,
};

std::string_view to_string(ContactRegime regime);
std::string_view to_string(SuctionCode code);

// h_t = 1[c_t = sealed] (Sec. III-A). kUnknown is never held.
constexpr bool is_held(ContactRegime regime) { return regime == ContactRegime::kSealed; }

// u_t = 1 - h_t (eq. 2, CLAP's semantics): 0 while something is held, the
// gripper convention of the pretrained model.
constexpr double u_from_regime(ContactRegime regime) { return is_held(regime) ? 0.0 : 1.0; }

// u_t under the baselines' command semantics (eq. 2): the issued command, in
// the same convention (suck reads 0, as if holding).
constexpr double u_from_command(SuctionCode code) { return code == SuctionCode::kSuck ? 0.0 : 1.0; }

}  // namespace clap
