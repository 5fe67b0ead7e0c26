// Offline conversions of recorded episodes: time reversal (eq. 8) and
// temporal subsampling to training frames.
//
// Reversal. A disassembly recorded as q_0 .. q_T becomes
//   q~_t = q_{T-t},   a_arm_t = q~_{t+1}   (eq. 8; the last frame, t = T,
//                                           holds its own pose as target)
// Images, privileged state, time stamps and the raw pressure stream reverse
// with it; times are re-mapped x' = t_first + t_last - x so they run forward
// on the same clock (the 300 Hz stream stays aligned with the frames).
//
// Seal timing. The suction channel is reused as recorded (a grasp and a release
// are each other's time reverse), but its *timing* is not time-symmetric:
// forward, the line reads sealed d_seal frames after "suck" comes into force
// (the press reaching the face, then the line's rise) and unsealed d_vent
// frames after "release". Reversed naively, a sealed run would start d_vent
// frames before the suck command that should have produced it, and suck would
// stay on d_seal frames past the seal's end. The rule, per sealed run [a, b]
// of the reversed regime (a = first sealed frame, b = last):
//   - the regime (and u_t = 1 - h_t, eq. 2) stays as recorded: it is the
//     measurement, and it matches the frames (the block moves with the cup
//     exactly while sealed);
//   - suction_command (the code in force) is "suck" exactly on
//     [a - d_seal, b - d_vent], so the regime lags the command as forward
//     execution shows it: sealed d_seal frames after suck, unsealed d_vent
//     frames after release. A run from frame 0 (held before the episode) gets
//     suck from frame 0; a run to the last frame keeps suck to the end;
//   - action_suction_t = suction_command_{t+1} (the code executed at t is the
//     one in force at t+1); the last frame holds its own.
// Suck runs that never sealed (a missed grasp) are reversed as recorded.
// d_seal and d_vent are measured on the recording itself (median over its
// edges; measure_seal_timing) and fall back to the config when it has none.
// The reversed episode shows the same delays, so reversing twice gives every
// field back exactly.
#pragma once

#include <cstddef>

#include "clap/data/episode.h"

namespace clap::data {

struct ReversalConfig {
  bool rederive_seal_timing = true;  // false: plain eq. (8) on every field
  int default_seal_delay_frames = 2; // used when the recording shows no suck->sealed edge
  int default_vent_delay_frames = 0; // used when it shows no release->unsealed edge
};

// Seal and vent delays seen in a recording, in frames (medians over edges),
// or -1 where it has no such edge.
struct SealTiming {
  int seal_delay_frames = -1;
  int vent_delay_frames = -1;
};
SealTiming measure_seal_timing(const Episode& episode);

// eq. (8) with the seal-timing rule above. Marks meta.reversed (toggles it:
// reversing a reversed episode gives back a forward-time one). Throws
// std::invalid_argument for an empty or inconsistent episode.
Episode reverse_episode(const Episode& episode, const ReversalConfig& config = {});

// Keeps frames 0, stride, 2 stride, ... of every per-frame field and image.
// The arm action becomes the pose of the next kept frame (absolute next-joint
// target at the training rate; the last holds its own), the suction action the
// code in force at the next kept frame. The raw pressure stream is kept whole.
// stride >= 1, else std::invalid_argument.
Episode subsample_episode(const Episode& episode, int stride);

// Number of frames subsample_episode keeps: ceil(length / stride).
constexpr std::size_t subsampled_length(std::size_t length, int stride) {
  return stride <= 0 ? 0 : (length + std::size_t(stride) - 1) / std::size_t(stride);
}

}  // namespace clap::data
