// The data transforms between episodes / observations and model inputs, in
// mirrored pairs saved with the weights so training and inference build one
// chain (openpi's habit): quantile normalisation, the instruction tokenizer,
// the image resize, the state of eq. (2) and the chunk targets of eq. (8).
// Nothing here includes torch.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "clap/data/episode.h"
#include "clap/policy/config.h"
#include "clap/robot/robot.h"

namespace clap::policy {

// pi0.5's per-dimension quantile normalisation:
//   y = (x - q01) / (q99 - q01 + 1e-6) * 2 - 1,   x = (y + 1) / 2 * (q99 - q01 + 1e-6) + q01.
class QuantileNormalizer {
 public:
  QuantileNormalizer() = default;
  // Fits q01 / q99 per dimension over `rows` (each of size `dim`), linear
  // interpolation between order statistics. Throws on no rows or bad sizes.
  static QuantileNormalizer fit(const std::vector<float>& rows, int dim);
  // From given quantiles; throws std::invalid_argument when their sizes differ.
  static QuantileNormalizer from_quantiles(std::vector<float> q01, std::vector<float> q99);
  int dim() const { return static_cast<int>(q01_.size()); }
  void normalize(float* x) const;    // in place, dim() values
  void unnormalize(float* y) const;  // in place, dim() values
  const std::vector<float>& q01() const { return q01_; }
  const std::vector<float>& q99() const { return q99_; }
  nlohmann::json to_json() const;
  static QuantileNormalizer from_json(const nlohmann::json& j);

 private:
  std::vector<float> q01_, q99_;
};

// A word tokenizer over the task instructions: lower-cased runs of letters
// and digits; id 0 = padding, 1 = unknown word; the vocabulary is built from
// the training instructions and saved in the checkpoint.
class WordTokenizer {
 public:
  static WordTokenizer build(const std::vector<std::string>& texts);
  int vocab_size() const { return static_cast<int>(words_.size()) + 2; }
  // Exactly `max_tokens` ids (padded with 0); mask 1 for real tokens.
  std::vector<std::int64_t> encode(const std::string& text, int max_tokens,
                                   std::vector<std::uint8_t>* mask = nullptr) const;
  nlohmann::json to_json() const;
  static WordTokenizer from_json(const nlohmann::json& j);

