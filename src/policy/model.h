// The pressure-aware policy network (internal to clap_policy: includes torch).
//
//   images (B,S,S,3 uint8) x2 --ImageEncoder--> V_t (B,L,D), L = 2 * (S/patch)^2
//   u_t (B,1) --PressureQueryFusion (eqs. 3-6)--> V~_t = V_t + alpha g_t, A_t (B,H,L)
//   prefix = [V~_t, instruction tokens, state token (eq. 2), (+ u_t token: no-fusion)]
//   prefix --Backbone (pre-norm transformer)--> features, cached per observation
//   (x_tau (B,K,7), tau (B)) --ActionExpert (self + cross attention)--> velocity (B,K,7)
//   the expert's tokens each carry action_group consecutive actions (K / G tokens)
//
// Flow matching as in pi0: x_tau = tau * noise + (1 - tau) * a, target
// velocity noise - a; inference integrates from tau = 1 (noise) to 0 in
// euler_steps Euler steps, reusing the cached prefix keys/values.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "clap/policy/config.h"
#include "clap/policy/transforms.h"

namespace clap::policy::detail {

// tanh-approximated GELU on a contiguous input (FACTS §7: the exact GELU's
// backward misbehaved on non-contiguous gradients in libtorch 1.13.1).
torch::Tensor gelu_tanh(const torch::Tensor& x);

// Batch-first multi-head attention, queries from x, keys/values from `source`.
struct AttentionImpl : torch::nn::Module {
  AttentionImpl(int width, int heads);
  struct KeyValue {
    torch::Tensor k, v;  // (B, H, S, d_k)
  };
  KeyValue key_value(const torch::Tensor& source);
  // key_bias: (B, 1, 1, S) additive (0 or -inf-like), or undefined.
  torch::Tensor forward(const torch::Tensor& x, const KeyValue& kv,
                        const torch::Tensor& key_bias = {});
  int heads;
  torch::nn::Linear wq{nullptr}, wk{nullptr}, wv{nullptr}, wo{nullptr};
};
TORCH_MODULE(Attention);

struct MlpImpl : torch::nn::Module {
  MlpImpl(int width, int hidden);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(Mlp);

// Pre-norm transformer layer over the prefix.
struct BackboneLayerImpl : torch::nn::Module {
  BackboneLayerImpl(int width, int heads, int hidden);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& key_bias);
  torch::nn::LayerNorm ln1{nullptr}, ln2{nullptr};
  Attention attn{nullptr};
  Mlp mlp{nullptr};
};
TORCH_MODULE(BackboneLayer);

// Action-expert layer: self-attention over the K action tokens, then
// cross-attention to the (cached) prefix features.
struct ExpertLayerImpl : torch::nn::Module {
  ExpertLayerImpl(int width, int heads, int hidden);
  torch::Tensor forward(const torch::Tensor& x, const AttentionImpl::KeyValue& prefix_kv,
                        const torch::Tensor& key_bias);
  torch::nn::LayerNorm ln1{nullptr}, ln2{nullptr}, ln3{nullptr};
  Attention self_attn{nullptr}, cross_attn{nullptr};
  Mlp mlp{nullptr};
};
TORCH_MODULE(ExpertLayer);

// A conv encoder per camera (shared weights, per-camera position
// embeddings): (B, S, S, 3) uint8 -> (B, (S/patch)^2, D) per camera, then
// the head camera's object tokens (object_tokens > 0). ModelConfig::encoder
// picks a stride-2 conv stack or the two-conv patchifier.
struct ImageEncoderImpl : torch::nn::Module {
  explicit ImageEncoderImpl(const ModelConfig& config);
  // head, wrist and, when config.fovea_zoom > 0, fovea: (B, S, S, 3) uint8.
  // Returns V_t (B, L, D).
  // keypoint_logits, when given and keypoints > 0: every camera's keypoint
  // maps before the softmax, (C B, keypoints, S/4, S/4) float, in the order
  // head, wrist, fovea (pretraining's dense targets).
  // yaw_maps, when given and object_yaw: the head camera's yaw maps, then
  // the fovea's, (B or 2B, kYawMaps, S/4, S/4) float, pretraining's yaw targets.
  // true_labels: with ModelConfig::true_object_positions, the scene's
  // privileged labels (B, kPrivilegedLabelDim) that place the head camera's
  // object tokens (true_objects_of); otherwise ignored.
  torch::Tensor forward(const torch::Tensor& head, const torch::Tensor& wrist, const torch::Tensor& fovea = {},
                        torch::Tensor* keypoint_logits = nullptr, torch::Tensor* yaw_maps = nullptr,
                        const torch::Tensor& true_labels = {});
  // The same on a (B, cameras, S, S, 3) stack of images in that order.
  torch::Tensor forward_stacked(const torch::Tensor& images, torch::Tensor* keypoint_logits = nullptr,
                                torch::Tensor* yaw_maps = nullptr, const torch::Tensor& true_labels = {});
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};  // "patchify"
  torch::nn::ModuleList stages{nullptr};              // "convnet"
  torch::nn::Conv2d keypoint_maps{nullptr};           // keypoints > 0
  torch::nn::Linear keypoint_proj{nullptr};
  torch::nn::Linear object_proj{nullptr};             // object_tokens > 0
  torch::nn::Conv2d yaw_hidden{nullptr}, yaw_maps{nullptr};  // object_yaw
  static constexpr int kYawHidden = 32;
  int object_tokens = 0;
  bool object_turn = false;
  bool true_objects = false;  // ModelConfig::true_object_positions
  int cameras = 2;
  int cells = 0;  // tokens per camera edge (image_size / patch)
  torch::Tensor position;  // (cameras, tokens_per_camera, D)
  torch::Tensor fovea_object_tag;  // (D): marks the fovea's object tokens (fovea and object tokens on)
  torch::nn::LayerNorm ln{nullptr};
};
TORCH_MODULE(ImageEncoder);

