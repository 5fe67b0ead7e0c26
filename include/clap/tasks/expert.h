// The scripted expert: an IK-based pick-and-place operator that implements
// policy::Policy. It is the simulated stand-in for a person who can see: it
// reads block poses from the simulator (privileged state), but it learns
// whether a grasp sealed only from the Observation's decoded pressure
// (eq. 1), as the policy would, and retries a press that did not seal (lift,
// re-approach, press again) or a block lost in transit.
//
// Output: chunks of policy::kChunkSize absolute joint targets at 30 Hz built
// from minimum-jerk segments (approach above, descend, press + suck, wait for
// the seal, lift, transport, hover, descend, release, retreat, home). Paths
// are interpolated in cylindrical coordinates about the base (radius,
// azimuth, height) with the cup yaw measured from the azimuth, and every tick
// is solved by inverse kinematics seeded with the previous tick, so the cup
// stays top-down and the path stays inside the reachable regions.
//
// Yaw: the cup is axisymmetric, so a block is picked at the arm's natural yaw;
// at the goal the cup turns by the residual of the block's yaw to the pad's
// modulo the block's four-fold symmetry (|residual| <= 45 deg, Sec. IV-A). The
// P4 pad's two-fold symmetry needs no choice: the slots follow the pad's long
// axis (task_layout.h).
//
// It starts from where the arm is: a block already held when it starts
// (assembly; an arm handed over mid-task) is carried on to its slot, if it is
// the one the order serves first, and the blocks already built
// (ExpertConfig::built) stay as they stand.
//
// Timing is closed-loop on the observation clock: infer() drops the actions
// the executor has run since the last chunk (from obs.time_s), so it works
// with any executed horizon (25 of 50, or all 50).
//
// The seam for a "human-like operator": every segment passes through
// ExpertPerturbation::on_segment before it is solved (change its end pose,
// duration, add a dwell), and every tick through on_tick (tremor, latency);
// phase() and plan() expose where the expert is and what it will do.
#pragma once

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "clap/common/rng.h"
#include "clap/policy/policy.h"
#include "clap/sim/scene_spec.h"
#include "clap/tasks/judge.h"
#include "clap/tasks/task_layout.h"

namespace clap::sim {
class SimRobot;
}

