// The scene and the arm: MJCF contents, FK against MuJoCo's own poses, the home posture,
// stack stability, camera coverage, configuration errors, the 300 Hz board stream.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <random>

#include "clap/common/rng.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/camera_geometry.h"
#include "clap/sim/fovea.h"
#include "clap/sim/scene_mjcf.h"
#include "clap/sim/sim_robot.h"
#include "sim_harness.h"

namespace clap::sim {
namespace {

using testing::dist;
using testing::one_block_scene;
using testing::quiet_config;

TEST(SceneMjcf, HasTheContractNamesAndCompilerFlags) {
  const std::string xml = scene_mjcf(one_block_scene(), quiet_config());
  for (const char* needle : {"autolimits=\"true\"", "cone=\"elliptic\"", "impratio=\"10\"", "multiccd=\"enable\"",
                             "name=\"tool\"", "name=\"head\"", "name=\"wrist\"", "name=\"suction0\"",
                             "name=\"cup\"", "name=\"pad\"", "name=\"block0\"", "name=\"act6\""})
    EXPECT_NE(xml.find(needle), std::string::npos) << needle;
}

TEST(SceneMjcf, RejectsInconsistentSpecsAndConfigs) {
  SceneSpec s = one_block_scene();
  s.task = Task::kP2;
  EXPECT_THROW(scene_mjcf(s, quiet_config()), std::invalid_argument);  // P2 needs 2 blocks
  s = one_block_scene();
  s.blocks[0].position[2] = 0.01;
  EXPECT_THROW(scene_mjcf(s, quiet_config()), std::invalid_argument);  // below the table
  SimConfig c = quiet_config();
  c.timestep_s = 0.002;  // 16.67 steps per period
  EXPECT_THROW(scene_mjcf(one_block_scene(), c), std::invalid_argument);
  c = quiet_config();
  c.cup.lip_radius_m = 0.05;
  EXPECT_THROW(scene_mjcf(one_block_scene(), c), std::invalid_argument);
  EXPECT_THROW(task_from_string("P3"), std::invalid_argument);
  EXPECT_EQ(task_from_string("P4"), Task::kP4);
  EXPECT_EQ(block_count(Task::kP4), 4);
  EXPECT_EQ(colours_from_string(to_string(Colours::kPoly)), Colours::kPoly);
}

TEST(SimRobot, ControlPeriodIsAnIntegerNumberOfSteps) {
  SimRobot robot(one_block_scene(), quiet_config());
  EXPECT_EQ(robot.config().steps_per_control(), 20);
  robot.step({home_joints(), SuctionCode::kRelease});
  EXPECT_NEAR(robot.time_s(), kControlPeriodS, 1e-9);
}

TEST(SimRobot, ForwardKinematicsAgreesWithMujocoOn100RandomPostures) {
  SimConfig cfg = quiet_config();
  SimRobot robot(one_block_scene(0.45, 0.3), cfg);
  const mjModel* m = robot.model();
  const int link06 = mj_name2id(m, mjOBJ_SITE, "link06_site");
  const int flange = mj_name2id(m, mjOBJ_BODY, kCupBody);
  ASSERT_GE(link06, 0);
  Rng rng = make_rng(7, "fk-vs-mujoco");
  double worst = 0;
  for (int k = 0; k < 100; ++k) {
    JointVector q{};
    for (int i = 0; i < kNumArmJoints; ++i)
      q[i] = std::uniform_real_distribution<double>(kinematics::kZ1Joints[i].lower, kinematics::kZ1Joints[i].upper)(rng);
    robot.reset(q);  // sets qpos and runs mj_forward
    const mjData* d = robot.data();
    const auto tool = kinematics::forward_kinematics(q, kinematics::Frame::kTool, cfg.tool);
    const auto l6 = kinematics::forward_kinematics(q, kinematics::Frame::kLink06, cfg.tool);
    const auto fl = kinematics::forward_kinematics(q, kinematics::Frame::kFlange, cfg.tool);
    const Pose site = robot.tool_pose();
    worst = std::max(worst, dist(site.position, tool.position));
    EXPECT_LT(dist(site.position, tool.position), 1e-5);  // 0.01 mm
    EXPECT_LT(dist({d->site_xpos[3 * link06], d->site_xpos[3 * link06 + 1], d->site_xpos[3 * link06 + 2]}, l6.position), 1e-5);
    EXPECT_LT(dist({d->xpos[3 * flange], d->xpos[3 * flange + 1], d->xpos[3 * flange + 2]}, fl.position), 1e-5);
    const mjtNum* r = d->site_xmat + 9 * mj_name2id(m, mjOBJ_SITE, kToolSite);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) EXPECT_NEAR(r[3 * i + j], tool.rotation[i][j], 1e-9);
  }
  RecordProperty("worst_fk_error_m", std::to_string(worst));
}

TEST(SimRobot, HomeHoldsTheCupStraightDownAboveTheWorkspace) {
  SimRobot robot(one_block_scene(), quiet_config());
  const auto t = kinematics::forward_kinematics(home_joints(), kinematics::Frame::kTool);
  EXPECT_NEAR(t.axis_x().z, -1.0, 1e-6);
  EXPECT_NEAR(t.position.x, 0.25, 1e-4);
  EXPECT_NEAR(t.position.z, 0.22, 1e-4);
  // Held by the servos for 2 s, the arm stays at home (gravity compensated, damped).
  for (int k = 0; k < 60; ++k) robot.step({home_joints(), SuctionCode::kRelease});
  const JointVector q = robot.q();
  for (int i = 0; i < kNumArmJoints; ++i) EXPECT_NEAR(q[i], home_joints()[i], 2e-3) << "joint " << i + 1;
  EXPECT_LT(dist(robot.tool_pose().position, t.position), 1e-3);
}

TEST(SimRobot, TracksAMovingTargetWithoutOvershootBlowUp) {
  SimRobot robot(one_block_scene(0.45, 0.3), quiet_config());
  // A 0.25 m sweep in one second, then hold: the lip ends within 2 mm of the target.
  testing::move_lip(robot, 0.30, -0.2, 0.15, 0.5, SuctionCode::kRelease, 30, 15);
  const auto want = kinematics::top_down_pose(0.30, -0.2, 0.15, 0.5);
  EXPECT_LT(dist(robot.tool_pose().position, want.position), 2e-3);
}

TEST(SimRobot, TheCupCannotBeDrivenThroughTheTable) {
  SimRobot robot(one_block_scene(0.45, 0.3), quiet_config());
  testing::move_lip(robot, 0.30, -0.15, 0.03, 0.0, SuctionCode::kRelease, 30, 5);
  testing::move_lip(robot, 0.30, -0.15, -0.02, 0.0, SuctionCode::kRelease, 10, 10);
  EXPECT_GT(robot.tool_pose().position.z, -0.003);
}

TEST(SimRobot, TargetsOutsideTheLimitsAreClippedAndReported) {
  SimRobot robot(one_block_scene(), quiet_config());
  JointVector q = home_joints();
  q[1] = -1.0;  // joint2 lower limit is 0
  const auto r = robot.step({q, SuctionCode::kRelease});
  EXPECT_EQ(r.status, robot::StepStatus::kClipped);
  EXPECT_EQ(r.applied.q_target[1], 0.0);
  EXPECT_EQ(robot.last_applied().q_target[1], 0.0);
}

TEST(SimRobot, AP2StackLeftAloneStandsTenSecondsWithoutDrift) {
  SceneSpec s;
  s.task = Task::kP2;
  s.pad.position = {0.35, 0.1};
  const double z0 = kPadThicknessM + kBlockEdgeM / 2;
  s.blocks.push_back({"block0", {0.35, 0.1, z0}, 0.3, {0.8f, 0.2f, 0.2f}});
  s.blocks.push_back({"block1", {0.355, 0.104, z0 + kBlockEdgeM}, 0.35, {0.2f, 0.2f, 0.8f}});
  SimRobot robot(s, quiet_config());
  robot.settle(0.5);  // contacts find their rest
  const auto before = robot.block_poses();
  robot.settle(10.0);
  const auto after = robot.block_poses();
  for (int b = 0; b < 2; ++b) EXPECT_LT(dist(before[b].position, after[b].position), 1e-3) << "block" << b;
  EXPECT_NEAR(after[1].position.z, z0 + kBlockEdgeM, 2e-3);
}

TEST(SimRobot, HeadCameraSeesTheWholeReachableTabletop) {
  SimRobot robot(one_block_scene(), quiet_config());
  const mjModel* m = robot.model();
  const mjData* d = robot.data();
  const int cam = mj_name2id(m, mjOBJ_CAMERA, kHeadCamera);
  ASSERT_GE(cam, 0);
  const double half = std::tan(m->cam_fovy[cam] * M_PI / 360.0);  // vertical, square image
  const mjtNum* p = d->cam_xpos + 3 * cam;
  const mjtNum* r = d->cam_xmat + 9 * cam;
  // Corners of the reachable table (lip radius 0.15 .. 0.48 m in front of the base).
  for (double x : {0.05, 0.5})
    for (double y : {-0.45, 0.45}) {
      const double v[3] = {x - p[0], y - p[1], 0.0 - p[2]};
      const double cx = r[0] * v[0] + r[3] * v[1] + r[6] * v[2];
      const double cy = r[1] * v[0] + r[4] * v[1] + r[7] * v[2];
      const double cz = r[2] * v[0] + r[5] * v[1] + r[8] * v[2];
      ASSERT_LT(cz, 0) << "behind the camera";
      EXPECT_LT(std::abs(cx / -cz), half) << x << "," << y;
      EXPECT_LT(std::abs(cy / -cz), half) << x << "," << y;
    }
}

TEST(CameraGeometry, TheHeadCameraIsWhereProjectAssumesIt) {
  SimRobot robot(one_block_scene(), quiet_config());
  const mjModel* m = robot.model();
  const mjData* d = robot.data();
  const int cam = mj_name2id(m, mjOBJ_CAMERA, kHeadCamera);
  ASSERT_GE(cam, 0);
  const auto axes = camera_axes(kHeadCameraPose);
  const mjtNum* r = d->cam_xmat + 9 * cam;  // columns: camera x (right), y (up), z (backwards)
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(d->cam_xpos[3 * cam + i], kHeadCameraPose.position[static_cast<std::size_t>(i)], 1e-9);
    EXPECT_NEAR(r[3 * i + 0], axes.right[static_cast<std::size_t>(i)], 1e-6);
    EXPECT_NEAR(r[3 * i + 1], axes.up[static_cast<std::size_t>(i)], 1e-6);
    EXPECT_NEAR(r[3 * i + 2], -axes.forward[static_cast<std::size_t>(i)], 1e-6);
  }
  EXPECT_NEAR(m->cam_fovy[cam], kHeadCameraPose.fovy_deg, 1e-9);
  // The target is the image centre; a point behind the camera has no image.
  const auto centre = project(kHeadCameraPose, kHeadCameraPose.target);
  ASSERT_TRUE(centre.has_value());
  EXPECT_NEAR((*centre)[0], 0.0, 1e-12);
  EXPECT_NEAR((*centre)[1], 0.0, 1e-12);
  EXPECT_FALSE(project(kHeadCameraPose, {1.0, -1.0, 1.0}).has_value());
  // unproject_to_height inverts project on a horizontal plane; above the
  // camera no ray of its image meets the plane in front of it.
  const auto frame = camera_frame(kHeadCameraPose);
  for (const auto& p : {std::array<double, 3>{0.3, 0.1, kBlockEdgeM / 2}, std::array<double, 3>{0.45, -0.2, 0.0}}) {
    const auto uv = project(frame, p);
    ASSERT_TRUE(uv.has_value());
    const auto back = unproject_to_height(frame, *uv, p[2]);
    ASSERT_TRUE(back.has_value());
    for (std::size_t i = 0; i < 3; ++i) EXPECT_NEAR((*back)[i], p[i], 1e-9);
  }
  EXPECT_FALSE(unproject_to_height(frame, {0.0, 0.0}, 1.5).has_value());
}

