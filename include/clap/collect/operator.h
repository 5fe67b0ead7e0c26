// The simulated stand-in for a person on a leader arm (Sec. III-D). It wraps
// the scripted expert's plan through the expert's perturbation seam
// (tasks::ExpertPerturbation) and adds what a person's hand adds:
//   - tremor: band-limited noise on the joint targets (first-order low-pass
//     of white noise, cut-off `tremor_hz`), in every phase;
//   - latency: the leader arm's reading reaches the follower `latency_ticks`
//     control periods late (a FIFO over the whole action, suction included);
//   - hunting near a target when demonstrating FORWARD: the last part of each
//     placement descent becomes a series of corrections around the release
//     pose (drift to a pose a few millimetres off, pause, correct, with the
//     error shrinking each time) until a drawn hunting time is spent, and the
//     block is finally set down with a small residual error;
//   - a contact offset for phase patches: the cup presses the top face
//     `contact_offset_m` from its centre (off-centre patches: until the rim
//     reaches the edge, half an edge minus the lip radius);
//   - a missed first press for recovery patches: the first press on each
//     block lands `miss_offset_m` from the contact point, in a drawn
//     direction, so the lip overhangs the edge and leaks; the expert then
//     lifts clear and re-presses (its own retry), and the operator lets the
//     re-press go straight back to the contact point.
//   - an approach that ends off for correction patches: the approach to each
//     block ends `hover_offset_m` from above its contact point, in a drawn
//     direction, and the descent moves back over the point on its way down
//     (after holding the cup still there for `hover_dwell_s`, when set);
//   - the same for one placement (`place_hover_offset_m`, for the
//     `place_correction_block`-th block the task places): the carry and the
//     hover end off the set-down point; the block is moved back over it at the
//     hover's height, held still a moment, and set straight down.
// Reverse disassembly needs no hunting: the structure was built exactly "by
// hand"; the operator only lifts blocks off and drops them on free poses.
//
// The hunting time's medians are a model input calibrated to the paper's
// measurement of its operator (14.6 s first block, 26.4 s second, forward):
// the dwell the analysis then measures checks the pipeline (recording, FK,
// eq. 8, tau_dwell), it is not an independent finding.
//
// Poses are changed by translating the expert's own tool pose (orientation
// kept) through a few damped least-squares steps on the Z1 Jacobian, so the
// operator never disagrees with the expert about the cup's orientation.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "clap/common/rng.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/tasks/expert.h"

namespace clap::sim {
class SimRobot;
}

namespace clap::collect {

struct OperatorConfig {
  // Hand.
  double tremor_rad = 0.0006;        // std of the joint-target tremor, each joint
  double tremor_hz = 4.0;            // band limit of the tremor (first-order low-pass)
  int latency_ticks = 2;             // leader-to-follower delay, control periods (67 ms)
  // Forward hunting near a target (Sec. III-D).
  bool hunt = false;                 // on for forward demonstrations of full tasks
  std::vector<double> hunt_median_s{14.6, 26.4};  // by placement index; the last repeats
  double hunt_log_sigma = 0.35;      // lognormal spread of the hunting time
  double hunt_error_m = 0.010;       // first correction's horizontal error
  double hunt_shrink = 0.75;         // each correction's error over the last one's
  double hunt_height_m = 0.008;      // hovering height above the set-down pose
  double correction_s_min = 0.4, correction_s_max = 1.2;  // one corrective move
  double pause_s_min = 0.4, pause_s_max = 2.0;            // stillness between moves
  double residual_error_m = 0.003;   // forward set-down error (std, each horizontal axis)
  // Phase patches: contact point on the top face, from its centre, in the block's frame.
  double contact_offset_m = 0.0;
  double contact_direction_rad = 0.0;  // direction of the offset in the block frame
  // Recovery patches: the first press's distance from the contact point (0 = no miss).
  double miss_offset_m = 0.0;
  // Correction patches: how far off the approach ends (0 = on the point).
  double hover_offset_m = 0.0;
  // Correction patches: how long the cup rests at that off hover before the
  // descent moves it back (0 = it moves back at once). A cup at rest beside a
  // block is where a learned policy plans its press below itself (clap aim-probe).
  double hover_dwell_s = 0.0;
  // Placement correction patches: how far off the hover over the slot ends
  // (0 = on the point), and for which block, counted in the order placed.
  double place_hover_offset_m = 0.0;
  int place_correction_block = 0;
  // The horizontal world offset each placement, counted in the order placed,
  // is carried and set down with, from the expert's set-down point; past the
  // list's end, none. The expert aims a block set on another at that block
  // as it stands, so a later placement follows it.
  std::vector<Vec3> set_down_offsets;
  std::uint64_t seed = 0;
};

// Half an edge minus the lip radius: the largest offset with the whole lip on
// the face ("until the rim reaches the edge", Sec. III-D).
double off_centre_limit_m(double lip_radius_m);

class HumanLikeOperator final : public tasks::ExpertPerturbation {
 public:
  // `robot` (block poses, tool geometry) must outlive the operator.
  HumanLikeOperator(const sim::SimRobot& robot, OperatorConfig config);

  void on_segment(tasks::ExpertSegment& segment, Rng& rng) override;
  void on_tick(robot::Action& action, tasks::ExpertPhase phase, Rng& rng) override;

  // Hunting drawn so far, seconds, by placement (for reports and tests).
  const std::vector<double>& hunting_s() const { return hunting_s_; }
  const OperatorConfig& config() const { return config_; }
  // The block (its scene index) whose placement is corrected, once the
  // expert's plan has reached it; -1 before, and without a correction.
  int place_corrected_block() const { return place_corrected_block_; }

 private:
  // A Cartesian offset of the tool over one segment: from `start` to `end`
  // (min-jerk in the tick fraction), or a keyframed schedule while hunting.
  struct Key {
    int tick;
    Vec3 offset;
  };
  Vec3 offset_at(int tick) const;
  robot::Action translate(const robot::Action& action, const Vec3& offset) const;

  const sim::SimRobot& robot_;
  OperatorConfig config_;
  Rng rng_;
  kinematics::ToolGeometry tool_;
  // Current segment.
  tasks::ExpertPhase phase_ = tasks::ExpertPhase::kApproach;
  int block_ = -1;
  int contact_block_ = -2;           // the block contact_ and residual_ were drawn for
  int tick_ = 0, ticks_ = 1;
  Vec3 start_, end_;
  std::vector<Key> keys_;            // non-empty while hunting
  // Across segments.
  Vec3 current_;                     // offset applied at the last tick
  Vec3 contact_;                     // world offset of the press from the face centre
  Vec3 miss_;                        // added to contact_ until the first retry lift
  bool retried_ = false;             // a retry lift has run: the next descent re-presses
  Vec3 hover_;                       // added to the approach's end until the descent
  Vec3 place_hover_;                 // added to the carry's end until the last descent
  Vec3 set_down_;                    // added from the carry to the retreat (set_down_offsets)
  int block_index_ = -1;             // blocks planned so far less one, in the order placed
  int place_corrected_block_ = -1;
  Vec3 residual_;                    // set-down error of the current placement
  int placements_ = 0;
  std::vector<double> hunting_s_;
  std::array<double, kNumArmJoints> tremor_{};
  std::deque<robot::Action> fifo_;
};

}  // namespace clap::collect