namespace clap::tasks {

enum class ExpertPhase {
  kApproach,      // empty cup to above the block
  kDescend,       // down to the top face
  kPress,         // press with suction on
  kWaitSeal,      // hold the press until the pressure reads sealed (gate)
  kRetryLift,     // suction released, cup lifted clear of the face to re-press
  kLift,          // sealed: lift the block
  kTransport,     // carry it to above its goal (via detours around tall stacks)
  kHover,         // above the goal; the placement is corrected from the block's pose (gate)
  kPlaceDescend,  // lower it onto its support
  kRelease,       // suction released, wait for the vacuum to break
  kRetreat,       // cup up and clear
  kHome,          // back to the home pose after the last block
  kDone,          // finished: hold still
};
const char* to_string(ExpertPhase phase);

// A waypoint of the cup in cylindrical coordinates about the arm's base.
struct CupWaypoint {
  double r = 0.3;         // m, horizontal distance of the lip centre from the base axis
  double azimuth = 0.0;   // rad, atan2(y, x)
  double z = 0.2;         // m, lip centre height
  double yaw_offset = 0;  // rad, cup yaw minus azimuth (the wrist's own turn)
  Vec3 position() const;
  double yaw() const { return azimuth + yaw_offset; }
  static CupWaypoint at(double x, double y, double z, double yaw);
};

// One minimum-jerk segment of the plan.
struct ExpertSegment {
  ExpertPhase phase = ExpertPhase::kApproach;
  int block = -1;                 // the block this segment serves
  CupWaypoint from, to;           // Cartesian segments; unused for joint-space ones
  bool joint_space = false;       // true: interpolate q_from -> q_to (kHome)
  JointVector q_to{};
  int ticks = 1;                  // duration in control periods (1/30 s)
  SuctionCode suction = SuctionCode::kRelease;
  bool gate = false;              // the plan stops here until infer() decides what follows
};

// What a human-like operator may change; the default changes nothing.
class ExpertPerturbation {
 public:
  virtual ~ExpertPerturbation() = default;
  // Before a segment is solved: move its end point, stretch it, etc.
  virtual void on_segment(ExpertSegment& /*segment*/, Rng& /*rng*/) {}
  // Every tick's action after IK (e.g. tremor on the joint targets).
  virtual void on_tick(robot::Action& /*action*/, ExpertPhase /*phase*/, Rng& /*rng*/) {}
};

enum class ExpertMode {
  kAssemble,     // build the task's structure in stacking order
  kDisassemble,  // take a built structure apart in strict reverse order onto free table poses
};

struct ExpertConfig {
  ExpertMode mode = ExpertMode::kAssemble;
  double speed_m_s = 0.25;            // cruise speed of the cup (sets segment durations)
  double min_segment_s = 0.4;         // no segment shorter than this
  double press_depth_m = 0.004;       // commanded lip target below the top face
  double wait_seal_s = 0.35;          // press time before the seal is checked
  // Time on the face after the release command before retreating. The line
  // vents within a control tick (sim_config.h: 6 ms), so 0.1 s is ample. Longer
  // is not harmless: a disassembly's release, reversed (eq. 8), is a stretch of
  // identical frames before the grasp's suck edge, which no Markov policy can
  // time (clap policy suction-timing; docs/results.md).
  double release_s = 0.1;
  int max_grasp_attempts = 5;         // presses per block before giving up
  double detour_clearance_m = 0.115;   // carried paths stay this far (xy) from two-block stacks
  // Disassembly: turn the wrist before each pick by what the block's yaw
  // must turn to reach its table target (modulo 90 deg), so that the carry
  // turns it back and lets the block go with the wrist unturned. Reversed
  // (eq. 8), each demonstration meets its block with the wrist unturned and
  // makes the turn on the way to the slot, where the held block and the slot
  // are both in view, as the assembling expert does. Off, the reversed
  // approach makes the turn, by the block's yaw read against a slot far away
  // (clap policy joint-tracking).
  bool disassembly_turns_at_pick = true;
  // How well the expert sees where things are (assembly): 0 sees the
  // simulator's poses exactly. Otherwise each block, and the goal layout
  // (the pad), is seen this far off (m, a Gaussian per horizontal axis),
  // fixed for the trial and drawn from the seed and the scene's: a perception
  // that is off by a constant, as a learned encoder is. It asks how precisely
  // a policy must see to succeed (docs/results.md). The held block's offset
  // in the cup is read through the same error, so a pick off centre by it is
  // not corrected at the place.
  double perception_error_m = 0.0;
  // Assembly: first-layer slots with a side neighbour (P4's) are aimed this
  // far apart (m), each moved away from the other by half, and the blocks
  // stacked on them follow. P4's slots touch, so a flush set-down that errs
  // towards the block beside lands on its edge and pushes it out (the E
  // class). A gap gives that error room but costs an alignment error of its
  // size and half of it off each end's 10 mm clearance to the pad's edge:
  // measured, it trades the knock-downs for overhangs (docs/results.md;
  // side_approach_m does better). 0: flush, as the slots are.
  double side_gap_m = 0.0;
  // Assembly: a block whose first-layer slot has a block standing beside it
  // (P4's second) comes down this far (m) outside its slot, away from that
  // block, and is moved in at the hover, its bottom kPlaceHoverM over the
  // pad: an inward error then meets the standing block's side low down
  // instead of landing on its top edge on the way down. Not the second
  // layer: a block standing on a block is pushed off by the move in
  // (docs/results.md). Disassembly: such a block leaves its slot the same
  // way backwards (up to the hover height, out by this much, then up), so
  // that the reversed demonstration (eq. 8) approaches as the assembly does.
  // 0: straight down and up.
  double side_approach_m = 0.0;
  // Assembly, for an arm handed over mid-task (Recording::kTakeoverPatch,
  // kPlaceTakeoverPatch): the first move stays at the cup's own height
  // instead of rising to the transit height first, so the correction is the
  // move itself, not a climb and a second descent. The first approach moves
  // over its block no lower than kHoverAboveTopM over the face; a block
  // already held when the expert starts is carried over its slot with its
  // bottom no lower than kPlaceHoverM over the support.
  bool first_move_at_cup_height = false;
  // Assembly from a partly built structure (an arm handed over mid-task):
  // the blocks already standing in their slots (tasks::filled_slots), in
  // the order they were stacked. The expert leaves them where they are,
  // aligns the blocks it stacks on them to their actual poses, and fills the
  // other slots. Each slot's support must be built before it; in a
  // polychromatic scene block i stands in slot i.
  std::vector<FilledSlot> built;
  // Assembly of a monochromatic scene, where any block fits any slot: serve
  // this block first (after `built`) and fill the slots in the order the
  // blocks are served (the others keep their stacking order). -1: the first
  // block not built. For a takeover patch, whose policy chose a block.
  // Refused for polychromatic scenes, where each block has its slot.
  int first_block = -1;
  // The same for the slot the first block fills: any slot not built whose
  // support is (without `built`, a first-layer slot; P4 has two); the others
  // follow in stacking order. -1: the first slot not built.
  int first_slot = -1;
  std::uint64_t seed = 0;             // disassembly targets and perturbations
};

class ScriptedExpert final : public policy::Policy {
 public:
  // `robot` is read for privileged state (block poses, tool pose) and must
  // outlive the expert. `perturbation` may be null.
  ScriptedExpert(const sim::SimRobot& robot, ExpertConfig config = {},
                 std::shared_ptr<ExpertPerturbation> perturbation = nullptr);
  ~ScriptedExpert() override;

