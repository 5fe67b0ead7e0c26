// How closely does an inferred chunk follow the demonstration, joint by joint,
// in one phase of the task? At the phase's frames t of an episode, the chunk
// inferred at t moves joint j by p = a_j[step] - q_t[j]; the
// demonstration moved it by d = action_arm[t + step][j] - q_t[j]. The slope
// of the fit p = s d through the origin says whether the policy makes a
// joint's move: s near 1 follows the demonstration, s near 0 holds the joint
// still whatever the demonstration did. The cup tip, by forward kinematics of
// the predicted and the demonstrated targets at that step, says what the
// joints' errors add up to where it matters: joints that err against each
// other (the elbow and the wrist pitch) can leave the tip where it should be.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "clap/data/episode.h"
#include "clap/policy/policy.h"

namespace clap::policy {

// Carry: the cup holds (u_t = 0) and the recorded suction sucks from t
// through t + step. Approach: the cup holds nothing (u_t = 1), the suction is
// released from t through t + step, and a suck edge follows later in the
// episode (a pick is still to come). In reversed demonstrations (eq. 8) the
// wrist meets each block already turned to its yaw, so the approach is where
// a policy must read that yaw; the carry only turns the wrist back.
// Set-down: the one frame per let-go that is `step` steps before it, where the
// cup holds and sucks through t + step and releases at t + step + 1, so the
// step compared is where the demonstration lets the block go and the error
// across the move is the set-down's aim (the stride does not apply).
enum class TrackedPhase { kCarry, kApproach, kSetDown };
const char* to_string(TrackedPhase phase);
TrackedPhase tracked_phase_from_string(const std::string& name);  // throws std::invalid_argument

struct JointTracking {
  int frames = 0;
  // Sums over frames, per joint, of d^2, p^2, p d and (p - d)^2 (radians^2).
  std::array<double, kNumArmJoints> demonstrated_sq{}, predicted_sq{}, cross{}, error_sq{};
  // Sums over frames of the cup tip's squared demonstrated move from q_t, and
  // of its squared error, lateral (x, y) and vertical (z), at the step (m^2).
  // The lateral error splits into along the demonstrated move in the plane
  // (ahead of it or behind: the pace) and across it (the aim); a frame whose
  // demonstrated move in the plane is under kMinPlanarMoveM has no direction
  // to be ahead on, and its whole lateral error counts as across.
  static constexpr double kMinPlanarMoveM = 1e-3;
  double tip_move_sq = 0, tip_lateral_error_sq = 0, tip_vertical_error_sq = 0;
  double tip_along_error_sq = 0, tip_across_error_sq = 0;  // sum to tip_lateral_error_sq
  // Set-down only, per frame: the chunk's first released step (the chunk's
  // length where it never releases; the demonstration's is step + 1), and,
  // where it releases, the cup tip's lateral distance at its last sucked
  // target from the demonstration's let-go (m): the planned let-go, pace aside.
  std::vector<double> planned_release_step, planned_let_go_lateral_m;

  double slope(std::size_t joint) const;             // sum p d / sum d^2 (NaN without motion)
  double demonstrated_rms(std::size_t joint) const;  // radians
  double predicted_rms(std::size_t joint) const;
  double error_rms(std::size_t joint) const;
  double tip_move_rms() const;  // metres
  double tip_lateral_error_rms() const;
  double tip_vertical_error_rms() const;
  double tip_along_error_rms() const;
  double tip_across_error_rms() const;
};

// The phase's frames among t = 0, stride, 2 stride, ... of one episode
// whose `step` steps ahead stay in it (set-down: one frame per let-go).
// Throws std::invalid_argument for stride < 1 or step < 0.
std::vector<std::size_t> phase_frames(const data::Episode& episode, TrackedPhase phase, int step, int stride);

// Adds the phase's frames (phase_frames) of one episode.
// Throws std::invalid_argument for step outside [0, chunk) or stride < 1; the
// episode needs both cameras (observation_from_episode).
void add_joint_tracking(Policy& policy, const data::Episode& episode, TrackedPhase phase, int step,
                        int stride, JointTracking& tracking);

}  // namespace clap::policy
