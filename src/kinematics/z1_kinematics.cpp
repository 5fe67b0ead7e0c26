// Z1 kinematics: a chain of pure translations (the joint origins, all rpy 0) and
// rotations about the joint axes, FACTS §2. IK is damped least squares on the 6-D
// pose error with joint-limit projection and seeded restarts.
#include "clap/kinematics/z1_kinematics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "clap/common/rng.h"

namespace clap::kinematics {
namespace {

using V3 = std::array<double, 3>;

Mat3 identity() { return {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}; }

Mat3 mul(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
  return c;
}

V3 mul(const Mat3& a, const V3& v) {
  return {a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
          a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
          a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2]};
}

Mat3 transpose(const Mat3& a) {
  Mat3 t{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t[i][j] = a[j][i];
  return t;
}

V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Rotation by angle about a unit axis (Rodrigues).
Mat3 axis_angle(const V3& k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle), v = 1 - c;
  return {{{k[0] * k[0] * v + c, k[0] * k[1] * v - k[2] * s, k[0] * k[2] * v + k[1] * s},
           {k[1] * k[0] * v + k[2] * s, k[1] * k[1] * v + c, k[1] * k[2] * v - k[0] * s},
           {k[2] * k[0] * v - k[1] * s, k[2] * k[1] * v + k[0] * s, k[2] * k[2] * v + c}}};
}

// Rotation vector (axis * angle) of R, robust near 0 and pi.
V3 rotation_vector(const Mat3& r) {
  const double tr = r[0][0] + r[1][1] + r[2][2];
  const double cos_a = std::clamp((tr - 1) / 2, -1.0, 1.0);
  const double angle = std::acos(cos_a);
  const V3 w{r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]};
  if (angle < 1e-9) return {w[0] / 2, w[1] / 2, w[2] / 2};
  if (M_PI - angle > 1e-4) {
    const double f = angle / (2 * std::sin(angle));
    return {w[0] * f, w[1] * f, w[2] * f};
  }
  // Near pi: axis from the diagonal of (R + I) / 2 = k k^T.
  V3 k{std::sqrt(std::max(0.0, (r[0][0] + 1) / 2)), std::sqrt(std::max(0.0, (r[1][1] + 1) / 2)),
       std::sqrt(std::max(0.0, (r[2][2] + 1) / 2))};
  if (k[0] >= k[1] && k[0] >= k[2]) {
    k[1] = std::copysign(k[1], r[0][1] + r[1][0]);
    k[2] = std::copysign(k[2], r[0][2] + r[2][0]);
  } else if (k[1] >= k[2]) {
    k[0] = std::copysign(k[0], r[0][1] + r[1][0]);
    k[2] = std::copysign(k[2], r[1][2] + r[2][1]);
  } else {
    k[0] = std::copysign(k[0], r[0][2] + r[2][0]);
    k[1] = std::copysign(k[1], r[1][2] + r[2][1]);
  }
  return {k[0] * angle, k[1] * angle, k[2] * angle};
}

