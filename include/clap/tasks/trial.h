// One closed-loop run of the scripted expert in the simulator, judged.
// The expert needs the SimRobot itself (privileged block poses), so this
// runner owns the robot; eval::run_trial is the runner for learned policies.
//
// Loop: observe -> expert.infer -> execute the first `executed_steps` actions
// (30 Hz) -> ... until the expert is done (home reached) or the budget ends;
// then the arm's withdrawal poses are taken, the scene settles 5 s
// (kSettleSeconds, Sec. IV-A) and the judge decides.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "clap/sim/scene_spec.h"
#include "clap/sim/sim_config.h"
#include "clap/tasks/expert.h"
#include "clap/tasks/judge.h"

namespace clap::sim {
class SimRobot;
}

namespace clap::tasks {

struct ExpertTrialOptions {
  ExpertConfig expert;
  sim::SimConfig sim;                 // image size 0 unless observations need images
  int executed_steps = policy::kExecutedSteps;  // per chunk, as the runtime executes
  double max_seconds = 0.0;           // 0: 25 s a block + 10 s
  std::shared_ptr<ExpertPerturbation> perturbation;
};

// One 30 Hz tick of the run (the pressure-regime trace).
struct ExpertTick {
  double time_s = 0.0;
  SuctionCode command = SuctionCode::kRelease;
  ContactRegime regime = ContactRegime::kUnknown;
  double voltage_v = 0.0;
  int held_block = -1;
  ExpertPhase phase = ExpertPhase::kApproach;
};

struct ExpertTrialOutcome {
  TrialRecord record;
  Verdict verdict;                 // assembly: the judge; disassembly: see below
  FailureClass failure = FailureClass::kNone;
  std::vector<ExpertTick> trace;
  bool expert_finished = false;
  bool expert_gave_up = false;
  int grasp_attempts = 0;
  // How far off the expert saw each block and the goal layout
  // (ExpertConfig::perception_error_m).
  std::vector<Vec3> block_perception_errors;
  Vec3 goal_perception_error;
  // Disassembly: every block upright on the table at its chosen target
  // (within 15 mm and 10 deg) and none left on the pad.
  bool disassembled = false;
};

using ExpertFrameHook = std::function<void(const sim::SimRobot&, const ExpertTick&)>;

// The judge's record of the control tick `robot` has just run with `applied`
// (both trial runners record through this): block and lip poses, where the
// applied targets put the lip, command, decoded regime, held block and
// whether the cup presses a face with at least the cup model's press force.
TrialStep record_step(const sim::SimRobot& robot, const robot::Action& applied,
                      ContactRegime regime);

// Throws std::invalid_argument for an invalid scene (sim::validate_scene).
ExpertTrialOutcome run_expert_trial(const sim::SceneSpec& scene, const ExpertTrialOptions& options,
                                    const ExpertFrameHook& on_frame = {});

}  // namespace clap::tasks
