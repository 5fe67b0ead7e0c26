#include "clap/policy/turn_reading.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "clap/policy/chunk_tracking.h"
#include "clap/policy/transforms.h"

namespace clap::policy {

double four_fold_turn(double from, double to) { return std::remainder(to - from, std::numbers::pi / 2); }

double TurnReading::slope() const {
  double cross = 0, truth_sq = 0;
  for (std::size_t i = 0; i < read.size(); ++i) cross += read[i] * truth[i], truth_sq += truth[i] * truth[i];
  return truth_sq > 0 ? cross / truth_sq : std::numeric_limits<double>::quiet_NaN();
}

double TurnReading::truth_rms() const {
  double sq = 0;
  for (const double t : truth) sq += t * t;
  return truth.empty() ? 0.0 : std::sqrt(sq / static_cast<double>(truth.size()));
}

std::vector<double> TurnReading::abs_errors() const {
  std::vector<double> out;
  out.reserve(read.size());
  for (std::size_t i = 0; i < read.size(); ++i) out.push_back(std::abs(four_fold_turn(truth[i], read[i])));
  return out;
}

void add_turn_reading(NativePolicy& policy, const data::Episode& episode, int stride, TurnReading& reading) {
  if (!policy.summary().model.object_yaw)
    throw std::invalid_argument("add_turn_reading: the model reads no yaw (train with --object-yaw 1)");
  if (episode.privileged_state.size() < episode.length())
    throw std::invalid_argument("add_turn_reading: the episode has no privileged state (simulator ground truth)");
  for (const auto t : phase_frames(episode, TrackedPhase::kCarry, 0, stride)) {
    // Row: cup tip xyz, pad x y yaw, per block x y z yaw (data/episode.h).
    const auto& row = episode.privileged_state[t];
    double nearest = std::numeric_limits<double>::infinity(), block_yaw = 0;
    for (std::size_t b = 6; b + 3 < row.size(); b += 4) {
      const double d = std::hypot(row[b] - row[0], row[b + 1] - row[1], row[b + 2] - row[2]);
      if (d < nearest) nearest = d, block_yaw = row[b + 3];
    }
    if (!std::isfinite(nearest)) continue;
    const float read = policy.keypoint_maps(observation_from_episode(episode, t)).held_turn;
    if (!std::isfinite(read)) continue;
    reading.read.push_back(read);
    reading.truth.push_back(four_fold_turn(block_yaw, row[5]));
  }
}

}  // namespace clap::policy