 private:
  std::vector<std::string> words_;  // sorted; id = index + 2
};

// Box-filter resize of an RGB image to size x size (the same for training
// frames and live observations). Throws on an empty image.
std::vector<std::uint8_t> resize_rgb(const std::uint8_t* rgb, int width, int height, int size);

// eq. (2): s_t = [q_t, u_t].
std::array<float, kStateDim> make_state(const JointVector& q, double u);

// The cup's pose at joints q (kinematics::forward_kinematics, the default
// suction tool): the lip centre relative to kToolStateCentreM over
// kToolStateScaleM, then the cup axis (a unit vector). A fixed affine map, not
// a fitted normaliser: 1 mm is 0.01, the same everywhere in the workspace.
inline constexpr std::array<double, 3> kToolStateCentreM = {0.4, 0.0, 0.1};
inline constexpr double kToolStateScaleM = 0.1;
std::array<float, kToolStateDim> tool_state(const JointVector& q);

// ModelConfig::true_object_offsets from one privileged_labels row (below):
// the pad, then four blocks (privileged_labels' order), each from the cup tip
// in the arm's base frame. The pad: dx, dy, the azimuth about the base axis
// less the tip's (radians) and the radius less the tip's. A block: 1 when
// present, dx, dy, dz, the azimuth and the radius the same way; an absent
// block is all zeros. Lengths are in kToolStateScaleM (1 mm is 0.01).
// Throws std::invalid_argument when the row is not kPrivilegedLabelDim long
// or the cup tip or pad is not finite.
std::array<float, kObjectOffsetDim> true_object_offsets(const std::vector<float>& labels);

// ModelConfig::true_goal_slots from one ground-truth row (data::Episode::
// privileged_state's layout: cup tip xyz, pad x, y, yaw, then x, y, z, yaw a
// block). The task is the row's block count (1 P1, 2 P2, 4 P4). For each of
// the task's slots in stacking order (tasks::goal_slots), 5 values: 1, then 1
// when a block fills it (its centre within kGoalSlotFilledLateralM across and
// kGoalSlotFilledVerticalM up or down, so a block carried over it at the
// expert's hover does not), then the slot's centre from the cup tip, dx, dy,
// dz in kToolStateScaleM. A slot on a block sits on the block nearest its
// support's centre within half an edge, as the expert aims at the block that
// is there (on the nominal slot while none is). Slots a
// task lacks are zeros. The pad's yaw is the recorded one: the slots are the
// ones the demonstrations filled. Throws std::invalid_argument for another
// length, or a cup tip or pad that is not finite.
inline constexpr double kGoalSlotFilledLateralM = 0.015;
inline constexpr double kGoalSlotFilledVerticalM = 0.005;
std::array<float, kGoalSlotDim> true_goal_slots(const std::vector<float>& ground_truth);

// The state token's input (config.state_width() values): the normalised s_t,
// then tool_state(q) when config.tool_state, then true_object_offsets(labels)
// when config.true_object_offsets (labels: the frame's privileged_labels),
// then `goal_slots` (true_goal_slots of the frame) when config.true_goal_slots;
// a clear error when one of them is needed and empty. Training and inference
// both build it here.
std::vector<float> state_token_input(const std::array<float, kStateDim>& normalised_state,
                                     const JointVector& q, const ModelConfig& config,
                                     const std::vector<float>& labels,
                                     const std::vector<float>& goal_slots = {});

// Camera keys looked up in Episode::images for the head (third-person) and
// wrist cameras, first match wins.
const std::vector<std::string>& head_camera_keys();
const std::vector<std::string>& wrist_camera_keys();
// The fovea (sim/fovea.h): "fovea", recorded with EpisodeMeta::fovea_zoom.
inline constexpr const char* kFoveaCamera = "fovea";

// Pretraining targets for the image encoder from one privileged_state row
// (data/episode.h: cup xyz, pad x y yaw, per block x y z yaw): cup xyz; pad
// x, y, cos/sin 2 yaw, cos/sin 4 yaw; up to four blocks sorted by x, each
// x, y, z, cos/sin 4 yaw. Missing blocks are NaN (masked out of the loss).
inline constexpr std::size_t kPrivilegedLabelDim = 3 + 6 + 5 * 4;
std::vector<float> privileged_labels(const std::vector<float>& row);

// Training pairs (observation at t, chunk of K targets) from episodes.
//
// Targets (the training transform of eq. 8's absolute targets): arm k =
// action_arm[t + k] - q_t (displacement from the CURRENT joints), suction k =
// action_suction[t + k] - 1. Padding at an episode's end: steps past the last
// frame repeat the last target and get mask 0 (excluded from the loss), so a
// chunk near the end never teaches the arm to move beyond the demonstration.
class ChunkDataset {
 public:
  // Uses episodes whose task matches `task` (all when empty) and, when the
  // variant trains without phase patches, only full-task episodes. Keeps the
  // frames at t = 0, stride, 2 stride, ... resized to config.image_size.
  // Throws std::invalid_argument when nothing is left or an episode lacks a
  // camera or has inconsistent lengths.
  ChunkDataset(const std::vector<data::Episode>& episodes, const VariantSpec& variant,
               const ModelConfig& config, int stride, const std::string& task);
  // Incremental form (one episode in memory at a time): construct empty,
  // add() each episode, then finish() (throws when no sample was kept).
  ChunkDataset(const VariantSpec& variant, const ModelConfig& config, int stride,
               const std::string& task);
  void add(const data::Episode& episode);
  // The same, naming the episode's `source` (its file), so that a further
  // link to that file (a mixture weighs a corpus by links, `clap data mix`)
  // is kept by add_again(source) without reading it: the first reading's
  // samples once more, as another episode, sharing its pixels. A corpus so
  // weighed costs the memory of its distinct files. add_again returns false
  // when no episode of that source was added yet.
  void add(const data::Episode& episode, const std::string& source);
  bool add_again(const std::string& source);
  void finish();

