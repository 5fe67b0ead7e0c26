// Executes action chunks on a robot with the paper's real-time abort
// (Sec. III-C, eq. 9). This is the only place the abort rule lives.
//
// A policy predicts K = 50 actions; the executor runs the first K/2 = 25 at
// 30 Hz (0.83 s open loop) and then asks for a new chunk. With abort on,
//   d_k = number of consecutive steps up to k on which the cup holds nothing
//         (h = 0, or the pressure state is unknown) while the EXECUTED
//         suction command is "suck";
//   k*  = min{ k <= K/2 : d_k = N },  N = 4,
// execution stops after step k*, a fresh observation is taken and a new
// chunk inferred. If no such k exists the half-chunk runs in full.
//
// The executor drives robot::Robot only, so the same code runs the simulated
// and the real arm. Nothing here throws inside the loop; faults are reported
// as ChunkEnd::kRobotFault, and a policy that throws as ChunkEnd::kPolicyFault.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "clap/policy/policy.h"
#include "clap/robot/robot.h"

namespace clap::runtime {

// The joint-target low-pass every evaluation runs with (ExecutorConfig::
// target_smoothing_s), and so every run that must reach the states an
// evaluation reaches. Measured (docs/results.md): with it the learned
// checkpoints carry and set down blocks, without it a fresh seal tears off
// on the lift; the scripted expert scores the same with and without it.
inline constexpr double kDefaultTargetSmoothingS = 0.05;

struct ExecutorConfig {
  int executed_steps = policy::kExecutedSteps;  // K/2: steps run open loop before re-inferring
  bool abort_enabled = true;                    // false for `no-interrupt` and `no-feedback`
  int abort_after_steps = 4;                    // N of eq. (9): 0.13 s at 30 Hz
  // Time constant (s) of a critically damped low-pass (two first-order
  // stages) on the joint targets between policy and robot; 0 = off, the
  // targets go to the arm as predicted. A predicted chunk can step its
  // targets, and a stiff position servo turns a step into an acceleration
  // spike that can tear a fresh seal off a block on the lift; the filter
  // keeps velocity continuous, never overshoots, and settles on the target.
  // The suction command is not filtered.
  double target_smoothing_s = 0.0;
  // Re-plan near contact (0 = off, the paper's executor). A chunk whose
  // suction command changes at step j of its executed steps, with
  // j > contact_steps, runs only contact_steps steps before re-inferring, so
  // the last approach to a press or a set-down is planned from closer; once
  // the change is within contact_steps steps the chunk runs as usual, through
  // it. The policy's aim worsens with every step run open loop, and
  // re-inferring everywhere stalls the arm (docs/results.md, run TO).
  int contact_steps = 0;
  // Run through a planned release (0 = off, the paper's executor). A chunk
  // whose suction command changes nowhere in its executed steps but goes
  // from suck to release at step j after them, j <= release_steps, runs
  // through step j before re-inferring. With few executed steps a policy
  // re-planned every third of a second may keep its release a little later
  // in every chunk and never let go (docs/results.md, run DC at 10 executed
  // steps: 21 of 40 P1 trials sealed a block and never set it down).
  int release_steps = 0;
};

// The steps of `chunk` to run before re-inferring under `config`: its
// executed steps; contact_steps when the chunk's suction command changes
// after that within them (ExecutorConfig::contact_steps); through a release
// planned past them within release_steps (ExecutorConfig::release_steps).
int executed_horizon(const policy::ActionChunk& chunk, const ExecutorConfig& config);

// The filter above, per joint, at the control rate. Starts at reset(q) (the
// executor passes the measured joints), or else at the first target.
class TargetSmoother {
 public:
  TargetSmoother(double time_constant_s, double dt_s);
  void reset(const JointVector& q);
  JointVector filter(const JointVector& target);
  bool started() const { return started_; }

 private:
  double alpha_;
  bool started_ = false;
  JointVector stage1_{}, stage2_{};
};

// eq. (9)'s counter, as a value type so it can be tested on exact sequences.
class AbortMonitor {
 public:
  explicit AbortMonitor(int n) : n_(n) {}
  void reset() { consecutive_ = 0; }
  // Feeds the step just executed; returns true when d_k reaches N.
  bool update(SuctionCode executed, ContactRegime regime) {
    const bool unheld_under_suck = executed == SuctionCode::kSuck && !is_held(regime);
    consecutive_ = unheld_under_suck ? consecutive_ + 1 : 0;
    return consecutive_ >= n_;
  }
  int consecutive() const { return consecutive_; }

 private:
  int n_;
  int consecutive_ = 0;
};

// kPolicyFault: infer() threw (e.g. a remote policy server died); nothing of
// the chunk was executed and ChunkReport::error says why.
enum class ChunkEnd { kCompleted, kAborted, kRobotFault, kPolicyFault };
std::string_view to_string(ChunkEnd end);

// What happened to one chunk, for logs and the reaction-time figures.
struct ChunkReport {
  int steps_executed = 0;
  ChunkEnd end = ChunkEnd::kCompleted;
  double inference_ms = 0.0;
  int clipped_steps = 0;
  // Step index (1-based within the chunk) at which the current run of
  // unheld-under-suck steps began; 0 if none. With an abort it is k* - N + 1.
  int unheld_run_start = 0;
  std::string error;  // kPolicyFault: the policy's message
};

// Called after every executed step with the action applied and the
// observation that followed it (the recorder and the judge's trace hook here).
using StepCallback =
    std::function<void(const robot::Action& applied, const robot::Observation& after)>;

class ChunkExecutor {
 public:
  ChunkExecutor(policy::Policy& policy, robot::Robot& robot, ExecutorConfig config);

  // Observes, infers one chunk and executes it (with abort). `observation`
  // is the fresh observation to infer from; on return it holds the latest
  // observation, ready for the next call.
  ChunkReport run_chunk(robot::Observation& observation);

  void set_step_callback(StepCallback cb) { on_step_ = std::move(cb); }
  const ExecutorConfig& config() const { return config_; }

 private:
  policy::Policy& policy_;
  robot::Robot& robot_;
  ExecutorConfig config_;
  StepCallback on_step_;
  TargetSmoother smoother_;
};

// Totals over an episode of chunks.
struct RunStats {
  int chunks = 0;
  int aborts = 0;
  int steps = 0;
  double inference_ms_total = 0.0;
  double inference_ms_max = 0.0;
  void add(const ChunkReport& r);
};

}  // namespace clap::runtime
