// The judge of Sec. IV-A and IV-D: success, the corner-pair error and the
// failure class of a trial, as pure functions of poses. No MuJoCo: the caller
// (a trial runner) settles the simulation and passes the poses.
//
// Success (Sec. IV-A), all three:
//  1. no first-layer block overhangs its pad: the 4 lowest corners of every
//     layer-0 block lie inside the pad rectangle (pad frame, kOverhangToleranceM);
//  2. the structure stands 5 s after the arm withdraws: between the poses at
//     withdrawal and 5 s later no block moved more than kStandShiftM or turned
//     more than kStandTurnRad;
//  3. the largest distance between corner pairs that should coincide is within
//     20 mm (P2) or 40 mm (P4).
//
// Corner pairs (each a set of 4 corners against 4; the pairing is the
// bijection that minimises the largest distance, so a square face may
// coincide in any of its symmetric orientations):
//  - vertical: the 4 lowest corners of an upper block vs the 4 highest corners
//    of the block it rests on (P2: 1 set; P4: both stacks, 2 sets);
//  - side by side (P4): the 4 corners of the left block that lie furthest
//    towards the right one (along the pad's x axis) vs the 4 corners of the
//    right block furthest towards the left, in both layers (2 sets);
//  - P1 has no corner pair in the paper (success rate only); for information
//    the judge reports the block's 4 lowest corners vs the corners of its goal
//    footprint (the pad inset by 10 mm on every side), which is also what the
//    first layer of P2 and P4 is compared with in `pad_corner_error_mm`.
// Block identity: in the poly setting the blocks are told apart, so slot i
// must hold block i. In the mono setting they are not, and the judge uses the
// assignment of blocks to slots with the smallest error (W cannot occur).
#pragma once

#include <string>
#include <vector>

#include "clap/common/types.h"
#include "clap/sim/scene_spec.h"

