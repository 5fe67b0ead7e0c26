#include "clap/runtime/chunk_executor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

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

TargetSmoother::TargetSmoother(double time_constant_s, double dt_s)
    : alpha_(time_constant_s > 0 ? 1.0 - std::exp(-dt_s / time_constant_s) : 1.0) {
  if (!(time_constant_s >= 0) || !(dt_s > 0))
    throw std::invalid_argument("TargetSmoother: time constant must be >= 0 and dt > 0");
}

void TargetSmoother::reset(const JointVector& q) {
  stage1_ = stage2_ = q;
  started_ = true;
}

JointVector TargetSmoother::filter(const JointVector& target) {
  if (!started_) reset(target);
  for (std::size_t j = 0; j < target.size(); ++j) {
    stage1_[j] += alpha_ * (target[j] - stage1_[j]);
    stage2_[j] += alpha_ * (stage1_[j] - stage2_[j]);
  }
  return stage2_;
}

int executed_horizon(const policy::ActionChunk& chunk, const ExecutorConfig& config) {
  const int size = static_cast<int>(chunk.actions.size());
  const int horizon = std::min<int>(config.executed_steps, size);
  const auto& a = chunk.actions;
  const auto changes_at = [&](int k) { return a[std::size_t(k) - 1].suction != a[std::size_t(k) - 2].suction; };
  for (int k = 2; k <= horizon; ++k)  // k: 1-based step
    if (changes_at(k)) {
      const bool cut = config.contact_steps > 0 && config.contact_steps < horizon && k > config.contact_steps;
      return cut ? config.contact_steps : horizon;
    }
  for (int k = std::max(horizon + 1, 2); k <= std::min(config.release_steps, size); ++k)
    if (changes_at(k)) return a[std::size_t(k) - 1].suction == SuctionCode::kRelease ? k : horizon;
  return horizon;
}

ChunkExecutor::ChunkExecutor(policy::Policy& policy, robot::Robot& robot, ExecutorConfig config)
    : policy_(policy), robot_(robot), config_(config),
      smoother_(config.target_smoothing_s, 1.0 / kControlHz) {
  if (config_.executed_steps < 1) throw std::invalid_argument("executed_steps must be >= 1");
  if (config_.abort_after_steps < 1) throw std::invalid_argument("abort_after_steps must be >= 1");
  if (config_.contact_steps < 0) throw std::invalid_argument("contact_steps must be >= 0");
  if (config_.release_steps < 0) throw std::invalid_argument("release_steps must be >= 0");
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

  const int horizon = executed_horizon(chunk, config_);
  AbortMonitor monitor(config_.abort_after_steps);
  if (config_.target_smoothing_s > 0 && !smoother_.started()) smoother_.reset(observation.q);
  for (int k = 1; k <= horizon; ++k) {
    robot::Action action = chunk.actions[k - 1];
    if (config_.target_smoothing_s > 0) action.q_target = smoother_.filter(action.q_target);
    const robot::StepResult result = robot_.step(action);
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