// The wrist camera from the joints (forward kinematics of the flange, then
// the mount) is where MuJoCo puts it, at home and at a turned wrist.
TEST(CameraGeometry, TheWristCameraIsWhereTheKinematicsPutIt) {
  for (const JointVector& q : {home_joints(), JointVector{0.4, 1.2, -1.0, -0.3, 0.2, 0.7}}) {
    SimRobot robot(one_block_scene(), quiet_config());
    robot.reset(q);
    const mjModel* m = robot.model();
    const mjData* d = robot.data();
    const int cam = mj_name2id(m, mjOBJ_CAMERA, kWristCamera);
    ASSERT_GE(cam, 0);
    const auto flange = kinematics::forward_kinematics(robot.q(), kinematics::Frame::kFlange,
                                                       robot.config().tool);
    const CameraFrame c = wrist_camera_frame({flange.position.x, flange.position.y, flange.position.z},
                                             flange.rotation);
    const mjtNum* r = d->cam_xmat + 9 * cam;
    for (int i = 0; i < 3; ++i) {
      const auto k = static_cast<std::size_t>(i);
      EXPECT_NEAR(d->cam_xpos[3 * cam + i], c.position[k], 1e-6);
      EXPECT_NEAR(r[3 * i + 0], c.axes.right[k], 1e-6);
      EXPECT_NEAR(r[3 * i + 1], c.axes.up[k], 1e-6);
      EXPECT_NEAR(r[3 * i + 2], -c.axes.forward[k], 1e-6);
    }
    EXPECT_NEAR(m->cam_fovy[cam], c.fovy_deg, 1e-9);
  }
}

