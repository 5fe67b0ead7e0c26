// The native libtorch policy behind the clap::policy::Policy contract, and
// the trainer that produces its checkpoints. Torch stays in src/policy: this
// header is a pimpl that any subsystem may include.
//
// Frames: q in radians (the Z1's joint order), actions are ABSOLUTE joint
// targets q_t + displacement (the model predicts displacements, Sec. III-C),
// suction codes through eq. (7). Images of any size are box-resized to the
// model's resolution (the same transform as in training).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "clap/data/episode.h"
#include "clap/policy/config.h"
#include "clap/policy/policy.h"

namespace clap::policy {

class ChunkNormalizer;

// A checkpoint that is missing, unreadable, of another format, or holds
// non-finite weights. The message names the file and the problem.
struct CheckpointError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Training stopped because the loss or the weights became NaN / inf; the
// last good checkpoint on disk is kept untouched.
struct TrainingDiverged : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The pressure query's attention (eq. 4): heads x tokens weights, each head's
// row sums to 1. Tokens are the head camera's grid then the wrist camera's,
// row-major, grid x grid each. Empty for variants without the branch.
struct AttentionMap {
  int heads = 0;
  int tokens = 0;
  int grid = 0;                // patches per image side
  std::vector<float> weights;  // heads * tokens
};

// The head camera's first three keypoint maps (ModelConfig::keypoints >= 3),
// which encoder pretraining teaches to be heatmaps of the blocks (map 0), the
// pad centre (1) and the cup tip (2): sigmoid of the logits, maps x size x
// size, row 0 at the image's top. Empty for models without keypoints.
// With object tokens (ModelConfig::object_tokens > 0), also the peaks those
// tokens carry: image (x, y) in [-1, 1], kind 0 block, 1 pad, 2 cup tip.
// With object yaw (ModelConfig::object_yaw), also the world yaw the tokens
// read there, radians: a block's four-fold (-pi/4..pi/4), the pad's
// two-fold (-pi/2..pi/2); NaN for the cup tip and for models without it.
struct ObjectPeak {
  int kind = 0;
  float x = 0, y = 0, heat = 0;
  float yaw = std::numeric_limits<float>::quiet_NaN();
};
// With object yaw, also held_turn: the turn the block nearest the cup tip's
// peak needs to reach the pad's yaw, four-fold (-pi/4..pi/4, radians), as
// detail::object_turns reads it (the cup tip token's turn under
// ModelConfig::object_turn); NaN without yaw.
struct KeypointMaps {
  int maps = 0;
  int size = 0;
  std::vector<float> heat;
  std::vector<ObjectPeak> peaks;
  float held_turn = std::numeric_limits<float>::quiet_NaN();
};

// What a checkpoint says about itself (`clap policy info`).
struct CheckpointSummary {
  std::string variant;
  ModelConfig model;
  TrainConfig train;
  std::int64_t step = 0;
  std::int64_t parameters = 0;
  std::vector<std::string> tasks;
  std::vector<std::string> instructions;
  double last_loss = 0.0;
  bool ema = false;
};

// The checkpoint file inside a training output folder (OUT/checkpoint.pt);
// a path to a file is returned unchanged.
std::filesystem::path checkpoint_file(const std::filesystem::path& out_or_file);

CheckpointSummary read_checkpoint_summary(const std::filesystem::path& checkpoint);

class NativePolicy final : public Policy {
 public:
  struct Options {
    // at::set_num_threads for inference. 1 by default: on a shared 2-core
    // machine two OpenMP threads measured 25x slower (barrier waits).
    int threads = 1;
    std::uint64_t seed = 0;   // flow-noise stream; reset() restarts it
    bool use_ema = true;      // use EMA weights when the checkpoint has them
    double max_contact_age_s = 0.1;  // older pressure readings count as unknown (not held)
    // The flow's starting noise is N(0, noise_scale^2 I): 1 samples the learned
    // distribution; below 1 narrows it toward its mode (0: the same chunk for
    // the same observation).
    double noise_scale = 1.0;
    // Euler steps of the flow integration (0: the checkpoint's own,
    // ModelConfig::euler_steps). More integrate the learned field more finely
    // at a proportional cost; it needs no retraining.
    int euler_steps = 0;
  };
  // Throws CheckpointError.
  static std::unique_ptr<NativePolicy> load(const std::filesystem::path& checkpoint,
                                            const Options& options);
  static std::unique_ptr<NativePolicy> load(const std::filesystem::path& checkpoint) {
    return load(checkpoint, Options{});
  }
  ~NativePolicy() override;
  NativePolicy(const NativePolicy&) = delete;
  NativePolicy& operator=(const NativePolicy&) = delete;