double norm(const V3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

double frame_offset(Frame frame, const ToolGeometry& tool) {
  switch (frame) {
    case Frame::kLink06: return 0.0;
    case Frame::kFlange: return tool.flange_offset_m;
    case Frame::kTool: return tool.tool_offset_m();
  }
  return 0.0;
}

// Joint frames in the base: rotation of each child link, origin of each joint.
struct Chain {
  std::array<Mat3, kNumArmJoints> rot;     // child link rotation (after the joint)
  std::array<V3, kNumArmJoints> origin;    // joint origin, base frame
};

Chain chain(const JointVector& q) {
  Chain c{};
  Mat3 r = identity();
  V3 p{0, 0, 0};
  for (int i = 0; i < kNumArmJoints; ++i) {
    const JointSpec& j = kZ1Joints[i];
    const V3 o = mul(r, j.origin);
    p = {p[0] + o[0], p[1] + o[1], p[2] + o[2]};
    r = mul(r, axis_angle(j.axis, q[i]));
    c.rot[i] = r;
    c.origin[i] = p;
  }
  return c;
}

Transform frame_transform(const Chain& c, Frame frame, const ToolGeometry& tool) {
  Transform t;
  t.rotation = c.rot[kNumArmJoints - 1];
  const double off = frame_offset(frame, tool);
  const V3& p = c.origin[kNumArmJoints - 1];
  t.position = {p[0] + t.rotation[0][0] * off, p[1] + t.rotation[1][0] * off,
                p[2] + t.rotation[2][0] * off};
  return t;
}

using Jac = std::array<std::array<double, kNumArmJoints>, 6>;

Jac chain_jacobian(const Chain& c, const V3& tip) {
  Jac jac{};
  for (int i = 0; i < kNumArmJoints; ++i) {
    const V3 w = mul(c.rot[i], kZ1Joints[i].axis);  // joint axis in base (child frame = joint frame)
    const V3 d{tip[0] - c.origin[i][0], tip[1] - c.origin[i][1], tip[2] - c.origin[i][2]};
    const V3 v = cross(w, d);
    for (int k = 0; k < 3; ++k) {
      jac[k][i] = v[k];
      jac[3 + k][i] = w[k];
    }
  }
  return jac;
}

// Solves (A) x = b for a symmetric positive definite 6x6 A (Cholesky). Returns false if
// A is not positive definite (cannot happen with damping > 0).
bool solve_spd(std::array<std::array<double, 6>, 6> a, std::array<double, 6>& b) {
  for (int j = 0; j < 6; ++j) {
    double s = a[j][j];
    for (int k = 0; k < j; ++k) s -= a[j][k] * a[j][k];
    if (s <= 0) return false;
    a[j][j] = std::sqrt(s);
    for (int i = j + 1; i < 6; ++i) {
      double t = a[i][j];
      for (int k = 0; k < j; ++k) t -= a[i][k] * a[j][k];
      a[i][j] = t / a[j][j];
    }
  }
  for (int i = 0; i < 6; ++i) {
    double t = b[i];
    for (int k = 0; k < i; ++k) t -= a[i][k] * b[k];
    b[i] = t / a[i][i];
  }
  for (int i = 5; i >= 0; --i) {
    double t = b[i];
    for (int k = i + 1; k < 6; ++k) t -= a[k][i] * b[k];
    b[i] = t / a[i][i];
  }
  return true;
}

struct PoseError {
  std::array<double, 6> e;  // position (m), rotation vector (rad), base frame
  double pos = 0, rot = 0;
};

PoseError pose_error(const Transform& target, const Transform& current) {
  PoseError pe{};
  const V3 dp{target.position.x - current.position.x, target.position.y - current.position.y,
              target.position.z - current.position.z};
  const V3 dr = rotation_vector(mul(target.rotation, transpose(current.rotation)));
  for (int k = 0; k < 3; ++k) {
    pe.e[k] = dp[k];
    pe.e[3 + k] = dr[k];
  }
  pe.pos = norm(dp);
  pe.rot = norm(dr);
  return pe;
}

// One damped least-squares descent from q0. Returns the best iterate.
IkResult descend(const Transform& target, JointVector q, const IkOptions& o) {
  IkResult best;
  best.q = clamp_to_limits(q);
  double best_cost = std::numeric_limits<double>::infinity();
  q = best.q;
  const double w = o.orientation_weight_m;
  for (int it = 0; it < o.max_iterations; ++it) {
    const Chain c = chain(q);
    const Transform cur = frame_transform(c, o.frame, o.tool);
    const PoseError pe = pose_error(target, cur);
    const double cost = pe.pos + w * pe.rot;
    best.iterations = it + 1;
    if (cost < best_cost) {
      best_cost = cost;
      best.q = q;
      best.position_error_m = pe.pos;
      best.rotation_error_rad = pe.rot;
    }
    if (pe.pos < o.position_tolerance_m && pe.rot < o.rotation_tolerance_rad) break;
    // Weighted DLS: rows of rotation scaled by w so metres and radians trade evenly.
    Jac jac = chain_jacobian(c, {cur.position.x, cur.position.y, cur.position.z});
    std::array<double, 6> e = pe.e;
    for (int k = 3; k < 6; ++k) {
      e[k] *= w;
      for (int i = 0; i < kNumArmJoints; ++i) jac[k][i] *= w;
    }
    // dq = J^T (J J^T + lambda^2 I)^-1 e
    std::array<std::array<double, 6>, 6> a{};
    for (int r = 0; r < 6; ++r)
      for (int s = 0; s < 6; ++s) {
        double sum = 0;
        for (int i = 0; i < kNumArmJoints; ++i) sum += jac[r][i] * jac[s][i];
        a[r][s] = sum + (r == s ? o.damping * o.damping : 0.0);
      }
    if (!solve_spd(a, e)) break;
    double step_norm = 0;
    JointVector dq{};
    for (int i = 0; i < kNumArmJoints; ++i) {
      for (int r = 0; r < 6; ++r) dq[i] += jac[r][i] * e[r];
      step_norm = std::max(step_norm, std::abs(dq[i]));
    }
    const double scale = step_norm > 0.5 ? 0.5 / step_norm : 1.0;  // trust region
    for (int i = 0; i < kNumArmJoints; ++i) q[i] += scale * dq[i];
    q = clamp_to_limits(q);
  }
  best.success = best.position_error_m < o.position_tolerance_m &&
                 best.rotation_error_rad < o.rotation_tolerance_rad;
  return best;
}

}  // namespace

