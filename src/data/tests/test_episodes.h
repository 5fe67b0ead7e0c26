// Hand-made episodes for the data tests: every field filled with values that
// identify their frame, so a test can tell exactly which frame went where.
#pragma once

#include <cstddef>

#include "clap/data/episode.h"

namespace clap::data::testing {

// T frames; qpos[t][j] = t + 0.1 j; images of w x h with pixel bytes derived
// from (t, cam); a pressure stream of `per_frame` samples a frame; `blocks`
// blocks of privileged state (row width 6 + 4 blocks).
Episode make_episode(std::size_t T, int w = 4, int h = 3, int per_frame = 10, int blocks = 1);

}  // namespace clap::data::testing
