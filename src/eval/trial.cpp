#include "clap/eval/trial.h"

#include <algorithm>
#include <cmath>

#include "clap/sim/sim_robot.h"
#include "clap/tasks/task_layout.h"
#include "clap/tasks/trial.h"

namespace clap::eval {

double trial_budget_s(sim::Task task) {
  switch (task) {
    case sim::Task::kP1: return 30.0;
    case sim::Task::kP2: return 50.0;
    case sim::Task::kP4: return 95.0;
  }
  return 60.0;
}

namespace {
double distance(const Vec3& a, const Vec3& b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}
}  // namespace

bool structure_complete_and_withdrawn(const sim::SimRobot& robot) {
  if (robot.held_block() >= 0 || robot.last_applied().suction == SuctionCode::kSuck) return false;
  const sim::SceneSpec& scene = robot.scene();
  const std::vector<Pose> goals = tasks::goal_poses(scene);
  const std::vector<Pose> blocks = robot.block_poses();
  double top = 0.0;
  for (size_t slot = 0; slot < goals.size(); ++slot) {
    bool occupied = false;
    for (size_t b = 0; b < blocks.size(); ++b) {
      if (scene.colours == sim::Colours::kPoly && b != slot) continue;
      if (distance(blocks[b].position, goals[slot].position) < tasks::kSlotCaptureM) occupied = true;
    }
    if (!occupied) return false;
    top = std::max(top, goals[slot].position.z + tasks::kHalfEdgeM);
  }
  return robot.tool_pose().position.z > top + 0.03;
}

TrialOutcome run_trial(policy::Policy& policy, const sim::SceneSpec& scene,
                       const TrialOptions& options, const TrialFrameHook& on_frame) {
  return run_trial([&](const sim::SimRobot&) -> policy::Policy& { return policy; }, scene, options,
                   on_frame);
}

TrialOutcome run_trial(const PolicyProvider& provider, const sim::SceneSpec& scene,
                       const TrialOptions& options, const TrialFrameHook& on_frame) {
  sim::SimConfig sim_config = options.sim;
  sim_config.seed = options.sim_seed;
  sim::SimRobot robot(scene, sim_config);
  robot.reset();
  policy::Policy& policy = provider(robot);
  policy.reset();

  TrialOutcome out;
  out.record.scene = scene;
  const double budget = options.max_seconds > 0 ? options.max_seconds : trial_budget_s(scene.task);

  runtime::ChunkExecutor executor(policy, robot, options.executor);
  executor.set_step_callback([&](const robot::Action& applied, const robot::Observation& after) {
    out.record.steps.push_back(tasks::record_step(robot, applied, after.contact.regime));
    TraceSample tick{robot.time_s(), after.contact.voltage_v, after.contact.regime,
                     applied.suction, false};
    out.trace.push_back(tick);
    if (on_frame) on_frame(robot, tick);
  });

  robot::Observation observation = robot.observe();
  int pending_abort_start = -1;  // global step index where the unheld run began
  while (robot.time_s() < budget) {
    const int steps_before = static_cast<int>(out.record.steps.size());
    const runtime::ChunkReport report = executor.run_chunk(observation);
    out.stats.add(report);
    if (pending_abort_start >= 0) {
      // The first action of this chunk was executed at index steps_before.
      out.abort_reaction_steps.push_back(steps_before + 1 - pending_abort_start);
      pending_abort_start = -1;
    }
    if (report.end == runtime::ChunkEnd::kRobotFault ||
        report.end == runtime::ChunkEnd::kPolicyFault)
      break;
    if (report.end == runtime::ChunkEnd::kAborted) {
      if (!out.trace.empty()) out.trace.back().aborted_here = true;
      pending_abort_start = steps_before + report.unheld_run_start;
    }
    if (structure_complete_and_withdrawn(robot)) break;
  }

  out.record.withdrawn = robot.block_poses();
  robot.settle(tasks::kSettleSeconds);
  out.record.settled = robot.block_poses();
  out.record.sim_seconds = robot.time_s();
  const int settled_held = robot.held_block();
  out.verdict = tasks::judge_structure(scene, out.record.withdrawn, out.record.settled);
  const tasks::FailureClass failure = tasks::classify_failure(out.record, out.verdict);

  TrialResult& r = out.result;
  const policy::PolicyInfo info = policy.info();
  r.method = info.variant.empty() ? info.name : info.variant;
  r.task = sim::to_string(scene.task);
  r.colours = sim::to_string(scene.colours);
  r.scene_seed = scene.seed;
  r.success = out.verdict.success;
  r.error_mm = out.verdict.error_mm;
  r.failure_class = out.verdict.success ? '-' : tasks::to_string(failure)[0];
  r.aborts = out.stats.aborts;
  r.chunks = out.stats.chunks;
  r.steps = out.stats.steps;
  r.sim_seconds = out.record.sim_seconds;
  r.slots = static_cast<int>(tasks::goal_poses(scene).size());
  r.slots_filled = static_cast<int>(tasks::filled_slots(scene, out.record.settled, settled_held).size());
  for (const tasks::TrialStep& step : out.record.steps)
    r.slots_filled_most = std::max(
        r.slots_filled_most, static_cast<int>(tasks::filled_slots(scene, step.blocks, step.held_block).size()));
  r.slots_filled_most = std::max(r.slots_filled_most, r.slots_filled);
  for (const tasks::SlotLoss& loss : tasks::slot_losses(out.record)) {
    r.slots_lost.emplace_back(tasks::to_string(loss.cause));
    r.slots_lost_s.push_back(loss.time_s);
    r.slots_lost_slot.push_back(loss.slot);
    r.slots_lost_nearest_mm.push_back(loss.nearest_mm);
    r.slots_lost_above_mm.push_back(loss.nearest_above_mm);
    r.slots_lost_aside_mm.push_back(loss.nearest_aside_mm);
    r.slots_lost_vz_mm_s.push_back(loss.nearest_vz_mm_s);
    r.slots_lost_vxy_mm_s.push_back(loss.nearest_vxy_mm_s);
  }
  const std::vector<tasks::PressGeometry> presses = tasks::press_geometry(out.record);
  r.presses = static_cast<int>(presses.size());
  if (!presses.empty()) {
    r.first_press_lateral_mm = presses.front().lateral_mm;
    r.first_press_height_mm = presses.front().height_mm;
    r.first_press_tilt_deg = presses.front().tilt_deg;
    r.first_press_lateral_speed_mm_s = presses.front().lateral_speed_mm_s;
    r.first_press_lateral_before_mm = presses.front().lateral_before_mm;
    r.first_press_lateral_commanded_mm = presses.front().lateral_commanded_mm;
    r.best_press_lateral_mm =
        std::min_element(presses.begin(), presses.end(), [](const auto& a, const auto& b) {
          return a.lateral_mm < b.lateral_mm;
        })->lateral_mm;
  }
  const auto& cup = options.sim.cup;
  const double lateral_room_mm = 1000.0 * (sim::kBlockEdgeM / 2 - cup.lip_radius_m);
  for (const tasks::PressGeometry& p : presses) {
    if (p.lateral_mm > lateral_room_mm || p.tilt_deg >= cup.seal_max_tilt_deg) continue;
    const bool lifted = p.rise_mm >= 1000.0 * cup.relift_clearance_m;
    r.central_presses += 1;
    r.central_presses_sealed += p.sealed;
    r.central_presses_lifted += lifted;
    r.central_presses_lifted_sealed += lifted && p.sealed;
    r.central_presses_pressed += p.pressed;
    r.central_press_lowest_mm.push_back(p.lowest_mm);
    r.central_press_lowest_commanded_mm.push_back(p.lowest_commanded_mm);
  }
  for (const tasks::SetDownGeometry& s : tasks::set_down_geometry(out.record)) {
    if (!s.released) {
      r.drops += 1;
      continue;
    }
    r.set_down_lateral_mm.push_back(s.lateral_mm);
    r.set_down_radial_mm.push_back(s.radial_mm);
    r.set_down_tangential_mm.push_back(s.tangential_mm);
    r.set_down_along_pad_mm.push_back(s.along_pad_mm);
    r.set_down_across_pad_mm.push_back(s.across_pad_mm);
    r.set_down_slot.push_back(s.slot);
    r.set_down_height_mm.push_back(s.height_mm);
    r.set_down_yaw_deg.push_back(s.yaw_deg);
    r.set_down_grasp_yaw_deg.push_back(s.grasp_yaw_deg);
    r.set_down_carry_turn_deg.push_back(s.carry_turn_deg);
    r.set_down_carry_azimuth_deg.push_back(s.carry_azimuth_deg);
    r.set_down_taken_again_s.push_back(s.taken_again_s);
    r.set_down_withdrawal_mm.push_back(s.withdrawal_mm);
    r.set_down_suck_again_s.push_back(s.suck_again_s);
  }
  return out;
}

}  // namespace clap::eval