namespace clap::tasks {

inline constexpr double kOverhangToleranceM = 0.0005;  // numeric slack on the pad edge
inline constexpr double kStandShiftM = 0.005;           // "stands": moved < 5 mm in 5 s
inline constexpr double kStandTurnRad = 0.0873;          // and turned < 5 deg
inline constexpr double kSettleSeconds = 5.0;            // Sec. IV-A
inline constexpr double kSlotCaptureM = 0.040;           // a block within half an edge "occupies" a slot
inline constexpr double kRotatedRad = 0.1745;            // "noticeably rotated": 10 deg residual or tilt
inline constexpr double kKnockedM = 0.010;               // a released block moved 10 mm while not held
inline constexpr double kNearBlockM = 0.030;             // the cup "came near" a block's top face

// The corner-pair tolerance of Sec. IV-A (metres); P1 has none (returns +inf).
double corner_tolerance_m(sim::Task task);

struct Verdict {
  bool success = false;
  bool no_overhang = false;
  bool stands = false;
  bool within_tolerance = false;
  bool order_correct = true;        // poly: slot i holds block i (false = W)
  double error_mm = 0.0;            // largest corner-pair distance (P1: vs the goal footprint)
  double pad_corner_error_mm = 0.0; // first layer vs its goal footprint (information)
  double max_overhang_mm = 0.0;     // how far the worst first-layer corner leaves the pad (0 if none)
  double max_settle_shift_mm = 0.0; // worst block displacement over the 5 s settle
  std::vector<int> assignment;      // assignment[slot] = block index used by the judge
  std::string reason;               // which criterion failed, for people
};

// `withdrawn`: block poses when the arm has withdrawn; `settled`: the same
// blocks kSettleSeconds later. Both sized scene.blocks.size(), else throws
// std::invalid_argument.
Verdict judge_structure(const sim::SceneSpec& scene, const std::vector<Pose>& withdrawn,
                        const std::vector<Pose>& settled);

// The largest corner-pair distance of `blocks` under a given slot assignment.
double corner_pair_error_m(const sim::SceneSpec& scene, const std::vector<Pose>& blocks,
                           const std::vector<int>& assignment);

// A block standing in a goal slot of a partly built structure.
struct FilledSlot {
  int block = -1;
  int slot = -1;
  bool operator==(const FilledSlot&) const = default;
};

// The slots `blocks` fill, in stacking order, as the judge counts occupancy: a
// block within kSlotCaptureM of the slot's goal. A slot counts only once its
// support does, each block fills one slot (mono: the nearest block not yet
// counted; poly: its own block only), and the block `held` by the cup (-1:
// none) fills none. For an arm handed over mid-task: what is built already
// (ExpertConfig::built). Throws std::invalid_argument if `blocks` is not
// sized scene.blocks.size().
std::vector<FilledSlot> filled_slots(const sim::SceneSpec& scene, const std::vector<Pose>& blocks, int held = -1);

// ---- failure classes (Sec. IV-D) ----
enum class FailureClass { kNone, kC, kW, kE, kN, kF };
const char* to_string(FailureClass c);  // "none", "C", "W", "E", "N", "F"

// One control tick of a trial as the runtime records it.
struct TrialStep {
  double time_s = 0.0;
  std::vector<Pose> blocks;          // every block's pose, world frame
  Pose tool;                         // cup lip centre, world frame
  Pose commanded_tool;               // where the applied joint targets put the lip
                                     // (forward kinematics; the arm lags or is stopped by contact)
  SuctionCode suction = SuctionCode::kRelease;  // command in force this tick
  ContactRegime regime = ContactRegime::kUnknown;  // decoded pressure (eq. 1)
  int held_block = -1;               // privileged: which block the cup holds, -1 none
  bool pressed = false;              // privileged: the cup presses a face hard enough to seal
                                     // (none is measured while it holds a block)
};

struct TrialRecord {
  sim::SceneSpec scene;
  std::vector<TrialStep> steps;
  std::vector<Pose> withdrawn;       // block poses when the arm withdrew
  std::vector<Pose> settled;         // kSettleSeconds later
  double sim_seconds = 0.0;
};

// Classifies a failed trial (returns kNone if `verdict.success`). Rules, in
// this order:
//  W  poly, two or more blocks: every slot is occupied (a block within
//     kSlotCaptureM of it) but not by the block the order asks for;
//  E  a block released within kSlotCaptureM of its slot later moved more than
//     kKnockedM while no block of it was held (knocked by the arm or a
//     neighbour), and is no longer within tolerance;
//  C  every slot is occupied but the structure fails: a first-layer block
//     overhangs, a block is rotated (yaw residual or tilt > kRotatedRad), the
//     corner pairs exceed the tolerance, or it fell during the settle;
//  N  a missed grasp: suction was commanded with the cup near a block and no
//     seal followed before the cup moved away, and the trial finished with a
//     slot empty;
//  F  otherwise: the trial never sealed on a block or never came near one
//     (wandering without localising a target); also the remaining cases of
//     an unfinished structure.
// A failed attempt followed by a successful one is a success (Sec. IV-D):
// only the final state decides whether to classify at all.
FailureClass classify_failure(const TrialRecord& record, const Verdict& verdict);

// ---- presses: where the cup was when suction came on ----
// A seal needs the whole lip on one face and the cup axis within a few degrees
// of its normal (sim/sim_config.h), so how far a press lands from the face
// centre, and how tilted, says why a grasp was missed: a localisation error
// shows as lateral offset, an arm that stops short as height, a bad wrist as
// tilt. Measured against the top face (the face whose normal points most
// upward) of the block nearest the lip.
struct PressGeometry {
  double time_s = 0.0;     // the first tick with the suck command
  int block = -1;          // the nearest block
  double lateral_mm = 0.0; // lip centre to the top face's centre, in the face plane
  // ... and where the applied joint targets put the lip on that tick
  // (TrialStep::commanded_tool): a lip off centre whose command is central
  // was kept off by the arm or the contact; one commanded off was aimed off.
  double lateral_commanded_mm = 0.0;
  double height_mm = 0.0;  // lip centre above the face plane (negative: pressed in)
  double tilt_deg = 0.0;   // cup axis vs the face normal
  bool sealed = false;     // the cup held a block before the command went back to release
  // How high the lip centre rose above this face's plane between the previous
  // onset (or the trial's start) and this one. A failed press latches a leak
  // until the lip is lifted relift_clearance_m clear (sim/sim_config.h): a
  // retry that rose less cannot seal, however central.
  double rise_mm = 0.0;
  // The cup pressed the face (TrialStep::pressed, sampled at the control
  // ticks) on some tick of the suck command, or sealed: a lip that hovers on
  // the face leaks without ever sealing.
  bool pressed = false;
  // While the suck command lasts: the lowest the lip went, and the lowest the
  // applied targets asked it to go, above the face plane (negative: into the
  // face). A press that stops short of the face was commanded short; one
  // commanded deep that stays high was stopped by something else.
  double lowest_mm = 0.0;
  double lowest_commanded_mm = 0.0;
  // How the lip came to the press, in the face plane: its speed over the
  // kPressApproachSpeedS before the onset, and its offset from the face centre
  // kPressApproachLeadS before it (or at the trial's start). A lip that comes
  // to rest off centre shows a small speed and about the same offset before;
  // one that presses on the move, a large speed and the offset changing.
  double lateral_speed_mm_s = 0.0;
  double lateral_before_mm = 0.0;
};
inline constexpr double kPressApproachSpeedS = 0.1;
inline constexpr double kPressApproachLeadS = 0.5;

// The centre of a block's face that points most up (of its six, the one
// whose normal is most along +z), and that normal: the face a press meets.
Vec3 top_face_centre(const Pose& block, Vec3* normal = nullptr);

// One entry per release -> suck switch in `record.steps` (the first tick
// counts when it sucks). Empty for a record without blocks.
std::vector<PressGeometry> press_geometry(const TrialRecord& record);

// Where a carried block was let go: one entry per tick on which the cup no
// longer holds the block it held on the tick before. Measured from the block's
// centre on that tick to the nearest goal slot's centre (goal_poses; nearest
// in 3-D, since stacked slots share x and y), so a placement's aim shows apart
// from what the judge makes of the final structure: a policy that misjudges
// where the pad is shows as lateral offset, one that lets go from above the
// slot as height.
struct SetDownGeometry {
  double time_s = 0.0;     // the first tick without the block
  int block = -1;          // the block let go
  bool released = false;   // the release command was in force (else the seal gave way under suction)
  double lateral_mm = 0.0; // block centre to the slot centre, horizontally
  // ... split about the base: along the base -> slot direction (+: beyond the
  // slot, -: short of it) and across it (+: anticlockwise seen from above).
  // An arm that sags or lags shows as radial offset, one that misjudges the
  // base's turn as tangential.
  double radial_mm = 0.0;
  double tangential_mm = 0.0;
  double height_mm = 0.0;  // block centre above the slot centre
  // ... and in the pad's own frame: along its first size entry (the long side
  // of P4's pad, the line its two stacks stand on) and across it. Of two
  // slots side by side, which one is nearest, by index into goal_poses.
  double along_pad_mm = 0.0;
  double across_pad_mm = 0.0;
  int slot = -1;
  double yaw_deg = 0.0;    // block yaw against the slot's, either way (four-fold symmetric: 0..45)
  // The same on the first tick of this hold: what the carry had to turn. A
  // carry that never turns the wrist lets go at the yaw it picked up.
  double grasp_yaw_deg = 0.0;
  // What the carry turned, signed, degrees, from that first tick to the
  // let-go: the block's yaw, and its azimuth about the base (the turn the
  // base joint alone would give it). Their difference is the wrist's own
  // turn, which the expert sizes to the slot.
  double carry_turn_deg = 0.0;
  double carry_azimuth_deg = 0.0;
  // Seconds from the let-go until the cup next holds this block, when the
  // block then still lies where it was let go (within kTakenAgainM): the
  // policy taking for a pick the block it has just set down. -1 when the
  // block's next hold finds it moved, or it is never held again.
  double taken_again_s = -1.0;
  // What the cup did in the kAfterLetGoS after the let-go, until suction was
  // commanded again: how far the lip rose above where it let go (mm, 0 when
  // it never rose; -1 when the trial ended within the window with suction
  // still off: not measured, as after a successful trial's last set-down),
  // and seconds until suction was commanded again (-1: not within the window,
  // or the seal gave way under suction). Under eq. (2) the
  // state just after a let-go reads an open cup on a block's face, as just
  // before a pick: a cup that takes it for one rises little and sucks soon.
  double withdrawal_mm = 0.0;
  double suck_again_s = -1.0;
};
inline constexpr double kTakenAgainM = 0.005;
inline constexpr double kAfterLetGoS = 1.0;
std::vector<SetDownGeometry> set_down_geometry(const TrialRecord& record);

// ---- slots lost: what took a built block out of its slot ----
// The E class says a placed block was knocked out; this says by what. One
// entry per slot and tick on which a slot filled (filled_slots) on the tick
// before is no longer, with the block that filled it and the cause, tried in
// this order:
enum class SlotLossCause {
  kPickedUp,     // the cup holds that block now (picked off the structure)
  kSupportLost,  // the slot it rests on is not filled on this tick
  kHeldBlock,    // the cup carries another block, whose centre came within kSlotLossNearM of it
  kCup,          // the cup, holding nothing, came with its lip within kSlotLossNearM of its centre
  kOther,        // nothing came that near: a neighbour pushed it, or it slid out slowly
};
const char* to_string(SlotLossCause c);  // "picked_up", "support_lost", "held_block", "cup", "other"
// Near: centre to centre, in 3-D, over the kSlotLossLookBackS before the
// loss (a pushed block leaves the 40 mm capture some ticks after the touch).
// Two blocks side by side or stacked are 80 mm apart, a lip on a face 40.
inline constexpr double kSlotLossNearM = 0.100;
inline constexpr double kSlotLossLookBackS = 1.0;
struct SlotLoss {
  double time_s = 0.0;  // the first tick without the slot
  int slot = -1;
  int block = -1;       // the block that filled it on the tick before
  SlotLossCause cause = SlotLossCause::kOther;
  double nearest_mm = 0.0;  // nearest the block came, over the look-back: the held block's centre (kHeldBlock), else the nearer of it and the lip (0: neither seen)
  // How that nearest thing came at it, on the first tick it was that near,
  // from the lost block's centre: how high above it (80: a block resting on
  // it, 0: a block beside it, 40: a lip on its top face) and how far aside
  // (horizontally), and how it moved over that tick (mm/s): vertically
  // (negative: coming down) and horizontally. A block brought down onto what
  // stands shows as a height near 80 and a descent; one swept against it as a
  // height under 80 and a horizontal speed. All 0 when neither was seen.
  double nearest_above_mm = 0.0, nearest_aside_mm = 0.0;
  double nearest_vz_mm_s = 0.0, nearest_vxy_mm_s = 0.0;
};
std::vector<SlotLoss> slot_losses(const TrialRecord& record);

}  // namespace clap::tasks
