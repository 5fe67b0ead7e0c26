// The reachable regions are derived from the arm: a top-down press must be
// feasible (Z1 inverse kinematics, joint limits respected) everywhere inside
// them, at every height the scripted expert uses there, at any yaw it uses
// (the azimuth +- 45 degrees covers every block under four-fold symmetry).
#include <gtest/gtest.h>

#include <cmath>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/tasks/task_layout.h"

namespace clap::tasks {
namespace {

int expect_reachable(const ReachableRegion& region, const std::vector<double>& heights) {
  const JointVector seed{0.0, 1.5, -1.0, -0.5, 0.0, 0.0};
  int checked = 0;
  for (int ir = 0; ir <= 4; ++ir) {
    const double r = region.r_min + (region.r_max - region.r_min) * ir / 4.0;
    for (int ia = -4; ia <= 4; ++ia) {
      const double az = region.azimuth_max * ia / 4.0;
      for (double z : heights)
        for (double dyaw : {-M_PI / 4, 0.0, M_PI / 4}) {
          const auto target = kinematics::top_down_pose(r * std::cos(az), r * std::sin(az), z,
                                                        az + dyaw);
          kinematics::IkOptions opt;
          opt.seed = static_cast<std::uint64_t>(checked);
          const auto res = kinematics::inverse_kinematics(target, seed, opt);
          EXPECT_TRUE(res.success) << "r " << r << " az " << az << " z " << z << " yaw+ " << dyaw
                                   << " residual " << res.position_error_m;
          ++checked;
        }
    }
  }
  return checked;
}

TEST(ReachableRegion, PickRegionServesTablePressAndLift) {
  const double press = sim::kBlockEdgeM;
  EXPECT_EQ(expect_reachable(pick_region(),
                             {press, press + kHoverAboveTopM, kCarryTransitZ, kEmptyTransitZ}),
            5 * 9 * 4 * 3);
}

TEST(ReachableRegion, StackGoalRegionServesAPlacementOnAStack) {
  for (sim::Task t : {sim::Task::kP2, sim::Task::kP4}) {
    const double stack_top = sim::kPadThicknessM + 2 * sim::kBlockEdgeM;
    expect_reachable(goal_region(t), {stack_top, stack_top + kHoverAboveTopM,
                                      place_hover_tool_z(t), kEmptyTransitZ});
  }
}

TEST(ReachableRegion, JustBeyondTheRegionsTheArmFails) {
  // The bounds are the arm's, not a guess: 6 cm further out the same heights fail.
  const JointVector seed{0.0, 1.5, -1.0, -0.5, 0.0, 0.0};
  const double r_pick = pick_region().r_max + 0.06;
  EXPECT_FALSE(kinematics::inverse_kinematics(
                   kinematics::top_down_pose(r_pick, 0, kEmptyTransitZ, 0),
                   seed)
                   .success);
  const double r_goal = goal_region(sim::Task::kP2).r_max + 0.06;
  EXPECT_FALSE(kinematics::inverse_kinematics(
                   kinematics::top_down_pose(r_goal, 0, 0.162 + kHoverAboveTopM, 0),
                   seed)
                   .success);
}

}  // namespace
}  // namespace clap::tasks