// eqs. (3)-(6): p_t = W_p u_t + b_p; per head A = softmax(p W_Q (V W_K)^T / sqrt(d_k));
// g = Concat_h(A V W_V) W_O; V~ = V + alpha g (g added to every row), alpha_0 = 0.
struct PressureQueryFusionImpl : torch::nn::Module {
  PressureQueryFusionImpl(int width, int heads);
  struct Output {
    torch::Tensor fused;      // V~_t (B, L, D)
    torch::Tensor attention;  // A_t (B, H, L), rows sum to 1
  };
  // u: (B, 1) raw u_t in {0, 1}; visual: V_t (B, L, D); visual_keep, when
  // defined, (B, L) bool: false takes a patch out of eq. (4)'s distribution.
  Output forward(const torch::Tensor& u, const torch::Tensor& visual, const torch::Tensor& visual_keep = {});
  int heads;
  torch::nn::Linear proj{nullptr};  // W_p, b_p (eq. 3)
  torch::nn::Linear wq{nullptr}, wk{nullptr}, wv{nullptr}, wo{nullptr};
  torch::Tensor alpha;  // scalar gate, alpha_0 = 0 (eq. 6)
};
TORCH_MODULE(PressureQueryFusion);

// The backbone's output for one batch of observations, reused across the
// Euler steps: per expert layer the cross-attention keys/values.
struct PrefixCache {
  std::vector<AttentionImpl::KeyValue> kv;  // expert_layers entries
  torch::Tensor key_bias;                   // (B, 1, 1, P)
  torch::Tensor attention;                  // A_t (B, H, L) or undefined
};

struct PolicyInputs {
  torch::Tensor visual;     // V_t (B, L, D) from ImageEncoder (or a token cache)
  torch::Tensor text;       // (B, T) int64 token ids
  torch::Tensor text_mask;  // (B, T) bool, true = real token
  torch::Tensor state;      // (B, 7) normalised s_t
  torch::Tensor u;          // (B, 1) raw u_t (the fusion branch's input, eq. 3)
  // Optional (B, L) bool: false hides a visual token from every attention,
  // the fusion's and the backbone's (training's head-grid dropout).
  torch::Tensor visual_keep;
};

struct PolicyModelImpl : torch::nn::Module {
  PolicyModelImpl(const ModelConfig& config, FusionMode fusion, int vocab_size);

  // Runs fusion + backbone once; `bypass_fusion` skips the branch entirely
  // (the model without it), for the alpha_0 = 0 equivalence test.
  PrefixCache encode_prefix(const PolicyInputs& in, bool bypass_fusion = false);
  // Flow velocity v(x_tau, tau | prefix): x (B, K, 7), tau (B).
  torch::Tensor velocity(const PrefixCache& prefix, const torch::Tensor& x_tau,
                         const torch::Tensor& tau);
  // Flow-matching loss over normalised actions (B, K, 7), the weighted mean over
  // steps with per-step weights `mask` (B, K): the 0/1 mask, or the mask times
  // TrainConfig::approach_weight near suction changes.
  torch::Tensor flow_loss(const PrefixCache& prefix, const torch::Tensor& actions,
                          const torch::Tensor& mask, torch::Generator& gen);
  // Integrates from noise (B, K, 7) at tau = 1 to tau = 0 in euler_steps steps.
  torch::Tensor sample(const PrefixCache& prefix, const torch::Tensor& noise);