  policy::PolicyInfo info() const override;
  void reset() override;
  policy::ActionChunk infer(const robot::Observation& observation) override;

  bool done() const { return phase() == ExpertPhase::kDone; }
  bool gave_up() const { return gave_up_; }    // a block could not be grasped
  ExpertPhase phase() const;                   // phase of the next action to run
  // Phase of action i of the chunk the last infer() returned (i past the plan:
  // the phase the hold belongs to).
  ExpertPhase chunk_phase(int i) const;
  int current_block() const;                   // block being served, -1 when none
  int grasp_attempts() const { return attempts_total_; }
  // The planned segments not yet fully executed (front = running now).
  std::vector<ExpertSegment> plan() const;
  // ExpertConfig::perception_error_m's draw for this trial: how far off it
  // sees each block, and the goal layout (zero when exact).
  const std::vector<Vec3>& block_perception_errors() const { return block_errors_; }
  Vec3 goal_perception_error() const { return goal_error_; }
  // Disassembly targets chosen so far (block index -> table pose).
  const std::vector<Pose>& disassembly_targets() const { return table_targets_; }

 private:
  struct Tick {
    robot::Action action;
    ExpertPhase phase;
    int block;
    int segment_id;
  };

  void start_block(int block, const JointVector& q_now);
  void plan_pick(int block, const CupWaypoint& from, bool first_attempt);
  void plan_after_seal(int block);
  void plan_place(int block, const robot::Observation& obs);
  void plan_next_or_home(const JointVector& q_now);
  void push(ExpertSegment segment);
  void solve_segment(const ExpertSegment& segment, int id);
  void refill();
  CupWaypoint last_waypoint() const;
  Pose goal_of(int block) const;
  Pose seen_block_pose(int block) const;  // the block's pose through perception_error_m
  // ExpertConfig::side_approach_m for `block` at first-layer slot `slot`:
  // the horizontal step from `at` away from a block standing in the slot
  // beside; zero when the slot has none beside, is not on the pad, or the
  // setting is 0.
  Vec3 side_approach_offset(int block, int slot, const Vec3& at) const;
  std::vector<int> order() const;
  std::vector<int> slot_order() const;    // the goal slots in the order they are filled (assembly)
  int slot_of(int block) const;           // the goal slot a block fills (assembly)
  double seg_ticks(const CupWaypoint& a, const CupWaypoint& b) const;

  const sim::SimRobot& robot_;
  ExpertConfig config_;
  std::shared_ptr<ExpertPerturbation> perturbation_;
  Rng rng_;

  std::deque<ExpertSegment> pending_;  // planned, not yet solved into ticks
  std::deque<Tick> ticks_;             // solved, not yet executed; front = next
  std::vector<ExpertSegment> segments_;  // by id, for plan()
  int next_segment_id_ = 0;
  JointVector last_q_{};               // IK seed: the last solved target
  CupWaypoint last_wp_;
  bool carry_from_handover_ = false;   // the expert started with a block held
  SuctionCode last_suction_ = SuctionCode::kRelease;
  double chunk_start_time_ = -1.0;
  int order_pos_ = 0;
  int attempts_ = 0;
  int attempts_total_ = 0;
  bool gave_up_ = false;
  bool finished_ = false;
  std::vector<Pose> table_targets_;
  std::vector<Vec3> block_errors_;  // perception_error_m's draw per block
  Vec3 goal_error_;                 // and for the goal layout
};

}  // namespace clap::tasks
