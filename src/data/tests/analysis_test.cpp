// Dwell (Sec. III-D) and coverage statistics on hand-made trajectories whose
// answers are known exactly.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "clap/data/analysis.h"
#include "clap/data/episode_io.h"
#include "test_episodes.h"

namespace clap::data {
namespace {

// A stand-in FK for geometry tests: the first three joints read as x, y, z in metres.
Vec3 joints_as_xyz(const JointVector& q) { return {q[0], q[1], q[2]}; }

// 90 frames: far away until frame 19, then inside 10 mm of (0.5, 0, 0.1) for
// frames 20..49 (a 30-frame hover), release in force from frame 50; a grasp at
// frame 5 (suck in force 5..49, sealed 7..49).
Episode hover_episode() {
  Episode e = testing::make_episode(90, 2, 2, 1, 1);
  e.meta.segment = SegmentKind::kFull;
  for (std::size_t t = 0; t < 90; ++t) {
    JointVector q{};
    if (t < 20) {
      q = {0.2 + 0.01 * double(t), 0.1, 0.1, 0, 0, 0};
    } else if (t < 50) {
      q = {0.5 + 0.008 * std::sin(double(t)), 0.0, 0.1, 0, 0, 0};
    } else {
      q = {0.5, 0.0, 0.1 + 0.01 * double(t - 49), 0, 0, 0};
    }
    e.qpos[t] = q;
    e.suction_command[t] = (t >= 5 && t < 50) ? 2 : 1;
    e.contact_regime[t] = (t >= 7 && t < 50) ? CLAP_REGIME_SEALED : CLAP_REGIME_OPEN;
  }
  return e;
}

TEST(Dwell, CountsFramesInsideTheBallBackFromRelease) {
  const Episode e = hover_episode();
  const auto placements = find_placements(e, joints_as_xyz);
  ASSERT_EQ(placements.size(), 1u);
  const Placement& p = placements[0];
  EXPECT_EQ(p.release_frame, 50u);
  EXPECT_NEAR(p.release_point.x, 0.5 + 0.008 * std::sin(49.0), 1e-12);
  // Frames 20..49 are within 16 mm of the release point; frame 19 is ~110 mm off.
  EXPECT_DOUBLE_EQ(p.dwell_s, 30.0 / 30.0);
  ASSERT_EQ(p.distance_before_release_m.size(), 50u);
  EXPECT_DOUBLE_EQ(p.distance_before_release_m[0], 0.0);
  // A smaller ball cuts the hover short.
  DwellConfig tight;
  tight.radius_m = 0.001;
  EXPECT_LT(find_placements(e, joints_as_xyz, tight)[0].dwell_s, 0.5);
}

TEST(Dwell, AMissedGraspIsNoPlacement) {
  Episode e = hover_episode();
  for (auto& c : e.contact_regime) c = CLAP_REGIME_LEAKING;  // never sealed
  EXPECT_TRUE(find_placements(e, joints_as_xyz).empty());
}

TEST(Dwell, GroupMediansAndCurve) {
  const Episode a = hover_episode();
  Episode b = hover_episode();
  for (std::size_t t = 35; t < 50; ++t) b.qpos[t] = a.qpos[t];
  for (std::size_t t = 20; t < 35; ++t) b.qpos[t] = {0.3, 0.3, 0.1, 0, 0, 0};  // 15-frame hover
  const DwellGroup g = analyse_dwell({&a, &b}, "forward", joints_as_xyz);
  EXPECT_EQ(g.episodes, 2u);
  ASSERT_EQ(g.dwell_by_index.size(), 1u);
  EXPECT_DOUBLE_EQ(g.dwell_by_index[0].median, (1.0 + 0.5) / 2.0);
  EXPECT_NEAR(g.hesitation_share_median, (1.0 / 3.0 + 0.5 / 3.0) / 2.0, 1e-12);
  ASSERT_FALSE(g.curve_t_s.empty());
  EXPECT_DOUBLE_EQ(g.curve_median_m[0], 0.0);
  // 1.0 s before release (frame 20): both still inside 20 mm for a; b is far.
  EXPECT_LE(g.curve_q25_m[10], g.curve_median_m[10]);
  EXPECT_LE(g.curve_median_m[10], g.curve_q75_m[10]);
}

TEST(Stats, QuartilesAndHull) {
  const Quartiles q = quartiles({4, 1, 3, 2});
  EXPECT_DOUBLE_EQ(q.q25, 1.75);
  EXPECT_DOUBLE_EQ(q.median, 2.5);
  EXPECT_DOUBLE_EQ(q.q75, 3.25);
  EXPECT_DOUBLE_EQ(convex_hull_area({{0, 0}, {1, 0}, {1, 1}, {0, 1}, {0.5, 0.5}, {0.2, 0.9}}), 1.0);
  EXPECT_DOUBLE_EQ(convex_hull_area({{0, 0}, {2, 0}, {0, 2}}), 2.0);
  const Extent x = table_extent({{0.3, -0.2, 0}, {0.5, 0.1, 0}, {0.4, 0.3, 0}});
  EXPECT_NEAR(x.x_span_m, 0.2, 1e-12);
  EXPECT_NEAR(x.y_span_m, 0.5, 1e-12);
  EXPECT_NEAR(x.box_area_m2, 0.1, 1e-12);
  EXPECT_NEAR(x.hull_area_m2, 0.5 * std::abs(0.2 * 0.5 - 0.3 * 0.1), 1e-12);
}

TEST(Stats, CorpusCountsFramesEventsAndTravel) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("clap_stats_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  write_episode(dir / "a.hdf5", hover_episode());
  Episode patch = hover_episode();
  patch.meta.segment = SegmentKind::kPick;
  patch.meta.task = "P1";
  write_episode(dir / "b.hdf5", patch);
  const CorpusStats s = corpus_stats({dir / "a.hdf5", dir / "b.hdf5"}, joints_as_xyz, 4);
  EXPECT_EQ(s.trajectories, 2u);
  EXPECT_EQ(s.patches, 1u);
  EXPECT_EQ(s.frames, 180u);
  EXPECT_NEAR(s.minutes, 180.0 / 30.0 / 60.0, 1e-12);
  EXPECT_EQ(s.training_frames, 2 * 23u);  // ceil(90 / 4)
  EXPECT_DOUBLE_EQ(s.patch_frame_share, 0.5);
  EXPECT_EQ(s.all.events, 4u);  // one engage and one release per episode
  // Engaged at frame 4's pose (0.24, 0.1, 0.1), released at frame 49's.
  const double dx = 0.5 + 0.008 * std::sin(49.0) - 0.24;
  EXPECT_NEAR(s.travel_m.median, std::sqrt(dx * dx + 0.01), 1e-12);
  ASSERT_EQ(s.by_task.size(), 2u);
  fs::remove_all(dir);
}

// 20 frames over one block whose top face is at z = 0.08 (centre 0.04): the
// tool comes down to 1 mm above the face, suction comes on at frame 8 with
// the targets 4 mm into the face, sealed from frame 10 (targets 9 mm in after
// the seal, which must not count).
Episode grasp_episode(bool reversed) {
  Episode e = testing::make_episode(20, 2, 2, 1, 1);
  e.meta.segment = SegmentKind::kFull;
  e.meta.reversed = reversed;
  for (std::size_t t = 0; t < 20; ++t) {
    const double z = t < 8 ? 0.081 + 0.002 * double(8 - t) : 0.079;
    e.qpos[t] = {0.5, 0.003, z, 0, 0, 0};
    e.action_arm[t] = {0.5, 0.003, t < 8 ? z - 0.002 : (t < 10 ? 0.076 : 0.071), 0, 0, 0};
    e.suction_command[t] = t >= 8 ? 2 : 1;
    e.contact_regime[t] = t >= 10 ? CLAP_REGIME_SEALED : CLAP_REGIME_OPEN;
    e.privileged_state[t] = {0.5f, 0.003f, float(z), 0.3f, 0.0f, 0.0f, 0.5f, 0.0f, 0.04f, 0.0f};
  }
  return e;
}

TEST(Stats, GraspPressDepthAboveTheFaceByDirection) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("clap_grasp_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  write_episode(dir / "forward.hdf5", grasp_episode(false));
  Episode reversed = grasp_episode(true);
  for (auto& a : reversed.action_arm) a[2] += 0.002;  // its targets 2 mm higher
  write_episode(dir / "reversed.hdf5", reversed);
  const CorpusStats s = corpus_stats({dir / "forward.hdf5", dir / "reversed.hdf5"}, joints_as_xyz, 1);
  ASSERT_EQ(s.grasp_height_forward_m.count, 1u);
  ASSERT_EQ(s.grasp_height_reversed_m.count, 1u);
  EXPECT_NEAR(s.grasp_height_forward_m.median, -0.001, 1e-6);
  EXPECT_NEAR(s.grasp_target_forward_m.median, -0.004, 1e-6);
  EXPECT_NEAR(s.grasp_height_reversed_m.median, -0.001, 1e-6);
  EXPECT_NEAR(s.grasp_target_reversed_m.median, -0.002, 1e-6);
  fs::remove_all(dir);
}

TEST(Stats, NoGraspPressWithoutABlockUnderTheTool) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("clap_nograsp_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Episode e = grasp_episode(false);
  for (auto& row : e.privileged_state) row[6] = 0.52f;  // the block 20 mm off in x
  write_episode(dir / "e.hdf5", e);
  const CorpusStats s = corpus_stats({dir / "e.hdf5"}, joints_as_xyz, 1);
  EXPECT_EQ(s.grasp_height_forward_m.count, 0u);
  EXPECT_EQ(s.grasp_target_forward_m.count, 0u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace clap::data
