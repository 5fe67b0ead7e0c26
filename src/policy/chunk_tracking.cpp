#include "clap/policy/chunk_tracking.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/policy/transforms.h"

namespace clap::policy {

namespace {
double rms(double sum_sq, int n) { return n > 0 ? std::sqrt(sum_sq / n) : 0.0; }
}  // namespace

const char* to_string(TrackedPhase phase) {
  switch (phase) {
    case TrackedPhase::kCarry: return "carry";
    case TrackedPhase::kApproach: return "approach";
    case TrackedPhase::kSetDown: return "set-down";
  }
  return "?";
}

TrackedPhase tracked_phase_from_string(const std::string& name) {
  if (name == "carry") return TrackedPhase::kCarry;
  if (name == "approach") return TrackedPhase::kApproach;
  if (name == "set-down") return TrackedPhase::kSetDown;
  throw std::invalid_argument("unknown phase '" + name + "' (carry, approach or set-down)");
}

double JointTracking::slope(std::size_t joint) const {
  return demonstrated_sq.at(joint) > 0 ? cross.at(joint) / demonstrated_sq.at(joint)
                                       : std::numeric_limits<double>::quiet_NaN();
}
double JointTracking::demonstrated_rms(std::size_t joint) const { return rms(demonstrated_sq.at(joint), frames); }
double JointTracking::predicted_rms(std::size_t joint) const { return rms(predicted_sq.at(joint), frames); }
double JointTracking::error_rms(std::size_t joint) const { return rms(error_sq.at(joint), frames); }
double JointTracking::tip_move_rms() const { return rms(tip_move_sq, frames); }
double JointTracking::tip_lateral_error_rms() const { return rms(tip_lateral_error_sq, frames); }
double JointTracking::tip_vertical_error_rms() const { return rms(tip_vertical_error_sq, frames); }
double JointTracking::tip_along_error_rms() const { return rms(tip_along_error_sq, frames); }
double JointTracking::tip_across_error_rms() const { return rms(tip_across_error_sq, frames); }

std::vector<std::size_t> phase_frames(const data::Episode& episode, TrackedPhase phase, int step, int stride) {
  if (step < 0) throw std::invalid_argument("phase_frames: step must be >= 0");
  if (stride < 1) throw std::invalid_argument("phase_frames: stride must be >= 1");
  constexpr auto kSuck = static_cast<std::uint8_t>(SuctionCode::kSuck);
  const bool carry = phase == TrackedPhase::kCarry;
  const auto k = static_cast<std::size_t>(step);
  const auto& codes = episode.action_suction;
  if (phase == TrackedPhase::kSetDown) {
    std::vector<std::size_t> frames;
    for (std::size_t r = k + 1; r < codes.size() && r < episode.length(); ++r) {
      if (codes[r] == kSuck || codes[r - 1] != kSuck) continue;  // r: the first released frame
      const std::size_t t = r - 1 - k;
      bool carried = t < episode.u.size() && episode.u[t] == 0.0f;
      for (std::size_t i = t; i < r && carried; ++i) carried = codes[i] == kSuck;
      if (carried) frames.push_back(t);
    }
    return frames;
  }
  // last_edge: the last release -> suck edge (picks come before it).
  std::size_t last_edge = 0;
  for (std::size_t i = 1; i < codes.size(); ++i)
    if (codes[i] == kSuck && codes[i - 1] != kSuck) last_edge = i;
  std::vector<std::size_t> frames;
  for (std::size_t t = 0; t + k < episode.length() && t + k < codes.size(); t += static_cast<std::size_t>(stride)) {
    if (t >= episode.u.size() || episode.u[t] != (carry ? 0.0f : 1.0f)) continue;  // u_t = 1 - h_t (eq. 2)
    if (!carry && t + k >= last_edge) continue;
    bool in_phase = true;
    for (std::size_t i = t; i <= t + k && in_phase; ++i) in_phase = (codes[i] == kSuck) == carry;
    if (in_phase) frames.push_back(t);
  }
  return frames;
}

void add_joint_tracking(Policy& policy, const data::Episode& episode, TrackedPhase phase, int step,
                        int stride, JointTracking& tracking) {
  if (step < 0 || step >= policy.info().chunk_size)
    throw std::invalid_argument("add_joint_tracking: step must be in [0, chunk)");
  if (stride < 1) throw std::invalid_argument("add_joint_tracking: stride must be >= 1");
  const auto k = static_cast<std::size_t>(step);
  for (const auto t : phase_frames(episode, phase, step, stride)) {
    const ActionChunk chunk = policy.infer(observation_from_episode(episode, t));
    const auto& q = episode.qpos[t];
    for (std::size_t j = 0; j < q.size(); ++j) {
      const double p = chunk.actions.at(k).q_target[j] - q[j];
      const double d = episode.action_arm[t + k][j] - q[j];
      tracking.demonstrated_sq[j] += d * d;
      tracking.predicted_sq[j] += p * p;
      tracking.cross[j] += p * d;
      tracking.error_sq[j] += (p - d) * (p - d);
    }
    const auto tip = [](const JointVector& joints) {
      return kinematics::forward_kinematics(joints, kinematics::Frame::kTool).position;
    };
    const auto now = tip(q), predicted = tip(chunk.actions.at(k).q_target), demonstrated = tip(episode.action_arm[t + k]);
    const double mx = demonstrated.x - now.x, my = demonstrated.y - now.y, mz = demonstrated.z - now.z;
    const double ex = predicted.x - demonstrated.x, ey = predicted.y - demonstrated.y, ez = predicted.z - demonstrated.z;
    tracking.tip_move_sq += mx * mx + my * my + mz * mz;
    tracking.tip_lateral_error_sq += ex * ex + ey * ey;
    tracking.tip_vertical_error_sq += ez * ez;
    const double planar_move = std::hypot(mx, my);
    const double along = planar_move < JointTracking::kMinPlanarMoveM ? 0.0 : (ex * mx + ey * my) / planar_move;
    tracking.tip_along_error_sq += along * along;
    tracking.tip_across_error_sq += std::max(0.0, ex * ex + ey * ey - along * along);  // rounding can go below 0
    if (phase == TrackedPhase::kSetDown) {
      const auto& actions = chunk.actions;
      std::size_t release = 0;
      while (release < actions.size() && actions[release].suction == SuctionCode::kSuck) ++release;
      tracking.planned_release_step.push_back(static_cast<double>(release));
      if (release < actions.size()) {
        const auto let_go = tip(actions[release > 0 ? release - 1 : 0].q_target);
        tracking.planned_let_go_lateral_m.push_back(std::hypot(let_go.x - demonstrated.x, let_go.y - demonstrated.y));
      }
    }
    ++tracking.frames;
  }
}

}  // namespace clap::policy
