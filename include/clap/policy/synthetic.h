// Synthetic demonstrations for tests and benchmarks (no simulator needed):
// the joints move linearly, the suction command switches to "suck" at the
// midpoint and the cup seals two frames later (u_t drops to 0); the head
// image shows a bar whose length encodes the phase, the wrist image turns
// dark once sealed. Privileged labels are filled so the pretrained-encoder
// mode can run. Deterministic in `seed`.
#pragma once

#include <cstdint>

#include "clap/data/episode.h"

namespace clap::policy {

data::Episode synthetic_episode(std::uint64_t seed, int T = 40, int size = 32,
                                data::SegmentKind segment = data::SegmentKind::kFull);

}  // namespace clap::policy
