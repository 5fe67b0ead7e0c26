// How well does the encoder read the turn a held block still needs? At the
// carry frames of a simulated episode (chunk_tracking.h's phase, step 0), the
// turn the object tokens read for the block nearest the cup tip
// (KeypointMaps::held_turn) against the true one: the pad's yaw less the
// held block's, four-fold (every slot has the pad's yaw), from the
// episode's privileged state. Only models with object yaw read a turn.
#pragma once

#include <cstddef>
#include <vector>

#include "clap/data/episode.h"
#include "clap/policy/native_policy.h"

namespace clap::policy {

struct TurnReading {
  std::vector<double> read, truth;  // radians, one per frame, in -pi/4..pi/4

  std::size_t frames() const { return read.size(); }
  double slope() const;       // sum read * truth / sum truth^2 (NaN without any turn)
  double truth_rms() const;   // radians
  std::vector<double> abs_errors() const;  // |read - truth|, wrapped four-fold, radians
};

// The true four-fold turn from yaw `from` to yaw `to`: in -pi/4..pi/4.
double four_fold_turn(double from, double to);

// Adds the carry frames among t = 0, stride, ... of one episode. Throws
// std::invalid_argument when the model reads no yaw (ModelConfig::object_yaw),
// the episode has no privileged state, or stride < 1.
void add_turn_reading(NativePolicy& policy, const data::Episode& episode, int stride, TurnReading& reading);

}  // namespace clap::policy