TEST(SimRobot, BoardStreamRunsAt300HzWithMicrosecondStamps) {
  SimRobot robot(one_block_scene(), quiet_config());
  for (int k = 0; k < 30; ++k) robot.step({home_joints(), SuctionCode::kRelease});
  // One second: samples at 0, 1/300, ..., 1 s inclusive.
  ASSERT_EQ(robot.pressure_sample_count(), 301u);
  const auto& s = robot.pressure_samples();
  for (std::size_t i = 1; i < s.size(); ++i) {
    EXPECT_NEAR(static_cast<double>(s[i].board_time_us - s[i - 1].board_time_us), 1e6 / 300, 1.0);
    EXPECT_NE(s[i].regime, ContactRegime::kUnknown);
  }
  EXPECT_EQ(robot.pressure_samples_since(295).size(), 6u);
  EXPECT_TRUE(robot.pressure_samples_since(1000).empty());
  const auto obs = robot.observe();
  EXPECT_LE(obs.contact.age_s, 1.0 / 300 + 1e-9);
  EXPECT_EQ(obs.instruction, "put the block on the pad");
  EXPECT_TRUE(obs.third_person.empty());  // image size 0 = no images
}

#ifdef CLAP_SIM_WITH_RENDER
TEST(SimRobot, ObservationCarriesBothCameraImages) {
  SimConfig cfg = quiet_config();
  cfg.image_width = cfg.image_height = 64;
  std::unique_ptr<SimRobot> robot;
  try {
    robot = std::make_unique<SimRobot>(one_block_scene(0.35, 0.0), cfg);
  } catch (const std::runtime_error& e) {
    GTEST_SKIP() << "no headless GL here: " << e.what();
  }
  EXPECT_EQ(robot->schema().image_width, 64);
  const auto far = robot->observe();
  ASSERT_EQ(far.third_person.width, 64);
  ASSERT_EQ(far.wrist.rgb.size(), 64u * 64u * 3u);
  // Above the red block, the wrist camera's view turns red: it looks along the cup axis.
  testing::move_lip(*robot, 0.35, 0.0, 0.15, 0.0, SuctionCode::kRelease, 30, 10);
  const auto above = robot->observe();
  auto redness = [](const robot::Image& im) {
    double r = 0;
    for (std::size_t i = 0; i + 2 < im.rgb.size(); i += 3) r += im.rgb[i] - 0.5 * (im.rgb[i + 1] + im.rgb[i + 2]);
    return r / (im.width * im.height);
  };
  EXPECT_GT(redness(above.wrist), redness(far.wrist) + 10.0);
  EXPECT_NE(above.third_person.rgb, above.wrist.rgb);
}