  std::size_t size() const { return samples_.size(); }
  int image_size() const { return image_size_; }
  // Images a sample has: head and wrist, and the fovea when config.fovea_zoom > 0.
  int cameras() const { return cameras_; }
  int chunk() const { return chunk_; }
  // Per sample: head and wrist pixels (image_size^2 * 3 each), raw state,
  // raw chunk (K x 7), mask (K), instruction, privileged labels (may be empty).
  const std::uint8_t* head(std::size_t i) const;
  const std::uint8_t* wrist(std::size_t i) const;
  const std::uint8_t* fovea(std::size_t i) const;  // cameras() == 3 only
  const std::array<float, kStateDim>& state(std::size_t i) const { return samples_[i].state; }
  const float* actions(std::size_t i) const { return samples_[i].actions.data(); }
  const float* mask(std::size_t i) const { return samples_[i].mask.data(); }
  const std::string& instruction(std::size_t i) const { return instructions_[samples_[i].instruction]; }
  const std::vector<float>& privileged(std::size_t i) const { return samples_[i].privileged; }
  // true_goal_slots of the sample's frame when config.true_goal_slots, else empty.
  const std::vector<float>& goal_slots(std::size_t i) const { return samples_[i].goal_slots; }
  // The image frame sample i reads (head(i) is frame(i)'s head image), and
  // how many frames are kept: fewer than samples when a file is added again.
  std::size_t frame(std::size_t i) const { return samples_[i].frame; }
  std::size_t frames() const { return frames_; }
  // Which of the episodes kept (0 .. episodes_used() - 1) the sample came from.
  std::size_t episode(std::size_t i) const { return samples_[i].episode; }
  std::vector<std::string> instructions() const { return instructions_; }
  std::vector<std::string> tasks() const { return tasks_; }
  std::size_t episodes_used() const { return episodes_used_; }

  // Raw rows for fitting the normalisers (masked chunk steps left out):
  // every chunk step's targets, or chunk step `step`'s only.
  std::vector<float> state_rows() const;
  std::vector<float> action_rows() const;
  std::vector<float> action_rows_at(int step) const;

 private:
  struct Sample {
    std::size_t frame;  // index into pixels_ (cameras() images per frame)
    std::array<float, kStateDim> state;
    std::vector<float> actions;  // K x 7
    std::vector<float> mask;     // K
    std::size_t instruction;
    std::vector<float> privileged;
    std::vector<float> goal_slots;
    std::size_t episode;
  };
  const VariantSpec* variant_ = nullptr;
  int stride_ = 1;
  std::string task_;
  std::set<std::string> task_set_;
  int image_size_ = 0;
  int chunk_ = 0;
  int cameras_ = 2;
  double fovea_zoom_ = 0.0;
  bool goal_slots_ = false;
  std::vector<std::uint8_t> pixels_;  // frames x cameras x size x size x 3
  std::size_t frames_ = 0;            // image frames in pixels_
  std::vector<Sample> samples_;
  std::vector<std::string> instructions_;
  std::vector<std::string> tasks_;
  std::size_t episodes_used_ = 0;
  // Per named source, the samples its first reading kept: [first, last), and
  // whether it was used at all (a task filter may drop it).
  struct Reading {
    std::size_t first = 0, last = 0;
    bool used = false;
  };
  std::map<std::string, Reading> readings_;
};

// The chunk targets' normaliser (TrainConfig::action_normalisation).
// Pooled: one QuantileNormalizer over every step. Per step: one per chunk
// step, each range floored at kMinPerStepRangeFraction of the pooled one
// (about the step's own midpoint) so that a step whose targets barely vary
// (the first, the servo's lag) is not scaled up until noise in it reads as a
// move. Companded: each joint move x is first mapped to
//   c(x) = sign(x) s ln(1 + |x| / s),   s = kCompandScaleRad,
// linear within a few degrees and logarithmic beyond, then pooled; a
// normalised error then costs a move in proportion to its size, and the
// last centimetres of an approach keep their millimetres. Unnormalising
// clamps c to the fitted range widened by kCompandMargin of it on each side,
// since the inverse grows exponentially.
class ChunkNormalizer {
 public:
  static constexpr double kMinPerStepRangeFraction = 1.0 / 8.0;
  static constexpr double kCompandScaleRad = 0.05;  // ~2.9 degrees: ~15 mm at the cup's 0.3 m reach
  static constexpr double kCompandMargin = 0.25;
  ChunkNormalizer() = default;
  // Fits on the dataset's unmasked targets; a chunk step with none (every
  // episode shorter than it) keeps the pooled range.
  static ChunkNormalizer fit(const ChunkDataset& dataset, ActionNormalisation how);
  ActionNormalisation how() const;
  bool per_step() const { return !per_step_.empty(); }
  // The chunk steps it was fitted for (0 when pooled: any step).
  int steps() const { return static_cast<int>(per_step_.size()); }
  // The quantile normaliser of chunk step `step` (the pooled one for every
  // step unless per step; companded values when companded). Throws
  // std::out_of_range for a step it was not fitted for.
  const QuantileNormalizer& at(int step) const;
  // The span of targets, in the targets' own units, that normalises to
  // [-1, 1] in dimension `dim` at chunk step `step`.
  double range(int step, int dim) const;
  void normalize(float* row, int step) const;    // kActionDim values, in place
  void unnormalize(float* row, int step) const;  // kActionDim values, in place
  // Pooled: QuantileNormalizer's own form, as checkpoints before the other
  // normalisations hold it; per step: {"pooled", "per_step": [...]};
  // companded: {"pooled", "compand_rad"}.
  nlohmann::json to_json() const;
  static ChunkNormalizer from_json(const nlohmann::json& j);