  ModelConfig config;
  FusionMode fusion_mode;
  ImageEncoder encoder{nullptr};
  PressureQueryFusion fusion{nullptr};  // kPressureQuery, kZeroed
  torch::nn::Linear u_token{nullptr};   // kConcatToken
  torch::nn::Embedding text_embed{nullptr};
  torch::Tensor text_position;          // (T, D)
  torch::nn::Linear state_proj{nullptr};
  torch::nn::ModuleList backbone{nullptr};
  torch::nn::LayerNorm backbone_ln{nullptr};
  torch::nn::Linear action_in{nullptr}, time_mlp1{nullptr}, time_mlp2{nullptr};
  torch::Tensor action_position;        // (K, D)
  torch::nn::ModuleList expert{nullptr};
  torch::nn::LayerNorm expert_ln{nullptr};
  torch::nn::Linear action_out{nullptr};
};
TORCH_MODULE(PolicyModel);

std::int64_t count_parameters(torch::nn::Module& module, bool trainable_only = false);
bool all_finite(torch::nn::Module& module);

// uint8 pixels (B, S, S, 3) from a contiguous buffer of B frames.
torch::Tensor pixels_tensor(const std::uint8_t* data, int batch, int size);

// --- Checkpoints -----------------------------------------------------------
// One file (torch archive): "meta" (JSON text: format, step, variant, model
// and train configs, tokenizer, normalisers, tasks, instructions, loss),
// "model", optionally "optimizer" and "ema". Written with write_atomically.
inline constexpr const char* kCheckpointFormat = "clap-native-policy/1";

void save_checkpoint(const std::filesystem::path& path, const nlohmann::json& meta,
                     PolicyModel& model, torch::optim::Optimizer* optimizer, PolicyModel* ema);

// Reads only the metadata. Throws CheckpointError.
nlohmann::json read_checkpoint_meta(const std::filesystem::path& path);
// A freshly initialised model shaped by a checkpoint's metadata.
PolicyModel build_model(const nlohmann::json& meta);
// Restores weights (and optimizer / EMA state when given) into models built
// by build_model. Throws CheckpointError (unreadable, non-finite weights).
void load_checkpoint_into(const std::filesystem::path& path, PolicyModel& model,
                          torch::optim::Optimizer* optimizer, PolicyModel* ema);

struct LoadedCheckpoint {
  nlohmann::json meta;
  PolicyModel model{nullptr};
  PolicyModel ema{nullptr};  // null unless saved
};
LoadedCheckpoint load_checkpoint(const std::filesystem::path& path);

// Encoder pretraining's read-out: one learned query per object slot (cup,
// pad, four blocks) attends over the visual tokens and a linear map of the
// attended tokens gives the labels, the way the policy's attention reads
// the tokens. Measured on held-out episodes it still recalls training
// layouts rather than locating blocks (docs/results.md); the dense keypoint
// targets below are what carries over. It is kept as the label loss's
// read-out and as that measurement.
struct LabelHeadImpl : torch::nn::Module {
  LabelHeadImpl(int width, int heads, int labels);
  torch::Tensor forward(const torch::Tensor& visual);  // (B, L, D) -> (B, labels)
  torch::Tensor queries;  // (1, kSlots, D)
  Attention attn{nullptr};
  torch::nn::Linear out{nullptr};
  static constexpr int kSlots = 6;
};
TORCH_MODULE(LabelHead);

// Spatial soft-argmax inside each token's cell: logits (N, K, M, M) over an
// M x M map cut into g x g cells -> per cell and map the expected image
// (x, y) in [-1, 1] (pixel centres) under the softmax over the cell's
// positions, and the log-sum-exp of its logits less the log of the cell's
// area (a flat map reads 0): (N, g*g, 3K), the K x's, then y's, then strengths.
torch::Tensor cell_keypoints(const torch::Tensor& logits, int g);

