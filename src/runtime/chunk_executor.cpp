#include "clap/runtime/chunk_executor.h"

#include <algorithm>
#include <chrono>

namespace clap::runtime {

std::string_view to_string(ChunkEnd end) {
  switch (end) {
    case ChunkEnd::kCompleted: return "completed";
    case ChunkEnd::kAborted: return "aborted";
    case ChunkEnd::kRobotFault: return "robot-fault";
    case ChunkEnd::kPolicyFault: return "policy-fault";
  }
  return "?";
}

ChunkExecutor::ChunkExecutor(policy::Policy& policy, robot::Robot& robot, ExecutorConfig config)
    : policy_(policy), robot_(robot), config_(config) {
  if (config_.executed_steps < 1) throw std::invalid_argument("executed_steps must be >= 1");
  if (config_.abort_after_steps < 1) throw std::invalid_argument("abort_after_steps must be >= 1");
}

ChunkReport ChunkExecutor::run_chunk(robot::Observation& observation) {
  ChunkReport report;
  const auto t0 = std::chrono::steady_clock::now();
  policy::ActionChunk chunk;
  try {
    chunk = policy_.infer(observation);
  } catch (const std::exception& e) {
    // The loop never throws: a remote policy (openpi bridge) can fail at any
    // time, and the caller decides whether to stop or retry.
    report.end = ChunkEnd::kPolicyFault;
    report.error = e.what();
    return report;
  }
  report.inference_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  const int horizon = std::min<int>(config_.executed_steps, static_cast<int>(chunk.actions.size()));
  AbortMonitor monitor(config_.abort_after_steps);
  for (int k = 1; k <= horizon; ++k) {
    const robot::StepResult result = robot_.step(chunk.actions[k - 1]);
    if (result.status == robot::StepStatus::kClipped) ++report.clipped_steps;
    observation = robot_.observe();
    report.steps_executed = k;
    if (on_step_) on_step_(result.applied, observation);
    if (result.status == robot::StepStatus::kFault) {
      report.end = ChunkEnd::kRobotFault;
      return report;
    }
    // eq. (9): judged on the command actually executed and the reading that followed it.
    const bool reached = monitor.update(result.applied.suction, observation.contact.regime);
    if (monitor.consecutive() == 1) report.unheld_run_start = k;
    if (monitor.consecutive() == 0) report.unheld_run_start = 0;
    if (config_.abort_enabled && reached) {
      report.end = ChunkEnd::kAborted;
      return report;
    }
  }
  report.end = ChunkEnd::kCompleted;
  return report;
}

void RunStats::add(const ChunkReport& r) {
  ++chunks;
  steps += r.steps_executed;
  if (r.end == ChunkEnd::kAborted) ++aborts;
  inference_ms_total += r.inference_ms;
  inference_ms_max = std::max(inference_ms_max, r.inference_ms);
}

}  // namespace clap::runtime
