#include "clap/tasks/trial.h"

#include <algorithm>
#include <cmath>

#include "clap/sim/sim_robot.h"
#include "clap/kinematics/z1_kinematics.h"
#include "geometry.h"

namespace clap::tasks {

TrialStep record_step(const sim::SimRobot& robot, const robot::Action& applied,
                      ContactRegime regime) {
  TrialStep step;
  step.time_s = robot.time_s();
  step.blocks = robot.block_poses();
  step.tool = robot.tool_pose();
  step.commanded_tool = kinematics::to_pose(
      kinematics::forward_kinematics(applied.q_target, kinematics::Frame::kTool, robot.config().tool));
  step.suction = applied.suction;
  step.regime = regime;
  step.held_block = robot.held_block();
  step.pressed = robot.press_force() >= robot.config().cup.press_force_n;
  return step;
}

ExpertTrialOutcome run_expert_trial(const sim::SceneSpec& scene, const ExpertTrialOptions& options,
                                    const ExpertFrameHook& on_frame) {
  sim::validate_scene(scene);
  sim::SimRobot robot(scene, options.sim);
  robot.reset();
  ScriptedExpert expert(robot, options.expert, options.perturbation);

  ExpertTrialOutcome out;
  out.record.scene = scene;
  const double budget = options.max_seconds > 0
                            ? options.max_seconds
                            : 25.0 * static_cast<double>(scene.blocks.size()) + 10.0;
  const int executed = std::clamp(options.executed_steps, 1, policy::kChunkSize);

  robot::Observation obs = robot.observe();
  while (robot.time_s() < budget && !expert.done()) {
    const policy::ActionChunk chunk = expert.infer(obs);
    bool fault = false;
    for (int i = 0; i < executed; ++i) {
      const ExpertPhase phase = expert.chunk_phase(i);
      const robot::StepResult res = robot.step(chunk.actions[static_cast<std::size_t>(i)]);
      const robot::ContactReading reading = robot.contact_reading();
      out.record.steps.push_back(record_step(robot, res.applied, reading.regime));
      const ExpertTick tick{robot.time_s(), res.applied.suction, reading.regime,
                            reading.voltage_v, robot.held_block(), phase};
      out.trace.push_back(tick);
      if (on_frame) on_frame(robot, tick);
      if (res.status == robot::StepStatus::kFault) {
        fault = true;
        break;
      }
    }
    obs = robot.observe();
    if (fault) break;
  }
  out.expert_finished = expert.done();
  out.expert_gave_up = expert.gave_up();
  out.grasp_attempts = expert.grasp_attempts();
  out.block_perception_errors = expert.block_perception_errors();
  out.goal_perception_error = expert.goal_perception_error();

  out.record.withdrawn = robot.block_poses();
  robot.settle(kSettleSeconds);
  out.record.settled = robot.block_poses();
  out.record.sim_seconds = robot.time_s();

  if (options.expert.mode == ExpertMode::kAssemble) {
    out.verdict = judge_structure(scene, out.record.withdrawn, out.record.settled);
    out.failure = classify_failure(out.record, out.verdict);
  } else {
    bool ok = true;
    const auto& targets = expert.disassembly_targets();
    for (std::size_t i = 0; i < out.record.settled.size(); ++i) {
      const Pose& p = out.record.settled[i];
      ok = ok && geom::dist(p.position, targets[i].position) < 0.015 &&
           std::fabs(symmetric_yaw_residual(yaw_of(p), yaw_of(targets[i]), 4)) < kRotatedRad &&
           tilt_of(p) < kRotatedRad;
    }
    out.disassembled = ok;
    out.verdict.success = ok;
    out.verdict.reason = ok ? "" : "a block is not at its table target";
    out.failure = ok ? FailureClass::kNone : FailureClass::kF;
  }
  return out;
}

}  // namespace clap::tasks
