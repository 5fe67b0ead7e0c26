// Configuration of the native pressure-aware policy: the variant table of
// Table II (Sec. IV-C), model size presets and training presets. Plain data
// with one comment per field; validation and "closest preset" errors live in
// config.cpp. Nothing here includes torch.
#pragma once

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "clap/common/types.h"
#include "clap/policy/policy.h"

namespace clap::policy {

// How u_t enters the model besides the state vector.
enum class FusionMode {
  kPressureQuery,  // eqs. (3)-(6): p_t queries V_t, gated residual on every row
  kConcatToken,    // "w/o modal fusion": u_t projected to one extra prefix token
  kZeroed,         // "w/o pressure feedback": branch present (same parameters), output zeroed
  kNone,           // "w/o all" (pi0.5-like): no branch at all
};

std::string to_string(FusionMode mode);

// One row of the variant table. The runtime reads `abort_on_release`
// (eq. 9) and the data pipeline `phase_patches`; the model reads `fusion`.
struct VariantSpec {
  std::string name;             // "full", "no-fusion", ...
  std::string paper_label;      // the row label in Table II
  StateSemantics semantics;     // what u_t means (eq. 2)
  FusionMode fusion;            // how u_t is fused
  bool abort_on_release;        // eq. (9) abort in the chunk executor
  bool phase_patches;           // train on the pick/place segments of Sec. III-D
};

// The whole table, in Table II order. One experiment is a list of names.
const std::vector<VariantSpec>& variant_table();
// Throws std::invalid_argument naming the closest valid variant.
const VariantSpec& variant_by_name(const std::string& name);

// eq. (7): the relaxed suction scalar a~ (code - 1) to the driver code,
// a_suc = 1 + 1[a~ >= 1/2]. A NaN reads as release (never as "suck").
constexpr SuctionCode suction_code_from_scalar(double relaxed) {
  return relaxed >= 0.5 ? SuctionCode::kSuck : SuctionCode::kRelease;
}
// The training target for the relaxed scalar: code - 1 in {0, 1}.
constexpr float relaxed_suction_target(std::uint8_t code) { return code >= 2 ? 1.0f : 0.0f; }

inline constexpr int kStateDim = kNumArmJoints + 1;   // s_t = [q_t, u_t] (eq. 2)
inline constexpr int kActionDim = kNumArmJoints + 1;  // 6 arm displacements + relaxed suction
// The cup's pose from q_t by forward kinematics (ModelConfig::tool_state):
// lip centre x, y, z and the cup axis (transforms.h: tool_state).
inline constexpr int kToolStateDim = 6;
// The state token's true object offsets (ModelConfig::true_object_offsets):
// the pad's 4 values, then 6 for each of four blocks.
inline constexpr int kObjectOffsetDim = 4 + 4 * 6;
// The state token's true goal slots (ModelConfig::true_goal_slots): 5 values
// for each of a task's up to four slots.
inline constexpr int kGoalSlotDim = 4 * 5;

// Sizes of the model. Shapes: images image_size x image_size RGB, each camera
// cut into (image_size / patch)^2 tokens of width `width`.
struct ModelConfig {
  std::string preset = "small";  // name of the size preset it came from
  int image_size = 96;           // square input resolution, pixels (both cameras)
  int patch = 32;                // token edge in pixels: (image_size / patch)^2 tokens per camera
  // "convnet": log2(patch) stride-2 3 x 3 convolutions over RGB plus two
  // pixel-coordinate planes (96 px -> 3 x 3 at patch 32);
  // "patchify": a 4 x 4 stride-4 conv then a (patch / 4) one (older checkpoints).
  std::string encoder = "convnet";
  // Spatial soft-argmax keypoints (convnet only; 0 = off). The stride-2 stack
  // quantises position to its coarsest grid, so a block's place inside a
  // 32 px token survives only in channel codes. With keypoints > 0 the
  // quarter-resolution feature map feeds that many keypoint maps; within
  // each token's cell a softmax over positions gives each map's expected
  // image (x, y) and its strength (Levine et al., 2016, per token rather than
  // per image so that identical blocks in different cells stay apart), and a
  // projection of the 3 * keypoints values is added to the token. Encoder
  // pretraining teaches the head camera's maps 0, 1 and 2 to find the blocks,
  // the pad and the cup tip (trainer.cpp); the rest are free.
  int keypoints = 16;
  // Object tokens (0 = off; needs keypoints >= 3). A cell's soft-argmax
  // averages every block inside its 32 px cell, so two blocks there, or a
  // block beside a stack, read as one point between them. With
  // object_tokens = n the head camera's trained maps also give n + 2 tokens
  // of their own: the block map's n strongest local maxima (3 x 3 peaks),
  // the pad map's and the cup tip map's strongest, each placed to sub-pixel
  // by a soft-argmax over its 3 x 3 neighbourhood and carrying its position,
  // heat, kind and the features under it. They follow the cameras' tokens.
  // The maps are taught in encoder pretraining (--encoder pretrained); end to
  // end they are free. 4: the most blocks a task has (P4).
  int object_tokens = 4;
  // The object tokens also carry yaw (needs object_tokens > 0): a yaw head
  // on the same quarter-resolution features regresses, at every map pixel,
  // a block's four-fold yaw (cos 4 psi, sin 4 psi) and the pad's (cos/sin
  // 2 psi, cos/sin 4 psi), taught around the labelled points in encoder
  // pretraining; each token reads the values under its peak. Without it a
  // token says where a block is but not how it is turned. Off by default:
  // measured (docs/results.md, run Y) the peaks read yaw to 5 deg, but the
  // policy trained on them still kept its wrist still through the carry and
  // did worse closed loop than without. Checkpoints from before read back without.
  bool object_yaw = false;
  // The object tokens also carry the turn each block needs to reach its slot
  // (needs object_yaw): the pad's four-fold yaw less the block's, read from
  // the yaw head at the two peaks, as (cos 4 d, sin 4 d, d / 45 deg); the cup
  // tip's token carries the turn of the block nearest it, the one it holds.
  // Every block's slot has the pad's yaw (tasks/task_layout.h), so this is the
  // wrist's remaining turn while carrying. The yaws alone were not enough:
  // measured (docs/results.md, run J) the policy learnt each training scene's
  // turn instead of taking the difference, a product the token's linear
  // projection cannot form. Off by default: measured (docs/results.md, run K)
  // the tokens read the held block's turn to 5 deg (median), but the policy
  // still followed the carry's wrist move on new scenes with slope 0.40
  // (0.34 without) and did no better closed loop. Checkpoints from before
  // read back without.
  bool object_turn = false;
  // The state token also gets the cup's pose computed from q_t by forward
  // kinematics (kToolStateDim values; no new information), so that the lip's
  // height over the table need not be learned from six joint angles. Off by
  // default: measured (docs/results.md, run G) it did not bring the presses
  // down to the face; they stopped higher than without it.
  bool tool_state = false;
  // The fovea (0 = off): a third image, the head camera's window around the
  // cup at this zoom (sim/fovea.h), through the same encoder with its own
  // position embedding and, with object tokens, its own object tokens read
  // from its maps (pretraining teaches them the blocks, pad and cup tip in
  // the window). At 96 px the head image spans 12-17 mm a pixel on the
  // table, about the set-down misses measured (docs/results.md, run L); the
  // fovea at zoom 4 spans 3-4 mm. Checkpoints from before read back without.
  double fovea_zoom = 0.0;
  // A diagnostic upper bound, simulation only: the head camera's object
  // tokens sit at the simulator's true objects (robot::Observation::
  // ground_truth projected through the head camera) instead of the maps'
  // peaks, heat 1 for an object in view and 0 for none, and with object_yaw
  // carry the true yaw harmonics. The features under them are still the
  // image's. It asks how well the policy would do were its perception of
  // where things are perfect. Needs object tokens and no fovea; a real arm
  // has no ground truth and such a checkpoint refuses to run on it.
  bool true_object_positions = false;
  // A second diagnostic, simulation only: the state token also gets where
  // the pad and each block are from the cup tip in the arm's base frame
  // (transforms.h: true_object_offsets, kObjectOffsetDim values), from the
  // simulator's ground truth. It asks whether the policy's aim is limited by
  // having to work out the motion from image positions and joint angles: the
  // motion to a block is, to first order, these numbers. A real arm has no
  // ground truth and such a checkpoint refuses to run on it.
  bool true_object_offsets = false;
  // A third, simulation only: the state token also gets where each of the
  // task's goal slots is from the cup tip, and whether a block fills it
  // (transforms.h: true_goal_slots, kGoalSlotDim values). It asks whether the
  // set-down is limited by having to work a slot out from the pad's pose and
  // what is built (P4's 40 mm beside the pad's centre, a slot on a block)
  // rather than by aiming at a place it knows. Refused on a real arm, as above.
  bool true_goal_slots = false;
  // Consecutive actions one action-expert token carries: the expert runs on
  // chunk / action_group tokens of action_group * 7 values. Grouping 5 steps
  // (1/6 s at 30 Hz, over which the demonstrations are smooth) cuts the
  // expert's cost five-fold on a CPU; 1 gives one token per action as pi0.
  int action_group = 5;
  int width = 128;               // D, token width
  int heads = 8;                 // H of eqs. (4)-(5) and of every attention layer
  int backbone_layers = 2;       // transformer layers over [V~, text, state]
  int expert_layers = 2;         // action-expert layers (self + cross attention)
  int mlp_ratio = 3;             // hidden width / D in the MLPs
  // Instruction tokens kept (padded / truncated). 7 keeps P1's and P2's
  // sentences whole and P4's first 7 of 11 words ("build two stacks of two
  // blocks side"), which still name the task; the trainer refuses a length
  // that would make two instructions the same. Every prefix token costs
  // backbone and cross-attention work on each training step.
  int max_text_tokens = 7;
  int chunk = kChunkSize;        // K predicted actions
  int euler_steps = 10;          // flow integration steps at inference
  int action_tokens() const { return chunk / action_group; }
  // Width of the state token's input: eq. (2)'s s_t, then the tool pose.
  int state_width() const {
    return kStateDim + (tool_state ? kToolStateDim : 0) + (true_object_offsets ? kObjectOffsetDim : 0) +
           (true_goal_slots ? kGoalSlotDim : 0);
  }
  int tokens_per_camera() const { return (image_size / patch) * (image_size / patch); }
  // Images the encoder reads: head, wrist, and the fovea when on.
  int cameras() const { return fovea_zoom > 0 ? 3 : 2; }
  // L: the cameras' cells (head, wrist, fovea), then the object tokens (the
  // head camera's, then the fovea's).
  int visual_tokens() const {
    return cameras() * tokens_per_camera() + (object_tokens > 0 ? (object_tokens + 2) * (fovea_zoom > 0 ? 2 : 1) : 0);
  }
};

// "tiny" (tests: D 32, 32 px), "small" (default, ~1.2 M params, 96 px),
// "base" (a GPU: D 256, 4 + 4 layers, 128 px).
ModelConfig model_preset(const std::string& name);
void validate(const ModelConfig& config);  // throws std::invalid_argument

enum class EncoderMode {
  kEndToEnd,    // the image encoder trains with the policy
  kPretrained,  // pretrained on privileged sim labels, then frozen, tokens cached per frame
};
std::string to_string(EncoderMode mode);
EncoderMode encoder_mode_from_string(const std::string& name);

// How the chunk targets are scaled for the flow (ChunkNormalizer, transforms.h).
enum class ActionNormalisation {
  kPooled,   // one quantile range per dimension over every chunk step (pi0.5)
  kPerStep,  // one per chunk step and dimension, so a step's own spread sets its scale
  kCompanded,  // pooled, over joint moves companded so small moves keep fine resolution
};
std::string to_string(ActionNormalisation how);
ActionNormalisation action_normalisation_from_string(const std::string& name);

// The largest joint offset TrainConfig::state_offset_rad takes (about 6
// degrees a joint; 0.05 rad moved the cup 29 mm at the median, so this some
// 60 mm): beyond it the targets stop looking like a correction and the
// images no longer show the block near the cup.
inline constexpr double kMaxStateOffsetRad = 0.1;

struct TrainConfig {
  std::string preset = "quick";  // name of the training preset
  std::string model = "small";   // model size preset
  int keypoints = -1;            // overrides the preset's ModelConfig::keypoints when >= 0
  int object_tokens = -1;        // overrides the preset's ModelConfig::object_tokens when >= 0
  int tool_state = -1;           // 0 / 1 overrides the preset's ModelConfig::tool_state
  int object_yaw = -1;           // 0 / 1 overrides the preset's ModelConfig::object_yaw
  int object_turn = -1;          // 0 / 1 overrides the preset's ModelConfig::object_turn
  double fovea_zoom = 0.0;       // > 0: the model reads the fovea at this zoom (ModelConfig::fovea_zoom)
  bool true_object_positions = false;  // ModelConfig::true_object_positions (a diagnostic)
  bool true_object_offsets = false;    // ModelConfig::true_object_offsets (a diagnostic)
  bool true_goal_slots = false;        // ModelConfig::true_goal_slots (a diagnostic)
  std::string variant = "full";  // row of variant_table()
  std::string task;              // "" = every task in the data (multi-task), else "P1"/"P2"/"P4"
  std::int64_t steps = 3000;     // optimiser steps
  int batch = 32;                // samples per step
  std::int64_t warmup = 150;     // linear warm-up steps, starting at peak / (warmup + 1)
  // quick: a ~1 M-parameter model trained from scratch in 3k steps needs a
  // far higher peak than the paper's 2.5e-5 (which fine-tunes a pretrained
  // 3B model over 30k): 6e-4 is the usual AdamW range for small transformers,
  // warm-up 5 % of the run, cosine floor peak / 10 as in the paper's ratio.
  double peak_lr = 6e-4;         // cosine peak
  double end_lr = 6e-5;          // cosine floor
  std::int64_t decay_steps = 3000;  // warm-up + cosine span; lr stays at end_lr after it
  double beta1 = 0.9, beta2 = 0.95, eps = 1e-8, weight_decay = 1e-10;  // AdamW (openpi)
  double grad_clip = 1.0;        // global L2 norm
  double ema_decay = 0.0;        // 0 = EMA off (the paper); e.g. 0.999 to enable
  // The chance, per training sample, that the head camera's grid tokens are
  // hidden from attention, so that the sample is learnt from the object
  // tokens and the wrist camera. The grid shows the whole scene, which lets
  // the policy recognise a training scene and recall its moves rather than
  // read them (docs/results.md, run M). 0 = off (the paper has no such thing).
  double head_grid_dropout = 0.0;
  // Joint-offset augmentation (normalised_sample, transforms.h): on a drawn
  // share of each batch, the state reads the measured joints plus a Gaussian
  // offset of this standard deviation per joint, and the targets are moved
  // so that the chunk still ends where the demonstration went. The
  // demonstrations always hover right above the block, so a policy can fit
  // them by pressing straight below its cup, which is where its closed-loop
  // presses land (docs/results.md, "Where the press is aimed"); offset
  // samples can only be fitted by reading the target from the images.
  // Measured at 0.02 rad, 11.5 mm at the cup (run SO2, docs/results.md): the
  // policy does not learn to aim from it; its press still follows the cup,
  // and from the demonstrations' own hover it lands 6 mm off instead of 2,
  // since the offsets it cannot see in the images read as noise on the
  // targets. 0 = off (the paper has no such thing).
  double state_offset_rad = 0.0;
  double state_offset_share = 0.5;  // of the samples in a batch, when state_offset_rad > 0
  // The flow-matching loss weight of the chunk steps that end an approach:
  // the approach_window steps before a change of the suction target, and the
  // change (approach_loss_weights, transforms.h). The policy comes to rest
  // 20-30 mm beside a block (docs/results.md, run TO); this gives the last
  // centimetres more of the loss. Measured at 4 (run TW): the presses land no
  // closer. 1 = every step alike (the paper).
  double approach_weight = 1.0;
  int approach_window = 15;      // steps: 0.5 s at 30 Hz
  // Pooled, a chunk's targets share one range per joint, which the whole
  // carries (50+ degrees at the last step) set; the first steps, a few degrees,
  // and the last centimetres of an approach are then a small part of the
  // range the loss sees. Per step, each chunk step is scaled by its own spread
  // (floored, ChunkNormalizer). Companded, every move is scaled by its own
  // size, a logarithm beyond a few degrees, so the last centimetres of any
  // step keep their resolution and whole carries lose some. Pooled is the
  // paper's (pi0.5's normaliser).
  ActionNormalisation action_normalisation = ActionNormalisation::kPooled;
  std::uint64_t seed = 0;        // root seed: batches, flow noise, init
  int stride = 3;                // observation subsampling (frames between samples)
  int threads = 1;               // at::set_num_threads (1: the machine is shared, see bench)
  bool bf16 = true;              // CPU autocast to bfloat16, where the CPU has it natively (cpu.h)
  EncoderMode encoder = EncoderMode::kEndToEnd;
  std::int64_t pretrain_steps = 400;  // encoder pretraining on privileged labels
  // With keypoints: also teach the wrist camera's maps, from the labels
  // projected through the camera the joints place. Off by default: close to
  // a block the wrist image is mostly block, and a conv heatmap does not find
  // the centre of a blob that fills its view (docs/results.md measures it).
  bool wrist_keypoints = false;
  std::int64_t checkpoint_every = 500;  // steps between atomic checkpoints
  // Test hooks: stop as if killed after this step (0 = never), and poison
  // the loss with NaN at this step (0 = never).
  std::int64_t kill_after_step = 0;
  std::int64_t poison_loss_at_step = 0;
};

// "smoke" (seconds, tests), "quick" (minutes), "paper" (Sec. IV-A counts).
TrainConfig train_preset(const std::string& name);
void validate(const TrainConfig& config);  // throws std::invalid_argument

// Learning rate at `step` (0-based): warm-up from peak/(warmup+1) to peak,
// then cosine to end_lr at decay_steps (optax's warmup_cosine_decay).
double learning_rate(const TrainConfig& config, std::int64_t step);

void to_json(nlohmann::json& j, const ModelConfig& c);
void from_json(const nlohmann::json& j, ModelConfig& c);
void to_json(nlohmann::json& j, const TrainConfig& c);
void from_json(const nlohmann::json& j, TrainConfig& c);

// The closest of `candidates` to `name` by edit distance (for error messages).
std::string closest_name(const std::string& name, const std::vector<std::string>& candidates);

}  // namespace clap::policy