 private:
  QuantileNormalizer pooled_;
  std::vector<QuantileNormalizer> per_step_;
  double compand_rad_ = 0.0;  // 0: not companded
};

// The flow-matching loss weight of each of a chunk's K steps
// (TrainConfig::approach_weight): `weight` on the `window` steps before each
// change of the suction target within the chunk and on the step of the change
// (the last of an approach to a press or a set-down, where millimetres
// decide), 1 elsewhere; times the mask, so padding stays out of the loss.
// `actions` is the raw chunk (K x kActionDim, the suction target last);
// throws std::invalid_argument for a weight <= 0 or a negative window.
std::vector<float> approach_loss_weights(const float* actions, const float* mask, int K, double weight,
                                         int window);

// One training sample's model inputs and targets, normalised: the state
// token's row (state_token_input) and the chunk (K x kActionDim). With a
// joint offset d (TrainConfig::state_offset_rad) the sample is read as if
// the joints had measured q_t + d while the cameras still show q_t: the
// state row is made from q_t + d, and each arm target, a displacement from
// the measured joints, becomes a_k - d, so the chunk still ends where the
// demonstration went. A policy that copies its state into its aim cannot
// fit such samples; it has to find the target in the images. A zero offset
// gives the sample as recorded.
struct NormalisedSample {
  std::vector<float> state;  // ModelConfig::state_width() values
  std::vector<float> chunk;  // K x kActionDim
};
NormalisedSample normalised_sample(const ChunkDataset& dataset, std::size_t i, const JointVector& offset,
                                   const QuantileNormalizer& state_norm, const ChunkNormalizer& action_norm,
                                   const ModelConfig& config);

// The observation a policy would have seen at frame t of a recording
// (replay, `clap policy infer`). Throws std::out_of_range past the end and
// std::invalid_argument when a camera is missing.
robot::Observation observation_from_episode(const data::Episode& episode, std::size_t t);

// Every *.h5 / *.hdf5 under `dir` (sorted) whose metadata matches `task`
// (all when empty). Throws when the folder does not exist or holds none.
std::vector<std::filesystem::path> episode_files(const std::filesystem::path& dir,
                                                 const std::string& task);

// Every *.h5 / *.hdf5 under `dir` (sorted), read with data::read_episode.
// `task` filters on the metadata before the images are read. Throws when the
// folder does not exist or holds no matching episode.
std::vector<data::Episode> load_episodes(const std::filesystem::path& dir, const std::string& task);

}  // namespace clap::policy
