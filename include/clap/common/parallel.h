// Independent jobs run side by side on a few threads: the stages of a study
// or a takeover round that share nothing (one task's collection and
// another's, one setting's trials and another's), so that a machine with N
// cores does N at a time.
#pragma once

#include <functional>
#include <vector>

namespace clap {

// Runs every job, at most `workers` at a time (workers < 1 counts as 1),
// starting them in the given order, and returns when all have ended. With
// one worker the jobs run one after another on the calling thread. A job
// that throws does not stop the others already running, but no job is
// started after one has thrown; the first exception (in job order) is then
// rethrown. Jobs must not share unguarded state.
void run_in_parallel(const std::vector<std::function<void()>>& jobs, int workers);

}  // namespace clap