// Object peaks (ModelConfig::object_tokens): from one camera's maps 0
// (blocks), 1 (pad) and 2 (cup tip), logits (B, K >= 3, M, M), the block
// map's `blocks` strongest positions that are the maximum of their 3 x 3
// neighbourhood, then the pad map's and the cup tip map's strongest: P =
// blocks + 2 peaks, each placed by a soft-argmax over its 3 x 3
// neighbourhood (sub-pixel; nothing is averaged with a block two map pixels
// away, unlike a cell's soft-argmax).
struct ObjectPeaks {
  torch::Tensor index;     // (B, P) int64 flat map position (row * M + col) of each peak
  torch::Tensor xy;        // (B, P, 2) image (x, y) in [-1, 1], pixel centres as cell_keypoints
  torch::Tensor heat;      // (B, P) sigmoid of the peak's logit: the map's belief an object is there
  torch::Tensor kind;      // (P) int64: 0 block, 1 pad, 2 cup tip
};
ObjectPeaks object_peaks(const torch::Tensor& logits, int blocks);
// The maps' values (B, C, M, M) at each peak: (B, P, C) float.
torch::Tensor values_under_peaks(const ObjectPeaks& peaks, const torch::Tensor& maps);
// ModelConfig::true_object_positions: peaks at the simulator's objects,
// from privileged labels (N, kPrivilegedLabelDim) projected through the head
// camera (head_camera_points): the first `blocks` blocks in the labels'
// order, the pad, the cup tip. An object in the image has heat 1 and the
// M x M map pixel under it as its index; one out of view or absent has heat 0
// and sits at the image centre. yaw_under: the true yaw harmonics in the yaw
// maps' layout (yaw_targets; zeros where untaught), (N, P, kYawMaps).
struct TrueObjects {
  ObjectPeaks peaks;
  torch::Tensor yaw_under;
  torch::Tensor in_view;  // (N, P) bool
};
TrueObjects true_objects_of(const torch::Tensor& labels, int blocks, std::int64_t map_size);
// The yaw head's maps (ModelConfig::object_yaw), in this order: a block's
// cos 4 psi, sin 4 psi, then the pad's cos 2 psi, sin 2 psi, cos 4 psi,
// sin 4 psi (psi the world yaw; the harmonics of transforms.h's
// privileged_labels, which respect each object's symmetry).
inline constexpr std::int64_t kYawMaps = 6;
inline constexpr std::int64_t kBlockYawMap = 0;  // and 1
inline constexpr std::int64_t kPadYawMap = 2;    // to 5
// One row per peak: x, y, heat, kind one-hot (3), with yaw (B, kYawMaps, M,
// M) given the yaw maps under the peak that belong to its kind (a block's
// two, the pad's four, zeros for the rest and for the cup tip: kYawMaps
// values), with turn also object_turns' kTurnValues, then the features
// (B, C, M, M) under the peak: (B, P, 6 [+ 6 [+ 3]] + C).
torch::Tensor object_token_inputs(const ObjectPeaks& peaks, const torch::Tensor& features,
                                  const torch::Tensor& yaw = {}, bool turn = false);
// The same at the simulator's true objects (ModelConfig::true_object_positions),
// with their true yaw when `yaw` (the yaw head is not read). An absent
// block takes no part in the cup tip's turn.
torch::Tensor true_object_token_inputs(const TrueObjects& objects, const torch::Tensor& features, bool yaw,
                                       bool turn);
// The turn each block needs to reach its slot (ModelConfig::object_turn),
// from the yaw maps under the peaks (B, P, kYawMaps): per block peak the
// pad's four-fold yaw less the block's, as cos 4d, sin 4d and d / 45 deg
// (d in -45..45 deg); zeros for the pad; for the cup tip, the turns of the
// block peaks weighted by a softmax of their nearness to it (the held
// block's). (B, P, kTurnValues).
inline constexpr std::int64_t kTurnValues = 3;
torch::Tensor object_turns(const ObjectPeaks& peaks, const torch::Tensor& yaw_under);