JointVector joint_lower_limits() {
  JointVector v{};
  for (int i = 0; i < kNumArmJoints; ++i) v[i] = kZ1Joints[i].lower;
  return v;
}

JointVector joint_upper_limits() {
  JointVector v{};
  for (int i = 0; i < kNumArmJoints; ++i) v[i] = kZ1Joints[i].upper;
  return v;
}

JointVector clamp_to_limits(const JointVector& q, bool* clipped) {
  JointVector out = q;
  bool any = false;
  for (int i = 0; i < kNumArmJoints; ++i) {
    const double c = std::clamp(q[i], kZ1Joints[i].lower, kZ1Joints[i].upper);
    if (c != q[i] || std::isnan(q[i])) any = true;
    out[i] = std::isnan(q[i]) ? 0.5 * (kZ1Joints[i].lower + kZ1Joints[i].upper) : c;
  }
  if (clipped) *clipped = any;
  return out;
}

bool within_limits(const JointVector& q, double tolerance) {
  for (int i = 0; i < kNumArmJoints; ++i)
    if (!(q[i] >= kZ1Joints[i].lower - tolerance && q[i] <= kZ1Joints[i].upper + tolerance))
      return false;
  return true;
}

const char* to_string(Frame frame) {
  switch (frame) {
    case Frame::kLink06: return "link06";
    case Frame::kFlange: return "flange";
    case Frame::kTool: return "tool";
  }
  return "tool";
}

Frame frame_from_string(const std::string& name) {
  if (name == "link06") return Frame::kLink06;
  if (name == "flange") return Frame::kFlange;
  if (name == "tool") return Frame::kTool;
  throw std::invalid_argument("unknown frame '" + name + "' (expected link06, flange or tool)");
}

Mat3 rotation_from_rpy(double roll, double pitch, double yaw) {
  return mul(axis_angle({0, 0, 1}, yaw), mul(axis_angle({0, 1, 0}, pitch), axis_angle({1, 0, 0}, roll)));
}

std::array<double, 3> rpy_from_rotation(const Mat3& r) {
  const double sp = std::clamp(-r[2][0], -1.0, 1.0);
  const double pitch = std::asin(sp);
  if (std::abs(sp) > 1 - 1e-9) {
    // Gimbal lock (within 4.5e-5 rad of it, where roll and yaw become ill-conditioned and
    // would split arbitrarily): R = Rz(yaw) Ry(+-pi/2) Rx(roll) depends on yaw -+ roll only,
    // so report it all as yaw. A top-down cup pose reads (0, pi/2, yaw).
    const double yaw = std::atan2(-r[0][1], r[1][1]);
    return {0.0, pitch, yaw};
  }
  return {std::atan2(r[2][1], r[2][2]), pitch, std::atan2(r[1][0], r[0][0])};
}

