// When does a policy switch the suction on, against the demonstrations?
// At every release -> suck edge of an episode's action_suction, and at each
// lead L = 0..max_lead frames before it, the chunk inferred at frame
// edge - L should first suck at step L. A Markov policy cannot time an onset
// that follows a stretch of frames which all look alike (the cup held still
// on the face): there its onset comes out flat in L.
//
// Where the chunk first sucks also says where it aims the press, whatever its
// pace: the cup tip at that step's target (forward kinematics) against the
// tip at the demonstration's target on the edge. Lateral, that is the press
// offset the chunk plans from L frames out.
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
  // landing_lateral_m[L], landing_vertical_m[L]: for the chunks inferred L
  // frames before an edge that suck within the chunk, the cup tip at the
  // first sucking step's target less the tip at the demonstration's target
  // on the edge: its distance in the plane, and its height (up positive).
  std::vector<std::vector<double>> landing_lateral_m, landing_vertical_m;
};

// Adds one episode's edges to `timing` (sized to max_lead + 1 on first use).
// The policy is not reset between frames: a sampling policy draws fresh noise
// for each, as it does closed loop, so the quartiles show its spread.
// Throws std::invalid_argument for a negative max_lead; the episode needs
// both cameras (observation_from_episode).
void add_suction_timing(Policy& policy, const data::Episode& episode, int max_lead,
                        SuctionTiming& timing);

}  // namespace clap::policy