// Whether the pixel at image coordinates (u, v) in [-1, 1] is the red block.
bool red_at(const robot::Image& image, double u, double v);

// The fovea is the head camera's window around the cup, placed from the
// measured joints: with the cup just above a block, the block's centre
// lands where the window's coordinates say, at four times the pixels.
TEST(SimRobot, TheFoveaFollowsTheCupAtItsZoom) {
  SimConfig cfg = quiet_config();
  cfg.image_width = cfg.image_height = 64;
  std::unique_ptr<SimRobot> plain;
  try {
    plain = std::make_unique<SimRobot>(one_block_scene(0.35, 0.0), cfg);
  } catch (const std::runtime_error& e) {
    GTEST_SKIP() << "no headless GL here: " << e.what();
  }
  EXPECT_TRUE(plain->observe().fovea.empty());  // no fovea unless asked for
  cfg.fovea_zoom = 4.0;
  SimRobot robot(one_block_scene(0.35, 0.0), cfg);
  testing::move_lip(robot, 0.35, 0.0, 0.15, 0.0, SuctionCode::kRelease, 30, 10);
  const auto obs = robot.observe();
  ASSERT_EQ(obs.fovea.width, 64);
  ASSERT_EQ(obs.fovea.rgb.size(), 64u * 64u * 3u);
  const ImageWindow window = fovea_window(obs.q, 4.0);
  EXPECT_DOUBLE_EQ(window.half_size, 0.25);
  const auto at = project(kHeadCameraPose, {0.35, 0.0, kBlockEdgeM / 2});
  ASSERT_TRUE(at.has_value());
  const auto in_window = to_window(window, *at);
  EXPECT_LT(std::abs(in_window[0]), 0.5);
  EXPECT_LT(std::abs(in_window[1]), 0.5);
  EXPECT_TRUE(red_at(obs.fovea, in_window[0], in_window[1]));
  // Magnified four times, the block fills about sixteen times the share of the image.
  const auto red_share = [](const robot::Image& im) {
    int n = 0;
    for (std::size_t i = 0; i + 2 < im.rgb.size(); i += 3)
      n += im.rgb[i] > 100 && im.rgb[i] > 2 * im.rgb[i + 1] && im.rgb[i] > 2 * im.rgb[i + 2];
    return static_cast<double>(n) / (im.width * im.height);
  };
  EXPECT_GT(red_share(obs.fovea), 6.0 * red_share(obs.third_person));
  cfg.image_width = cfg.image_height = 0;
  EXPECT_THROW(cfg.validate(), std::invalid_argument);  // a fovea needs images
}

