// The policy contract: observation in, chunk of actions out. The native
// libtorch model (policy::NativePolicy), the openpi pi0.5 bridge and the
// scripted expert all implement it; runtime::ChunkExecutor wraps one.
// Nothing here includes torch.
#pragma once

#include <string>
#include <vector>

#include "clap/robot/robot.h"

namespace clap::policy {

inline constexpr int kChunkSize = 50;     // K, predicted per inference (Sec. III-C)
inline constexpr int kExecutedSteps = 25; // first K/2 executed (0.83 s at 30 Hz)

// Which meaning the state's suction field u_t carries (eq. 2).
enum class StateSemantics {
  kPressure,  // u_t = 1 - h_t from the decoded pressure (CLAP)
  kCommand,   // u_t = the issued suction command (baselines)
};

struct ActionChunk {
  std::vector<robot::Action> actions;  // K actions, absolute joint targets + code
  double inference_ms = 0.0;
};

struct PolicyInfo {
  std::string name;       // e.g. "clap-full", "expert"
  std::string variant;    // e.g. "full", "no-fusion"; empty where not applicable
  StateSemantics semantics = StateSemantics::kPressure;
  int chunk_size = kChunkSize;
};

class Policy {
 public:
  virtual ~Policy() = default;
  virtual PolicyInfo info() const = 0;
  // Starts a new episode (clears any internal context).
  virtual void reset() {}
  virtual ActionChunk infer(const robot::Observation& observation) = 0;
};

// u_t for a given semantics (eq. 2).
inline double state_suction_field(const robot::Observation& obs, StateSemantics s) {
  return s == StateSemantics::kPressure ? u_from_regime(obs.contact.regime)
                                        : u_from_command(obs.suction_command);
}

}  // namespace clap::policy