Pose to_pose(const Transform& t) {
  const Mat3& m = t.rotation;
  Pose p;
  p.position = t.position;
  const double tr = m[0][0] + m[1][1] + m[2][2];
  double w, x, y, z;
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    w = 0.25 * s;
    x = (m[2][1] - m[1][2]) / s;
    y = (m[0][2] - m[2][0]) / s;
    z = (m[1][0] - m[0][1]) / s;
  } else if (m[0][0] > m[1][1] && m[0][0] > m[2][2]) {
    const double s = std::sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2;
    w = (m[2][1] - m[1][2]) / s;
    x = 0.25 * s;
    y = (m[0][1] + m[1][0]) / s;
    z = (m[0][2] + m[2][0]) / s;
  } else if (m[1][1] > m[2][2]) {
    const double s = std::sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2;
    w = (m[0][2] - m[2][0]) / s;
    x = (m[0][1] + m[1][0]) / s;
    y = 0.25 * s;
    z = (m[1][2] + m[2][1]) / s;
  } else {
    const double s = std::sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2;
    w = (m[1][0] - m[0][1]) / s;
    x = (m[0][2] + m[2][0]) / s;
    y = (m[1][2] + m[2][1]) / s;
    z = 0.25 * s;
  }
  if (w < 0) { w = -w; x = -x; y = -y; z = -z; }
  p.quat_wxyz = {w, x, y, z};
  return p;
}

Transform from_pose(const Pose& p) {
  const auto [w, x, y, z] = p.quat_wxyz;
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  const double a = w / n, b = x / n, c = y / n, d = z / n;
  Transform t;
  t.position = p.position;
  t.rotation = {{{1 - 2 * (c * c + d * d), 2 * (b * c - a * d), 2 * (b * d + a * c)},
                 {2 * (b * c + a * d), 1 - 2 * (b * b + d * d), 2 * (c * d - a * b)},
                 {2 * (b * d - a * c), 2 * (c * d + a * b), 1 - 2 * (b * b + c * c)}}};
  return t;
}

double yaw_of(const Pose& pose) {
  const Mat3 r = from_pose(pose).rotation;
  // For a tilted cube the body axis closest to horizontal is the better
  // heading; x projected on the table is exact for the upright case.
  return std::atan2(r[1][0], r[0][0]);
}

Transform forward_kinematics(const JointVector& q, Frame frame, const ToolGeometry& tool) {
  return frame_transform(chain(q), frame, tool);
}

Transform top_down_pose(double x, double y, double z, double yaw) {
  Transform t;
  t.rotation = rotation_from_rpy(0.0, M_PI / 2, yaw);
  t.position = {x, y, z};
  return t;
}

std::array<std::array<double, kNumArmJoints>, 6> jacobian(const JointVector& q, Frame frame,
                                                          const ToolGeometry& tool) {
  const Chain c = chain(q);
  const Transform t = frame_transform(c, frame, tool);
  return chain_jacobian(c, {t.position.x, t.position.y, t.position.z});
}

IkResult inverse_kinematics(const Transform& target, const JointVector& seed_q,
                            const IkOptions& options) {
  IkResult best = descend(target, seed_q, options);
  int total = best.iterations;
  auto distance = [&](const JointVector& q) {
    double s = 0;
    for (int i = 0; i < kNumArmJoints; ++i) s += (q[i] - seed_q[i]) * (q[i] - seed_q[i]);
    return s;
  };
  Rng rng = make_rng(options.seed, "ik-restarts");
  const JointVector lo = joint_lower_limits(), hi = joint_upper_limits();
  for (int r = 0; r < options.restarts; ++r) {
    if (best.success) break;  // the seeded start is preferred: closest to the caller's posture
    JointVector q0{};
    for (int i = 0; i < kNumArmJoints; ++i)
      q0[i] = std::uniform_real_distribution<double>(lo[i], hi[i])(rng);
    IkResult cand = descend(target, q0, options);
    total += cand.iterations;
    const double cand_cost = cand.position_error_m + options.orientation_weight_m * cand.rotation_error_rad;
    const double best_cost = best.position_error_m + options.orientation_weight_m * best.rotation_error_rad;
    if ((cand.success && !best.success) ||
        (cand.success == best.success && (cand.success ? distance(cand.q) < distance(best.q)
                                                       : cand_cost < best_cost)))
      best = cand;
  }
  best.iterations = total;
  return best;
}

}  // namespace clap::kinematics
