// Kinematics against hand-checked facts (FACTS §2) and against itself (IK round trips,
// the Jacobian against finite differences). FK against MuJoCo lives in src/sim/tests.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "clap/common/rng.h"
#include "clap/kinematics/z1_kinematics.h"

namespace clap::kinematics {
namespace {

JointVector random_q(Rng& rng, double margin = 0.0) {
  JointVector q{};
  for (int i = 0; i < kNumArmJoints; ++i)
    q[i] = std::uniform_real_distribution<double>(kZ1Joints[i].lower + margin,
                                                  kZ1Joints[i].upper - margin)(rng);
  return q;
}

double rot_distance(const Mat3& a, const Mat3& b) {
  double s = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) s += (a[i][j] - b[i][j]) * (a[i][j] - b[i][j]);
  return std::sqrt(s);
}

TEST(Kinematics, ZeroPostureMatchesTheUrdf) {
  // FACTS §2: at q = 0 link06 is at (-0.0128, 0, 0.1605), axes aligned with the base.
  const Transform t = forward_kinematics(JointVector{}, Frame::kLink06);
  EXPECT_NEAR(t.position.x, -0.0128, 1e-12);
  EXPECT_NEAR(t.position.y, 0.0, 1e-12);
  EXPECT_NEAR(t.position.z, 0.1605, 1e-12);
  EXPECT_LT(rot_distance(t.rotation, Mat3{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}), 1e-12);
  ToolGeometry tool;
  const Transform tip = forward_kinematics(JointVector{}, Frame::kTool, tool);
  EXPECT_NEAR(tip.position.x, -0.0128 + tool.tool_offset_m(), 1e-12);
}

TEST(Kinematics, Joint1TurnsTheArmAboutZ) {
  JointVector q{};
  q[0] = M_PI / 2;
  const Transform t = forward_kinematics(q, Frame::kLink06);
  EXPECT_NEAR(t.position.x, 0.0, 1e-12);
  EXPECT_NEAR(t.position.y, -0.0128, 1e-12);
}

TEST(Kinematics, RpyRoundTripsAndMatchesTheSdkOrder) {
  Rng rng = make_rng(1, "rpy");
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (int k = 0; k < 100; ++k) {
    const double r = 2 * u(rng), p = u(rng), y = 2 * u(rng);
    const auto rpy = rpy_from_rotation(rotation_from_rpy(r, p, y));
    EXPECT_NEAR(rpy[0], r, 1e-9);
    EXPECT_NEAR(rpy[1], p, 1e-9);
    EXPECT_NEAR(rpy[2], y, 1e-9);
  }
  // Pure yaw turns x toward y (R = Rz Ry Rx).
  const Mat3 m = rotation_from_rpy(0, 0, M_PI / 2);
  EXPECT_NEAR(m[1][0], 1.0, 1e-12);
}

TEST(Kinematics, TopDownPosePointsTheCupDown) {
  const Transform t = top_down_pose(0.4, 0.1, 0.2, 0.3);
  const auto rpy = rpy_from_rotation(t.rotation);  // gimbal lock: all of it is yaw
  EXPECT_NEAR(rpy[0], 0.0, 1e-12);
  EXPECT_NEAR(rpy[1], M_PI / 2, 1e-6);
  EXPECT_NEAR(rpy[2], 0.3, 1e-9);
  const Vec3 ax = t.axis_x(), az = t.axis_z();
  EXPECT_NEAR(ax.z, -1.0, 1e-12);
  EXPECT_NEAR(az.x, std::cos(0.3), 1e-12);
  EXPECT_NEAR(az.y, std::sin(0.3), 1e-12);
}

TEST(Kinematics, PoseQuaternionRoundTrip) {
  Rng rng = make_rng(2, "quat");
  for (int k = 0; k < 50; ++k) {
    const Transform t = forward_kinematics(random_q(rng), Frame::kTool);
    const Transform back = from_pose(to_pose(t));
    EXPECT_LT(rot_distance(t.rotation, back.rotation), 1e-12);
  }
}

TEST(Kinematics, JacobianMatchesFiniteDifferences) {
  Rng rng = make_rng(3, "jac");
  const double h = 1e-6;
  for (int k = 0; k < 20; ++k) {
    const JointVector q = random_q(rng, 0.01);
    const auto jac = jacobian(q, Frame::kTool);
    const Transform t0 = forward_kinematics(q, Frame::kTool);
    for (int i = 0; i < kNumArmJoints; ++i) {
      JointVector qh = q;
      qh[i] += h;
      const Transform t1 = forward_kinematics(qh, Frame::kTool);
      EXPECT_NEAR((t1.position.x - t0.position.x) / h, jac[0][i], 1e-5);
      EXPECT_NEAR((t1.position.y - t0.position.y) / h, jac[1][i], 1e-5);
      EXPECT_NEAR((t1.position.z - t0.position.z) / h, jac[2][i], 1e-5);
    }
  }
}

TEST(Kinematics, IkRoundTripsReachablePoses) {
  // Targets made by FK of random in-limit postures are reachable by construction.
  Rng rng = make_rng(4, "ik");
  int solved = 0;
  for (int k = 0; k < 40; ++k) {
    const JointVector q = random_q(rng, 0.05);
    const Transform target = forward_kinematics(q, Frame::kTool);
    IkOptions opt;
    opt.seed = static_cast<std::uint64_t>(k);
    const IkResult r = inverse_kinematics(target, JointVector{0, 1.0, -1.0, 0, 0, 0}, opt);
    if (!r.success) continue;
    ++solved;
    EXPECT_TRUE(within_limits(r.q));
    const Transform got = forward_kinematics(r.q, Frame::kTool);
    EXPECT_NEAR(got.position.x, target.position.x, 2e-5);
    EXPECT_NEAR(got.position.y, target.position.y, 2e-5);
    EXPECT_NEAR(got.position.z, target.position.z, 2e-5);
    EXPECT_LT(rot_distance(got.rotation, target.rotation), 1e-3);
  }
  EXPECT_GE(solved, 36);  // DLS with restarts: nearly every reachable pose
}

TEST(Kinematics, IkSolvesTopDownPosesOverTheWorkspace) {
  // Top-down, the wrist stands 0.215 m above the lip and joint4's limit keeps the forearm
  // from rising past horizontal: at block height (80 mm) the lip reaches about 0.48 m from
  // the base, at two blocks (165 mm) about 0.45 m, at 0.22 m about 0.4 m.
  JointVector seed{0, 1.2, -1.2, 0, 0, 0};
  for (double x = 0.1; x <= 0.5; x += 0.05)
    for (double y = -0.45; y <= 0.45; y += 0.075)
      for (double z : {0.082, 0.165}) {
        if (std::hypot(x, y) > 0.45 || std::hypot(x, y) < 0.15) continue;
        const IkResult r = inverse_kinematics(top_down_pose(x, y, z, 0.4), seed);
        EXPECT_TRUE(r.success) << x << "," << y << "," << z << " residual " << r.position_error_m;
        EXPECT_TRUE(within_limits(r.q));
      }
}

TEST(Kinematics, IkReportsUnreachableTargets) {
  const IkResult r = inverse_kinematics(top_down_pose(1.5, 0, 0.1, 0), JointVector{});
  EXPECT_FALSE(r.success);
  EXPECT_GT(r.position_error_m, 0.5);
  EXPECT_TRUE(within_limits(r.q));
}

TEST(Kinematics, ClampReportsClipping) {
  bool clipped = false;
  JointVector q{0, -0.5, 0, 0, 0, 0};
  const JointVector c = clamp_to_limits(q, &clipped);
  EXPECT_TRUE(clipped);
  EXPECT_EQ(c[1], 0.0);
  clamp_to_limits(JointVector{0, 0.5, -0.5, 0, 0, 0}, &clipped);
  EXPECT_FALSE(clipped);
  EXPECT_THROW(frame_from_string("gripper"), std::invalid_argument);
}

}  // namespace
}  // namespace clap::kinematics
