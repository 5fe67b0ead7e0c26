// Statistics of the paper's evaluation protocol (Sec. IV-A, IV-C): success
// rates, alignment error over successes, failure classes, and the two-sided
// Fisher exact test between variants over pooled trials.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace clap::eval {

// Failure classes of Sec. IV-D for a failed trial.
//   C: a block over a boundary or noticeably rotated   W: stacked in the wrong order
//   E: a placed block knocked out of position           N: finished empty-handed after a missed grasp
//   F: wandering without localising a target
inline constexpr const char* kFailureClasses = "CWENF";

// One trial as the report stores it (one JSON line each).
struct TrialResult {
  std::string method;        // e.g. "clap-full", "no-all", "expert"
  std::string regime;        // "single" or "multi"
  std::string task;          // "P1", "P2", "P4"
  std::string colours;       // "mono" or "poly"
  unsigned long long scene_seed = 0;
  bool success = false;
  double error_mm = 0.0;     // largest corner-pair distance (Sec. IV-A)
  char failure_class = '-';  // one of kFailureClasses, '-' on success
  int aborts = 0;
  int chunks = 0;
  int steps = 0;
  double sim_seconds = 0.0;
  // Suction onsets (tasks::press_geometry) and where the first one landed
  // relative to the nearest block's top face; empty when it never sucked.
  // best_press_lateral_mm: the onset nearest a face centre (does a retry
  // come back closer?).
  int presses = 0;
  std::optional<double> first_press_lateral_mm, first_press_height_mm, first_press_tilt_deg;
  std::optional<double> best_press_lateral_mm;
  // How the lip came to the first press (PressGeometry::lateral_speed_mm_s,
  // lateral_before_mm): on the move, or at rest off centre.
  std::optional<double> first_press_lateral_speed_mm_s, first_press_lateral_before_mm;
  // Where the applied targets put the lip at the first press
  // (PressGeometry::lateral_commanded_mm): aimed off, or kept off.
  std::optional<double> first_press_lateral_commanded_mm;
  // Presses whose geometry allows a seal (the whole lip on the face: lateral
  // within half the face less the lip radius; tilt under the cup's limit), how
  // many of them sealed, and the same for those that first rose the relift
  // clearance above the face (PressGeometry::rise_mm): a central press that
  // did not seal either drew the seeded failure or re-pressed a latched leak.
  int central_presses = 0, central_presses_sealed = 0;
  int central_presses_lifted = 0, central_presses_lifted_sealed = 0;
  int central_presses_pressed = 0;  // ... that pressed the face at all (PressGeometry::pressed)
  // Per central press, in order: the lowest the lip went and the lowest the
  // applied targets asked for while it sucked (PressGeometry::lowest_mm,
  // lowest_commanded_mm; mm above the face, negative into it).
  std::vector<double> central_press_lowest_mm, central_press_lowest_commanded_mm;
  // Per set-down under the release command, in order: the block's offset from
  // the nearest goal slot as it was let go (tasks::set_down_geometry), and how
  // many carried blocks were lost under suction instead.
  std::vector<double> set_down_lateral_mm, set_down_height_mm, set_down_yaw_deg;
  std::vector<double> set_down_radial_mm, set_down_tangential_mm;  // the lateral offset about the base
  std::vector<double> set_down_along_pad_mm, set_down_across_pad_mm;  // ... and in the pad's frame
  std::vector<int> set_down_slot;                                     // the nearest slot's index
  std::vector<double> set_down_grasp_yaw_deg;  // ... and the yaw it had when picked up
  // ... and what the carry turned it, signed: its yaw, and its azimuth about the base
  std::vector<double> set_down_carry_turn_deg, set_down_carry_azimuth_deg;
  // ... and how soon the cup took the block again where it lay (seconds; -1:
  // it did not; SetDownGeometry::taken_again_s)
  std::vector<double> set_down_taken_again_s;
  // ... and, in the second after the let-go, how far the lip rose before
  // suction came back (-1: the trial ended first), and how soon it came back
  // (-1: not within the second; SetDownGeometry::withdrawal_mm, suck_again_s)
  std::vector<double> set_down_withdrawal_mm, set_down_suck_again_s;
  int drops = 0;
  // Goal slots the judge counts filled (tasks::filled_slots: a block within
  // kSlotCaptureM of its slot, on a filled support, not held), out of `slots`:
  // once the scene has settled, and the most at any tick. How far a failed P2
  // or P4 trial got. slots = 0: a trial written before these were recorded.
  int slots = 0, slots_filled = 0, slots_filled_most = 0;
  // What took a built block out of its slot, once per loss, in time order
  // (tasks::slot_losses; tasks::to_string(SlotLossCause)): the E class by cause.
  // Per loss, as the set-downs: when (simulated s), which slot, and how near
  // the held block's centre (held_block) or the lip came (mm).
  std::vector<std::string> slots_lost;
  std::vector<double> slots_lost_s;
  std::vector<int> slots_lost_slot;
  std::vector<double> slots_lost_nearest_mm;
  // ... and how it came (SlotLoss::nearest_above_mm, nearest_aside_mm,
  // nearest_vz_mm_s, nearest_vxy_mm_s): onto the block or against it, coming
  // down or sweeping across. Empty in trials written before they were recorded.
  std::vector<double> slots_lost_above_mm, slots_lost_aside_mm;
  std::vector<double> slots_lost_vz_mm_s, slots_lost_vxy_mm_s;
};

// The paper reports alignment error only at or above this success rate (Table I).
inline constexpr double kMinSuccessRateForError = 0.25;

struct SettingSummary {
  int trials = 0;
  int successes = 0;
  double success_rate = 0.0;            // in [0, 1]
  std::optional<double> error_mm_mean;  // over successes; empty below 25 % SR
  std::optional<double> error_mm_std;   // population std over successes
  std::map<char, int> failures;         // class -> count
  int aborts = 0;
};

SettingSummary summarise(const std::vector<TrialResult>& trials);

// Two-sided Fisher exact test on the 2x2 table (successes / failures of A and
// B): the sum of the probabilities of every table with the same margins that
// is no more likely than the observed one. Throws std::invalid_argument on
// counts outside [0, n].
double fisher_exact_two_sided(int successes_a, int trials_a, int successes_b, int trials_b);

}  // namespace clap::eval
