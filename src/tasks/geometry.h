// Small rigid-body helpers private to clap_tasks (quaternions wxyz, MuJoCo's
// convention; rotation matrices row-major).
#pragma once

#include <array>
#include <cmath>

#include "clap/common/types.h"

namespace clap::tasks::geom {

using Mat3 = std::array<double, 9>;
inline constexpr double kPi = 3.14159265358979323846;

inline Mat3 quat_to_mat(const std::array<double, 4>& q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
  return {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
          2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
          2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
}

inline std::array<double, 4> yaw_quat(double yaw) {
  return {std::cos(yaw / 2), 0.0, 0.0, std::sin(yaw / 2)};
}

inline Vec3 rotate(const Mat3& r, const Vec3& v) {
  return {r[0] * v.x + r[1] * v.y + r[2] * v.z, r[3] * v.x + r[4] * v.y + r[5] * v.z,
          r[6] * v.x + r[7] * v.y + r[8] * v.z};
}
inline Vec3 rotate_inv(const Mat3& r, const Vec3& v) {
  return {r[0] * v.x + r[3] * v.y + r[6] * v.z, r[1] * v.x + r[4] * v.y + r[7] * v.z,
          r[2] * v.x + r[5] * v.y + r[8] * v.z};
}
inline Vec3 add(const Vec3& a, const Vec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 sub(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 scale(const Vec3& a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
inline double dist(const Vec3& a, const Vec3& b) { return norm(sub(a, b)); }
// A horizontal move of `length` from `at` directly away from `from` (zero
// where they share x and y).
inline Vec3 horizontal_step_away(const Vec3& from, const Vec3& at, double length) {
  const double dx = at.x - from.x, dy = at.y - from.y, apart = std::hypot(dx, dy);
  if (apart <= 1e-9) return {0.0, 0.0, 0.0};
  return {length * dx / apart, length * dy / apart, 0.0};
}

// Wraps an angle to (-pi, pi].
inline double wrap_pi(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a <= 0) a += 2 * kPi;
  return a - kPi;
}

// Angle of the relative rotation between two unit quaternions, rad in [0, pi].
inline double rotation_angle_between(const std::array<double, 4>& a,
                                     const std::array<double, 4>& b) {
  double d = std::fabs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]);
  const double na = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3]);
  const double nb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + b[3] * b[3]);
  d = std::fmin(1.0, d / (na * nb));
  return 2.0 * std::acos(d);
}

}  // namespace clap::tasks::geom
