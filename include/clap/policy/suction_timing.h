// When does a policy switch the suction on, against the demonstrations?
// At every release -> suck edge of an episode's action_suction, and at each
// lead L = 0..max_lead frames before it, the chunk inferred at frame
// edge - L should first suck at step L. A Markov policy cannot time an onset
// that follows a stretch of frames which all look alike (the cup held still
// on the face): there its onset comes out flat in L.
#pragma once

#include <vector>

#include "clap/data/episode.h"
#include "clap/policy/policy.h"

namespace clap::policy {

struct SuctionTiming {
  int edges = 0;
  // first_suck_step[L]: per edge with edge >= L, the first step of the chunk
  // inferred L frames before it that sucks (the chunk's length when none does).
  std::vector<std::vector<double>> first_suck_step;
};

// Adds one episode's edges to `timing` (sized to max_lead + 1 on first use).
// The policy is not reset between frames: a sampling policy draws fresh noise
// for each, as it does closed loop, so the quartiles show its spread.
// Throws std::invalid_argument for a negative max_lead; the episode needs
// both cameras (observation_from_episode).
void add_suction_timing(Policy& policy, const data::Episode& episode, int max_lead,
                        SuctionTiming& timing);

}  // namespace clap::policy
