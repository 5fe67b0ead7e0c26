// One demonstration in memory: what the recorder captures at 30 Hz from the
// Observation stream, plus the raw 300 Hz pressure stream. data::write_episode
// / read_episode map it to one HDF5 file in the ALOHA/ACT layout
// (FACTS §5) with CLAP's extra fields.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "clap/common/types.h"

namespace clap::data {

// How an episode was recorded (Sec. III-D).
enum class Direction : std::uint8_t { kForward, kReverse };
// kFull: a whole task; kPick / kPlace: a phase patch.
enum class SegmentKind : std::uint8_t { kFull, kPick, kPlace };
// Where the cup met the top face in a phase patch.
enum class ContactPlacement : std::uint8_t { kCentred, kOffCentre };

struct EpisodeMeta {
  std::string task;           // "P1", "P2", "P4"
  std::string instruction;    // same for both colour settings, never a colour
  Direction direction = Direction::kForward;
  SegmentKind segment = SegmentKind::kFull;
  ContactPlacement placement = ContactPlacement::kCentred;
  std::uint64_t seed = 0;     // scene seed
  std::string colours;        // "mono" or "poly"
  bool sim = true;
  bool reversed = false;      // true once eq. (8) has been applied offline
  std::string software_version;
  // The "fovea" camera's zoom (sim/fovea.h) when the episode has one, else 0:
  // the window it shows is a function of the frame's joints and this.
  double fovea_zoom = 0.0;
};

// A sequence of same-sized RGB frames: frames.size() == T * height * width * 3.
struct ImageSequence {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> frames;
  std::size_t size() const {
    return width * height == 0 ? 0 : frames.size() / (std::size_t(width) * height * 3);
  }
};

// The raw pressure stream as the board sent it (up to 300 Hz).
struct PressureStream {
  std::vector<std::int64_t> t_us;   // board time mapped to the episode clock, microseconds
  std::vector<float> voltage_v;     // decoded board signal
  std::vector<std::uint8_t> regime; // clap_regime wire values
};

// A reverse-direction recording that has not been through eq. (8) is the
// disassembly as recorded (kept for analyses), not a training episode.
inline bool is_training_episode(const EpisodeMeta& meta) {
  return !(meta.direction == Direction::kReverse && !meta.reversed);
}

// Per-frame fields are all length T (frames at 30 Hz).
struct Episode {
  EpisodeMeta meta;
  std::vector<double> time_s;                        // T
  std::vector<JointVector> qpos;                     // T, measured joints
  std::vector<JointVector> action_arm;               // T, absolute next-joint targets (eq. 8)
  std::vector<std::uint8_t> action_suction;          // T, driver code executed {1, 2}
  std::vector<std::uint8_t> suction_command;         // T, command in force at the frame
  std::vector<std::uint8_t> contact_regime;          // T, decoded c_t (wire values)
  std::vector<float> u;                              // T, u_t = 1 - h_t (eq. 2)
  std::map<std::string, ImageSequence> images;       // camera name -> T frames
  PressureStream pressure;
  // Simulation only (empty for real recordings): per-frame ground truth for
  // analyses and for pretraining an image encoder on privileged labels.
  // Row t: cup tip xyz (m), then the pad x, y, yaw, then per block x, y, z, yaw.
  std::vector<std::vector<float>> privileged_state;  // T x (3 + 3 + 4 * blocks)

  std::size_t length() const { return qpos.size(); }
};

}  // namespace clap::data