// Encoder pretraining (trainer.cpp). privileged_labels' blocks start at this column.
inline constexpr std::int64_t kLabelBlocks = 9;
struct LabelLoss {
  torch::Tensor loss;         // mean squared standardised error
  double block_xy_sq_m2 = 0;  // sum of squared block x/y errors (metres^2), matched blocks
  double block_xy_count = 0;  // how many x/y values that sum holds
};
// Squared error over the cup and pad labels, plus the blocks matched to the
// predicted slots by the permutation (of 24) with the lowest error:
// identical blocks have no order, so the encoder is not asked for one.
// pred, target: (B, kPrivilegedLabelDim) standardised; have: bool, same
// shape; scale: per-column standard deviation (metres for x, y). The
// block_xy figures are filled only when `measure` (they cost two syncs).
LabelLoss label_loss(const torch::Tensor& pred, const torch::Tensor& target,
                     const torch::Tensor& have, const torch::Tensor& scale, bool measure = true);

// Dense pretraining targets (keypoints >= 3): the labels (N, kPrivilegedLabelDim,
// world frame) projected through the simulator's head camera, (N, 6, 2) image
// coordinates in [-1, 1] of the cup tip, the pad centre and four block
// centres, NaN where absent.
inline constexpr std::int64_t kHeatPoints = 6;
torch::Tensor head_camera_points(const torch::Tensor& labels);
// The same points in the wrist camera, which the joints place (forward
// kinematics of the flange, sim::wrist_camera_frame); joints (N, 6) rad. The
// cup tip's row is NaN: it sits at one image point whatever the scene.
torch::Tensor wrist_camera_points(const torch::Tensor& labels, const torch::Tensor& joints);
// The head camera's points in the fovea's window at `zoom`, which the joints
// place (sim::fovea_window); joints (N, 6) rad. Points beyond the window
// have coordinates beyond [-1, 1] and count as out of view.
torch::Tensor fovea_camera_points(const torch::Tensor& head_points, const torch::Tensor& joints, double zoom);
// One camera's keypoint maps 0 (blocks), 1 (pad) and 2 (cup tip):
// weighted binary cross entropy against Gaussians of one map pixel around
// those points, plus the squared distance (in cell widths) from each visible
// point to its map's soft-argmax in the cell holding it (cell_keypoints).
// logits (B, K >= 3, M, M); points (B, kHeatPoints, 2); cells per image side.
torch::Tensor keypoint_heat_loss(const torch::Tensor& logits, const torch::Tensor& points,
                                 std::int64_t cells);
// How far the block keypoint (map 0's soft-argmax in the cell holding each
// in-view block's projected centre) is from that centre, in image pixels,
// one value per block. cells = image_size / patch.
std::vector<double> block_keypoint_errors(const torch::Tensor& logits, const torch::Tensor& points,
                                          int cells, int image_size);
// How far each in-view block's projected centre is from the nearest of the
// `blocks` block peaks of object_peaks(logits, blocks), in image pixels.
std::vector<double> object_block_errors(const torch::Tensor& logits, const torch::Tensor& points, int blocks,
                                        int image_size);
// How far the pad's peak (kind 1) or the cup tip's (kind 2) of
// object_peaks(logits, blocks) is from that object's projected point, in
// image pixels, one value per frame where the point is in view. Throws
// std::invalid_argument for another kind.
std::vector<double> object_landmark_errors(const torch::Tensor& logits, const torch::Tensor& points, int blocks,
                                           int kind, int image_size);

// Pretraining's yaw targets (ModelConfig::object_yaw): per head_camera_points
// row, the yaw maps' values there (N, kHeatPoints, kYawMaps) from the labels
// (N, kPrivilegedLabelDim): the pad's row its four, each block's row its
// two, NaN for the rest (not taught).
torch::Tensor yaw_targets(const torch::Tensor& labels);
// Squared error of the head camera's yaw maps (B, kYawMaps, M, M) against
// those targets on the 3 x 3 map pixels around each in-view point.
torch::Tensor object_yaw_loss(const torch::Tensor& yaw, const torch::Tensor& points, const torch::Tensor& targets);
// How far the yaw read at the object peaks (as the tokens read it) is from
// the labels, degrees, four-fold (0..45): per in-view block at the block
// peak nearest its centre, and the pad at its peak.
struct ObjectYawErrors {
  std::vector<double> block_deg, pad_deg;
};
ObjectYawErrors object_yaw_errors(const torch::Tensor& logits, const torch::Tensor& yaw, const torch::Tensor& points,
                                  const torch::Tensor& targets, int blocks);

// Throws std::invalid_argument naming two instructions that become the same
// tokens when truncated to max_tokens: a multi-task policy must tell them apart.
void require_distinct_instructions(const WordTokenizer& tok, const std::vector<std::string>& texts,
                                   int max_tokens);

}  // namespace clap::policy::detail
