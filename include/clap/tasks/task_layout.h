// The tasks of Sec. IV-A as geometry: where every block must end up relative
// to its pad, in which order the blocks are stacked, which corners must
// coincide in the finished structure, and the part of the table the arm can
// serve. Pure functions on poses; no MuJoCo.
//
// Frames: world = the arm's base frame (scene_spec.h): x forward, z up, the
// table top at z = 0. The pad frame has its origin at the pad's centre on the
// table, z up, x along the pad's first size entry (the long side of P4's pad).
//
// Stacking order (the blocks of a SceneSpec are named and listed in it):
//   P1: block0 on the pad centre.
//   P2: block0 bottom, block1 on top of block0.
//   P4: first layer before second layer, left before right (pad -x before +x;
//       drawn pads put -x on the robot's left, left_first_pad_yaw):
//       block0 bottom-left, block1 bottom-right, block2 top-left (on block0),
//       block3 top-right (on block1). Every block is placed after the blocks
//       it rests on or stands beside in the same layer.
// A block in another block's slot is the W failure class (judge.h).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "clap/common/types.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/scene_spec.h"

namespace clap::tasks {

inline constexpr double kHalfEdgeM = sim::kBlockEdgeM / 2.0;

// One place a block must occupy in the finished structure.
struct GoalSlot {
  int block = 0;                 // index into SceneSpec::blocks (stacking order)
  int layer = 0;                 // 0 = first layer (rests on the pad), 1 = on a block
  int support = -1;              // slot index this one rests on; -1 = the pad
  int side_neighbour = -1;       // slot beside it in the same layer (P4), -1 if none
  std::array<double, 3> offset_in_pad{};  // block centre in the pad frame, metres
};

// The slots of a task in stacking order (slot i holds block i).
std::vector<GoalSlot> goal_slots(sim::Task task);

// The pad footprint the task uses (P1, P2: 100 x 100 mm; P4: 180 x 100 mm).
std::array<double, 2> pad_size(sim::Task task);

// The instruction text: identical for both colour settings, never names a colour.
std::string instruction(sim::Task task);

// The yaw to give a drawn pad of `task` at (x, y), drawn with `yaw`.
//
// P4's pad is a plain 180 x 100 mm box: it looks the same turned half a turn,
// but its slots are not, since block0 fills the pad's -x end first. A yaw
// drawn over the full circle would make the first stack's side a coin flip
// no camera and no state can see (the demonstrations carry the first block
// to either end of pads that look alike). So a P4 pad is given the one of
// its two equal yaws that puts its -x end, the first stack, on the robot's
// left: the larger azimuth about the base, i.e. sin(yaw - azimuth) <= 0.
// The physical pad is unchanged. The rule flips where the long side points
// at the base (near and far ends); everywhere else the first stack is the
// left one, as a person describing the task would say. P1 and P2's square
// pad has its one slot at the centre: their yaw is returned as drawn.
double left_first_pad_yaw(sim::Task task, double x, double y, double yaw);

// World pose of every block's goal, given the pad's pose (yaw about z).
// Block goal yaw = pad yaw (blocks are four-fold symmetric: any multiple of
// 90 degrees is equally correct).
std::vector<Pose> goal_poses(const sim::SceneSpec& scene);

// The finished structure: `scene` with every block moved to its goal pose
// ("built by hand" for reverse-order acquisition, Sec. III-D).
sim::SceneSpec built_structure(const sim::SceneSpec& scene);

// The table region the arm serves with a top-down press: an annular sector
// about the base, radius [r_min, r_max], azimuth |atan2(y, x)| <= azimuth_max.
// Derived from the Z1 inverse kinematics with the suction tool (the tests
// check it): the higher the cup must be, the shorter the arm's top-down
// reach, so the pad of a two-layer task (whose second layer is placed from
// above a stack) must sit nearer than the blocks.
struct ReachableRegion {
  double r_min = 0.22;         // m; closer, the wrist folds over the base
  double r_max = 0.43;         // m
  double azimuth_max = 1.05;   // rad (~60 deg), inside joint1's +-150 deg with room to yaw
  bool contains(double x, double y, double margin = 0.0) const;
};

// Heights of the lip centre (tool frame) the scripted expert uses; the regions
// below are checked against them (tests/reach_test.cpp).
inline constexpr double kHoverAboveTopM = 0.040;    // empty cup waiting above a face before pressing
inline constexpr double kCarryClearanceM = 0.020;   // carried block's bottom over table blocks and one-block stacks
inline constexpr double kPlaceHoverM = 0.008;       // carried block's bottom over its support before the last descent
inline constexpr double kEmptyTransitZ = 0.200;     // empty cup: clear of two-block stacks (top 0.162 m)
inline constexpr double kCarryTransitZ =            // lip with a block held below it
    sim::kPadThicknessM + sim::kBlockEdgeM + kCarryClearanceM + sim::kBlockEdgeM;

// Every block position (pressing at table height, lifting a block, transits):
// r in [0.22, 0.43] m, +-60 deg; about 320 x 745 mm of table, the scale of the
// paper's 360 x 755 mm of contact events (Sec. IV-A).
ReachableRegion pick_region();
// Every goal slot of a task. P1: as pick_region(). P2, P4: r <= 0.40 m, where
// the cup can still hover above a two-block stack to take its top block.
ReachableRegion goal_region(sim::Task task);
// Highest lip-centre height the expert needs at a goal of `task`: a carried
// block hovering above its support.
double place_hover_tool_z(sim::Task task);

// The 8 corners of a cube of edge `edge` at `pose`, world frame.
std::array<Vec3, 8> cube_corners(const Pose& pose, double edge = sim::kBlockEdgeM);

using kinematics::yaw_of;
// Tilt: angle between the pose's z axis and world z, rad.
double tilt_of(const Pose& pose);
// The smallest rotation taking yaw `from` to a yaw equivalent to `to` under
// `fold`-fold symmetry: result in (-pi/fold, pi/fold].
double symmetric_yaw_residual(double from, double to, int fold);
Pose pose_from_xyz_yaw(double x, double y, double z, double yaw);

}  // namespace clap::tasks
