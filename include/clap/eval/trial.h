// One evaluation trial in simulation (Sec. IV-A): a scene, a policy behind
// the chunk executor (eq. 9), the MuJoCo arm, and the judge.
//
// The trial ends when the structure is complete and the arm has withdrawn
// (every goal slot occupied, nothing held, the cup released and clear above
// the structure), when the time budget runs out, or on a robot fault. Then
// the scene is left alone for 5 s (Sec. IV-A: "the structure stands 5 s")
// and judged.
#pragma once

#include <functional>
#include <vector>

#include "clap/eval/statistics.h"
#include "clap/policy/policy.h"
#include "clap/runtime/chunk_executor.h"
#include "clap/sim/scene_spec.h"
#include "clap/sim/sim_config.h"
#include "clap/tasks/judge.h"

namespace clap::sim {
class SimRobot;
}

namespace clap::eval {

struct TrialOptions {
  runtime::ExecutorConfig executor;  // abort on/off, N, executed horizon
  double max_seconds = 0.0;          // 0: the task's default budget (trial_budget_s)
  sim::SimConfig sim;                // image size, cup, circuit
  std::uint64_t sim_seed = 0;        // seal failures and sensor noise
};

// Per-task default time budget: generous against the scripted expert's pace.
double trial_budget_s(sim::Task task);

// One 30 Hz tick of the pressure trace (Fig. 3b) and of the run.
struct TraceSample {
  double time_s = 0.0;
  double voltage_v = 0.0;
  ContactRegime regime = ContactRegime::kUnknown;
  SuctionCode command = SuctionCode::kRelease;
  bool aborted_here = false;  // the executor aborted a chunk after this step
};

struct TrialOutcome {
  TrialResult result;
  tasks::Verdict verdict;
  tasks::TrialRecord record;
  runtime::RunStats stats;
  std::vector<TraceSample> trace;
  // Steps from the first unheld-under-suck step to the first action of the
  // next chunk, one entry per abort (the reaction figure of issue #6).
  std::vector<int> abort_reaction_steps;
};

// Called after every executed step (and during nothing else) with the robot,
// e.g. to render video frames.
using TrialFrameHook = std::function<void(const sim::SimRobot& robot, const TraceSample& tick)>;

// Gives the policy for a trial once its robot exists: a learned policy
// ignores the robot; the scripted expert reads its privileged state.
using PolicyProvider = std::function<policy::Policy&(const sim::SimRobot& robot)>;

// Runs one trial. Never throws in the loop; throws std::invalid_argument for
// a bad scene.
TrialOutcome run_trial(const PolicyProvider& policy, const sim::SceneSpec& scene,
                       const TrialOptions& options, const TrialFrameHook& on_frame = {});
TrialOutcome run_trial(policy::Policy& policy, const sim::SceneSpec& scene,
                       const TrialOptions& options, const TrialFrameHook& on_frame = {});

// True when every goal slot holds a block (any block in mono, block i in
// poly), nothing is held, the cup is released and clear above the structure.
bool structure_complete_and_withdrawn(const sim::SimRobot& robot);

}  // namespace clap::eval