bool red_at(const robot::Image& image, double u, double v) {
  const int col = std::clamp(static_cast<int>((u + 1) / 2 * image.width), 0, image.width - 1);
  const int row = std::clamp(static_cast<int>((v + 1) / 2 * image.height), 0, image.height - 1);
  const auto* p = &image.rgb[(static_cast<std::size_t>(row) * image.width + col) * 3];
  return p[0] > 100 && p[0] > 2 * p[1] && p[0] > 2 * p[2];
}

TEST(CameraGeometry, AProjectedBlockCentreLandsOnTheBlockInTheHeadImage) {
  SimConfig cfg = quiet_config();
  cfg.image_width = cfg.image_height = 96;
  for (const auto& [x, y] : {std::pair{0.35, 0.0}, std::pair{0.2, -0.3}, std::pair{0.45, 0.3}}) {
    std::unique_ptr<SimRobot> robot;
    try {
      robot = std::make_unique<SimRobot>(one_block_scene(x, y), cfg);
    } catch (const std::runtime_error& e) {
      GTEST_SKIP() << "no headless GL here: " << e.what();
    }
    const auto image = robot->observe().third_person;
    const auto at = project(kHeadCameraPose, {x, y, kBlockEdgeM / 2});
    ASSERT_TRUE(at.has_value());
    EXPECT_TRUE(red_at(image, (*at)[0], (*at)[1])) << "block at " << x << ", " << y;
    // Ten pixels (about two block widths) to the side is table, not block.
    EXPECT_FALSE(red_at(image, (*at)[0] + 20.0 / image.width, (*at)[1])) << x << ", " << y;
  }
}

// With the cup over a block, the block's projected centre lands on the block
// in the wrist image.
TEST(CameraGeometry, AProjectedBlockCentreLandsOnTheBlockInTheWristImage) {
  SimConfig cfg = quiet_config();
  cfg.image_width = cfg.image_height = 96;
  // Where the lip is at home (a block far away, no images needed).
  const Pose tool0 = SimRobot(one_block_scene(0.6, 0.4), quiet_config()).tool_pose();
  for (const auto& [dx, dy] : {std::pair{0.0, 0.0}, std::pair{0.03, -0.02}, std::pair{-0.03, 0.03}}) {
    const double x = tool0.position.x + dx, y = tool0.position.y + dy;
    std::unique_ptr<SimRobot> robot;
    try {
      robot = std::make_unique<SimRobot>(one_block_scene(x, y), cfg);
    } catch (const std::runtime_error& e) {
      GTEST_SKIP() << "no headless GL here: " << e.what();
    }
    const auto image = robot->observe().wrist;
    const auto flange = kinematics::forward_kinematics(robot->q(), kinematics::Frame::kFlange,
                                                       robot->config().tool);
    const CameraFrame c = wrist_camera_frame({flange.position.x, flange.position.y, flange.position.z},
                                             flange.rotation);
    const auto at = project(c, {x, y, kBlockEdgeM / 2});
    ASSERT_TRUE(at.has_value());
    ASSERT_LT(std::abs((*at)[0]), 1.0);
    ASSERT_LT(std::abs((*at)[1]), 1.0);
    EXPECT_TRUE(red_at(image, (*at)[0], (*at)[1])) << dx << ", " << dy;
  }
}
#endif

TEST(SimRobot, ResetIsReproducible) {
  SimConfig cfg = quiet_config(0.5);
  SimRobot a(one_block_scene(), cfg), b(one_block_scene(), cfg);
  for (int k = 0; k < 10; ++k) {
    a.step({home_joints(), SuctionCode::kSuck});
    b.step({home_joints(), SuctionCode::kSuck});
  }
  ASSERT_EQ(a.pressure_sample_count(), b.pressure_sample_count());
  for (std::size_t i = 0; i < a.pressure_sample_count(); ++i)
    EXPECT_EQ(a.pressure_samples()[i].voltage_v, b.pressure_samples()[i].voltage_v);
}

}  // namespace
}  // namespace clap::sim