  PolicyInfo info() const override;
  void reset() override;
  ActionChunk infer(const robot::Observation& observation) override;
  // As infer(), also filling the pressure query's attention map when asked.
  ActionChunk infer(const robot::Observation& observation, AttentionMap* attention);

  // The head camera's keypoint heatmaps for one observation (no inference).
  KeypointMaps keypoint_maps(const robot::Observation& observation);

  const VariantSpec& variant() const;
  const CheckpointSummary& summary() const;
  // The chunk targets' normaliser (transforms.h): pooled or per chunk step.
  const ChunkNormalizer& action_normalizer() const;

 private:
  struct Impl;
  explicit NativePolicy(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct TrainOptions {
  TrainConfig config;
  std::filesystem::path data_dir;  // folder of HDF5 episodes
  std::filesystem::path out_dir;   // checkpoint.pt, config.json, loss.csv, loss.png
  // Held-out episodes (empty: none). With them, every checkpoint also probes
  // the flow-matching loss on up to 1024 of their samples and as many
  // training samples, with one fixed draw of noise and flow times, into
  // out_dir/validation.csv (step, training, validation) and loss.png: the gap
  // between the two is what the policy memorised rather than learnt.
  std::filesystem::path validation_dir;
  bool resume = false;             // continue from out_dir/checkpoint.pt
  // Fine-tuning: start from this checkpoint's weights (its served ones: the
  // EMA's when kept). Its model, variant, encoder mode, tokenizer and
  // normalisers come with it, whatever `config` says of them; the optimiser
  // and the learning-rate schedule start afresh, and a pretrained encoder is
  // not pretrained again. Ignored when resuming (the run's own checkpoint
  // remembers where it started).
  std::filesystem::path init_from;
  bool show_progress = true;       // clap::Progress on stderr
};

struct TrainReport {
  std::int64_t final_step = 0;
  double first_loss = 0.0;
  double last_loss = 0.0;        // mean of the last few steps
  double seconds = 0.0;
  double samples_per_second = 0.0;
  double median_step_seconds = 0.0;  // per optimiser step, the first two (warm-up) left out
  double encoder_pretrain_seconds = 0.0;  // pretraining and token caching (pretrained mode)
  // Pretrained mode, over the last tenth of pretraining (training frames, so
  // an optimistic figure): the pretraining loss (standardised label loss,
  // plus the keypoint loss with keypoints >= 3) and the RMS error of the
  // label read-out's block x, y in millimetres.
  double encoder_pretrain_loss = 0.0;
  double encoder_block_rmse_mm = 0.0;
  // The same error on every tenth episode, held out of pretraining (0 when
  // there are fewer than ten episodes).
  double encoder_block_rmse_mm_held_out = 0.0;
  // With keypoints: median and 90th-percentile distance, in image pixels,
  // from each in-view block's centre to the head camera's block keypoint in
  // its token, same episodes.
  double encoder_block_keypoint_px_held_out = 0.0;
  double encoder_block_keypoint_px90_held_out = 0.0;
  // The same for the wrist camera (TrainConfig::wrist_keypoints), blocks in its view.
  double encoder_wrist_block_keypoint_px_held_out = 0.0;
  double encoder_wrist_block_keypoint_px90_held_out = 0.0;
  // With object tokens: from each in-view block's centre to the nearest of
  // the head camera's block peaks (object_peaks), image pixels, same episodes.
  double encoder_object_block_px_held_out = 0.0;
  double encoder_object_block_px90_held_out = 0.0;
  // From the pad's and the cup tip's projected points to their peaks, frames
  // where they are in view (placement needs the pad to the centimetre).
  double encoder_object_pad_px_held_out = 0.0;
  double encoder_object_pad_px90_held_out = 0.0;
  double encoder_object_tip_px_held_out = 0.0;
  double encoder_object_tip_px90_held_out = 0.0;
  // With object_yaw: how far the yaw read at the peaks is from the labels,
  // degrees, four-fold (0..45; a guess would be 22.5 at the median): each
  // in-view block at its nearest block peak, and the pad at its peak.
  double encoder_object_block_yaw_deg_held_out = 0.0;
  double encoder_object_block_yaw_deg90_held_out = 0.0;
  double encoder_object_pad_yaw_deg_held_out = 0.0;
  double encoder_object_pad_yaw_deg90_held_out = 0.0;
  // With the fovea (ModelConfig::fovea_zoom) and object tokens: the same
  // three for the fovea's peaks, in fovea pixels (a head-image pixel is zoom
  // of them), frames where each point is in the window; and how many
  // held-out frames had the pad in the window.
  double encoder_fovea_block_px_held_out = 0.0;
  double encoder_fovea_block_px90_held_out = 0.0;
  double encoder_fovea_pad_px_held_out = 0.0;
  double encoder_fovea_pad_px90_held_out = 0.0;
  double encoder_fovea_tip_px_held_out = 0.0;
  double encoder_fovea_tip_px90_held_out = 0.0;
  std::int64_t encoder_fovea_frames_held_out = 0;
  // With validation episodes, the last probes (TrainOptions::validation_dir)
  // and the lowest validation probe with the step it was taken at.
  double validation_loss = 0.0;
  double validation_training_loss = 0.0;
  double best_validation_loss = 0.0;
  std::int64_t best_validation_step = 0;
  // With TrainConfig::state_offset_rad: how far its offsets move the cup tip,
  // median over the dataset's states, millimetres.
  double state_offset_tip_shift_mm = 0.0;
  std::size_t samples = 0;
  // Pretrained mode: the distinct image frames whose tokens were cached; a
  // mixture's repeated links share their frames' tokens (0 in other modes).
  std::size_t token_frames = 0;
  std::int64_t parameters = 0;
  std::int64_t trainable_parameters = 0;
};

// Training holds every sample's images in memory (cameras x S x S x 3 bytes
// each; 161,000 samples with the fovea are 12 GiB), and a corpus that does
// not fit is killed by the kernel with nothing said. Throws
// std::invalid_argument, saying both figures, when `needed` bytes exceed
// nine tenths of `available`; an unknown `available` passes.
void require_memory_for_images(std::uint64_t needed, std::optional<std::uint64_t> available, std::size_t samples);

// Trains from episode files (load_episodes) and writes the output folder.
// Throws std::invalid_argument for bad configuration / data, TrainingDiverged
// on NaN / inf, CheckpointError for an unusable --resume checkpoint.
TrainReport train(const TrainOptions& options);

// The same from episodes already in memory (tests, synthetic data);
// `validation` stands for TrainOptions::validation_dir, which it ignores.
TrainReport train_on_episodes(const TrainOptions& options,
                              const std::vector<data::Episode>& episodes,
                              const std::vector<data::Episode>& validation = {});

// The probe validation.csv holds (TrainOptions::validation_dir), of a
// trained checkpoint on episode files: the samples picked and the draw of
// noise and flow times the same, the weights inference serves. It scores runs
// trained without validation, and several checkpoints on one scene set.
// Throws CheckpointError for an unusable checkpoint, std::invalid_argument
// when the episodes give no samples, data::EpisodeFormatError for a bad file.
struct LossProbe {
  double loss = 0.0;         // flow-matching loss, masked mean
  std::size_t samples = 0;   // samples the episodes give
  std::size_t probed = 0;    // of them, evenly spaced (at most 1024)
};
LossProbe probe_checkpoint_loss(const std::filesystem::path& checkpoint,
                                const std::vector<std::filesystem::path>& files, int threads = 1);

}  // namespace clap::policy
