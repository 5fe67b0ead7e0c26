// Variant table, presets, validation and the learning-rate schedule.
#include "clap/policy/config.h"

#include "clap/common/names.h"
#include "clap/sim/camera_geometry.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>

namespace clap::policy {

std::string to_string(FusionMode mode) {
  switch (mode) {
    case FusionMode::kPressureQuery: return "pressure-query";
    case FusionMode::kConcatToken: return "concat-token";
    case FusionMode::kZeroed: return "zeroed";
    case FusionMode::kNone: return "none";
  }
  return "?";
}

const std::vector<VariantSpec>& variant_table() {
  // Table II, Sec. IV-C "Variants". no-interrupt and no-patches share the full
  // model; they differ in the runtime (abort) and the data (segments).
  static const std::vector<VariantSpec> table = {
      {"full", "CLAP (full)", StateSemantics::kPressure, FusionMode::kPressureQuery, true, true},
      {"no-interrupt", "w/o real-time interruption", StateSemantics::kPressure,
       FusionMode::kPressureQuery, false, true},
      {"no-fusion", "w/o modal fusion", StateSemantics::kPressure, FusionMode::kConcatToken, true,
       true},
      {"no-feedback", "w/o pressure feedback", StateSemantics::kCommand, FusionMode::kZeroed, false,
       true},
      {"no-patches", "w/o sub-task patches", StateSemantics::kPressure, FusionMode::kPressureQuery,
       true, false},
      {"no-all", "w/o all (pi0.5)", StateSemantics::kCommand, FusionMode::kNone, false, false},
  };
  return table;
}

std::string closest_name(const std::string& name, const std::vector<std::string>& candidates) {
  return clap::closest_name(name, candidates);
}

namespace {
template <class T>
[[noreturn]] void unknown(const std::string& what, const std::string& name,
                          const std::vector<std::string>& names) {
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown " + what + " '" + name + "' (did you mean '" +
                              closest_name(name, names) + "'? valid: " + list + ")");
}
}  // namespace

const VariantSpec& variant_by_name(const std::string& name) {
  std::vector<std::string> names;
  for (const auto& v : variant_table()) {
    if (v.name == name) return v;
    names.push_back(v.name);
  }
  unknown<VariantSpec>("variant", name, names);
}

ModelConfig model_preset(const std::string& name) {
  ModelConfig c;
  c.preset = name;
  if (name == "small") return c;  // defaults: D 128, 96 px, 18 visual + 10 action tokens
  if (name == "tiny") {
    c.image_size = 32;
    c.patch = 8;  // 16 tokens per camera
    c.action_group = 1;
    c.width = 32;
    c.backbone_layers = 1;
    c.expert_layers = 1;
    c.mlp_ratio = 2;
    c.max_text_tokens = 8;
    c.keypoints = 4;
    return c;
  }
  if (name == "base") {  // for a GPU: same code, larger
    c.image_size = 128;
    c.patch = 16;
    c.action_group = 1;
    c.width = 256;
    c.backbone_layers = 4;
    c.expert_layers = 4;
    c.keypoints = 32;
    return c;
  }
  unknown<ModelConfig>("model preset", name, {"tiny", "small", "base"});
}

void validate(const ModelConfig& c) {
  auto need = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("invalid model configuration: " + what);
  };
  need(c.image_size >= 8, "image_size must be >= 8");
  need(c.patch == 8 || c.patch == 16 || c.patch == 32, "patch must be 8, 16 or 32");
  need(c.encoder == "convnet" || c.encoder == "patchify",
       "encoder must be convnet or patchify, got '" + c.encoder + "'");
  need(c.image_size % c.patch == 0, "image_size must be a multiple of patch");
  need(c.keypoints >= 0, "keypoints must be >= 0");
  need(c.keypoints == 0 || c.encoder == "convnet", "keypoints need the convnet encoder");
  need(c.object_tokens >= 0, "object_tokens must be >= 0");
  need(c.object_tokens == 0 || c.keypoints >= 3,
       "object_tokens need keypoints >= 3 (the trained block, pad and cup tip maps)");
  need(!c.object_yaw || c.object_tokens > 0, "object_yaw needs object_tokens > 0 (it is read at their peaks)");
  need(!c.object_turn || c.object_yaw, "object_turn needs object_yaw (the turn is the pad's yaw less a block's)");
  need(sim::is_valid_fovea_zoom(c.fovea_zoom),
       "fovea_zoom must be 0 (no fovea) or in [1, 16]");
  need(c.fovea_zoom == 0.0 || c.encoder == "convnet", "the fovea needs the convnet encoder");
  need(!c.true_object_positions || c.object_tokens > 0,
       "true_object_positions needs object_tokens > 0 (it places them)");
  need(!c.true_object_positions || c.fovea_zoom == 0.0,
       "true_object_positions places the head camera's object tokens only: it takes no fovea");
  need(c.heads >= 1 && c.width % c.heads == 0, "width must be divisible by heads (d_k = D/H)");
  need(c.backbone_layers >= 1 && c.expert_layers >= 1, "need at least one layer of each");
  need(c.mlp_ratio >= 1 && c.max_text_tokens >= 1, "mlp_ratio and max_text_tokens must be >= 1");
  need(c.chunk >= 1 && c.euler_steps >= 1, "chunk and euler_steps must be >= 1");
  need(c.action_group >= 1 && c.chunk % c.action_group == 0,
       "action_group must be >= 1 and divide chunk");
}

std::string to_string(EncoderMode mode) {
  return mode == EncoderMode::kPretrained ? "pretrained" : "end-to-end";
}

EncoderMode encoder_mode_from_string(const std::string& name) {
  if (name == "pretrained") return EncoderMode::kPretrained;
  if (name == "end-to-end") return EncoderMode::kEndToEnd;
  unknown<EncoderMode>("encoder mode", name, {"pretrained", "end-to-end"});
}

std::string to_string(ActionNormalisation how) {
  switch (how) {
    case ActionNormalisation::kPerStep: return "per-step";
    case ActionNormalisation::kCompanded: return "companded";
    case ActionNormalisation::kPooled: break;
  }
  return "pooled";
}

ActionNormalisation action_normalisation_from_string(const std::string& name) {
  if (name == "pooled") return ActionNormalisation::kPooled;
  if (name == "per-step") return ActionNormalisation::kPerStep;
  if (name == "companded") return ActionNormalisation::kCompanded;
  unknown<ActionNormalisation>("action normalisation", name, {"pooled", "per-step", "companded"});
}

TrainConfig train_preset(const std::string& name) {
  TrainConfig c;
  c.preset = name;
  // quick and paper train on frozen, cached tokens of an encoder pretrained
  // on the simulator's labels: on 2 CPU cores that is what lets the paper's
  // 30k x 96 samples fit in an hour (bench/policy_bench, docs/results.md).
  c.encoder = EncoderMode::kPretrained;
  if (name == "quick") {
    c.pretrain_steps = 1000;
    return c;
  }
  // The paper's counts (Sec. IV-A). Its peak 2.5e-5 fine-tunes a pretrained
  // 3B model; kept verbatim here so the preset means what the paper says.
  if (name == "paper") {
    c.steps = 30000;
    c.batch = 96;
    c.warmup = 1000;
    c.peak_lr = 2.5e-5;
    c.end_lr = 2.5e-6;
    c.decay_steps = 30000;
    c.checkpoint_every = 1000;
    c.pretrain_steps = 2000;
    return c;
  }
  // smoke: seconds, the tests' preset: a 36 k-parameter model on tiny data
  // tolerates (and needs, to move in 40 steps) a peak of 2e-3.
  if (name == "smoke") {
    c.model = "tiny";
    c.steps = 40;
    c.batch = 8;
    c.warmup = 4;
    c.peak_lr = 2e-3;
    c.end_lr = 2e-4;
    c.decay_steps = 40;
    c.stride = 2;
    c.bf16 = false;
    c.encoder = EncoderMode::kEndToEnd;  // seconds, and data without labels works too
    c.pretrain_steps = 20;
    c.checkpoint_every = 10;
    return c;
  }
  unknown<TrainConfig>("training preset", name, {"smoke", "quick", "paper"});
}

void validate(const TrainConfig& c) {
  auto need = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("invalid training configuration: " + what);
  };
  (void)variant_by_name(c.variant);
  (void)model_preset(c.model);
  need(c.steps >= 1 && c.batch >= 1, "steps and batch must be >= 1");
  need(c.warmup >= 0 && c.decay_steps >= c.warmup, "need 0 <= warmup <= decay_steps");
  need(c.peak_lr > 0 && c.end_lr >= 0 && c.end_lr <= c.peak_lr, "need 0 <= end_lr <= peak_lr");
  need(c.grad_clip > 0, "grad_clip must be > 0");
  need(c.ema_decay >= 0 && c.ema_decay < 1, "ema_decay must be in [0, 1)");
  need(c.head_grid_dropout >= 0 && c.head_grid_dropout < 1, "head_grid_dropout must be in [0, 1)");
  need(c.state_offset_rad >= 0 && c.state_offset_rad <= kMaxStateOffsetRad,
       "state_offset_rad must be in [0, " + std::to_string(kMaxStateOffsetRad) + "] rad");
  need(c.state_offset_share > 0 && c.state_offset_share <= 1, "state_offset_share must be in (0, 1]");
  need(c.approach_weight > 0, "approach_weight must be > 0 (1: every step alike)");
  need(c.approach_window >= 0, "approach_window must be >= 0 steps");
  need(sim::is_valid_fovea_zoom(c.fovea_zoom),
       "fovea_zoom must be 0 (no fovea) or in [1, 16]");
  need(c.stride >= 1 && c.threads >= 1, "stride and threads must be >= 1");
  need(c.checkpoint_every >= 1, "checkpoint_every must be >= 1");
  need(c.task.empty() || c.task == "P1" || c.task == "P2" || c.task == "P4",
       "task must be P1, P2 or P4 (or empty for multi-task), got '" + c.task + "'");
}

double learning_rate(const TrainConfig& c, std::int64_t step) {
  const double init = c.peak_lr / static_cast<double>(c.warmup + 1);
  if (step < c.warmup)
    return init + (c.peak_lr - init) * static_cast<double>(step) / static_cast<double>(c.warmup);
  const std::int64_t span = std::max<std::int64_t>(1, c.decay_steps - c.warmup);
  const double progress = std::min(1.0, static_cast<double>(step - c.warmup) / span);
  return c.end_lr + (c.peak_lr - c.end_lr) * 0.5 * (1.0 + std::cos(std::numbers::pi * progress));
}

void to_json(nlohmann::json& j, const ModelConfig& c) {
  j = {{"preset", c.preset},       {"image_size", c.image_size},
       {"encoder", c.encoder},
       {"patch", c.patch},         {"width", c.width},
       {"heads", c.heads},         {"backbone_layers", c.backbone_layers},
       {"expert_layers", c.expert_layers}, {"mlp_ratio", c.mlp_ratio},
       {"max_text_tokens", c.max_text_tokens}, {"chunk", c.chunk},
       {"action_group", c.action_group}, {"keypoints", c.keypoints},
       {"object_tokens", c.object_tokens}, {"object_yaw", c.object_yaw},
       {"object_turn", c.object_turn},     {"tool_state", c.tool_state},       {"euler_steps", c.euler_steps}};
  if (c.fovea_zoom > 0) j["fovea_zoom"] = c.fovea_zoom;  // absent: older readers see no change
  if (c.true_object_positions) j["true_object_positions"] = true;
  if (c.true_object_offsets) j["true_object_offsets"] = true;
  if (c.true_goal_slots) j["true_goal_slots"] = true;
}

void from_json(const nlohmann::json& j, ModelConfig& c) {
  c.preset = j.at("preset").get<std::string>();
  c.image_size = j.at("image_size");
  c.patch = j.at("patch");
  c.encoder = j.value("encoder", std::string("patchify"));  // the only encoder before "convnet"
  c.width = j.at("width");
  c.heads = j.at("heads");
  c.backbone_layers = j.at("backbone_layers");
  c.expert_layers = j.at("expert_layers");
  c.mlp_ratio = j.at("mlp_ratio");
  c.max_text_tokens = j.at("max_text_tokens");
  c.chunk = j.at("chunk");
  c.action_group = j.value("action_group", 1);  // checkpoints before grouping: one per action
  c.euler_steps = j.at("euler_steps");
  c.keypoints = j.value("keypoints", 0);  // checkpoints before keypoints had none
  c.object_tokens = j.value("object_tokens", 0);  // nor object tokens
  c.tool_state = j.value("tool_state", false);    // nor the tool pose in the state
  c.object_yaw = j.value("object_yaw", false);    // nor yaw in the object tokens
  c.object_turn = j.value("object_turn", false);  // nor the turn each block needs
  c.fovea_zoom = j.value("fovea_zoom", 0.0);       // nor a fovea
  c.true_object_positions = j.value("true_object_positions", false);
  c.true_object_offsets = j.value("true_object_offsets", false);
  c.true_goal_slots = j.value("true_goal_slots", false);
}

void to_json(nlohmann::json& j, const TrainConfig& c) {
  j = {{"preset", c.preset},
       {"model", c.model},
       {"variant", c.variant},
       {"task", c.task},
       {"steps", c.steps},
       {"batch", c.batch},
       {"warmup", c.warmup},
       {"peak_lr", c.peak_lr},
       {"end_lr", c.end_lr},
       {"decay_steps", c.decay_steps},
       {"beta1", c.beta1},
       {"beta2", c.beta2},
       {"eps", c.eps},
       {"weight_decay", c.weight_decay},
       {"grad_clip", c.grad_clip},
       {"ema_decay", c.ema_decay},
       {"seed", c.seed},
       {"stride", c.stride},
       {"threads", c.threads},
       {"bf16", c.bf16},
       {"encoder", to_string(c.encoder)},
       {"pretrain_steps", c.pretrain_steps}, {"keypoints", c.keypoints},
       {"object_tokens", c.object_tokens}, {"tool_state", c.tool_state},
       {"object_yaw", c.object_yaw},       {"object_turn", c.object_turn},
       {"wrist_keypoints", c.wrist_keypoints},
       {"head_grid_dropout", c.head_grid_dropout},
       {"state_offset_rad", c.state_offset_rad},
       {"state_offset_share", c.state_offset_share},
       {"approach_weight", c.approach_weight},
       {"approach_window", c.approach_window},
       {"action_normalisation", to_string(c.action_normalisation)},
       {"fovea_zoom", c.fovea_zoom},
       {"true_object_positions", c.true_object_positions},
       {"true_object_offsets", c.true_object_offsets},
       {"true_goal_slots", c.true_goal_slots},
       {"checkpoint_every", c.checkpoint_every}};
}

void from_json(const nlohmann::json& j, TrainConfig& c) {
  c.preset = j.at("preset").get<std::string>();
  c.model = j.at("model").get<std::string>();
  c.variant = j.at("variant").get<std::string>();
  c.task = j.at("task").get<std::string>();
  c.steps = j.at("steps");
  c.batch = j.at("batch");
  c.warmup = j.at("warmup");
  c.peak_lr = j.at("peak_lr");
  c.end_lr = j.at("end_lr");
  c.decay_steps = j.at("decay_steps");
  c.beta1 = j.at("beta1");
  c.beta2 = j.at("beta2");
  c.eps = j.at("eps");
  c.weight_decay = j.at("weight_decay");
  c.grad_clip = j.at("grad_clip");
  c.ema_decay = j.at("ema_decay");
  c.seed = j.at("seed");
  c.stride = j.at("stride");
  c.threads = j.at("threads");
  c.bf16 = j.at("bf16");
  c.encoder = encoder_mode_from_string(j.at("encoder").get<std::string>());
  c.pretrain_steps = j.at("pretrain_steps");
  c.keypoints = j.value("keypoints", -1);
  c.object_tokens = j.value("object_tokens", -1);
  c.tool_state = j.value("tool_state", -1);
  c.object_yaw = j.value("object_yaw", -1);
  c.object_turn = j.value("object_turn", -1);
  c.wrist_keypoints = j.value("wrist_keypoints", false);
  c.head_grid_dropout = j.value("head_grid_dropout", 0.0);  // runs before it had none
  c.state_offset_rad = j.value("state_offset_rad", 0.0);  // runs before it had none
  c.state_offset_share = j.value("state_offset_share", 0.5);
  c.approach_weight = j.value("approach_weight", 1.0);  // runs before it had none
  c.approach_window = j.value("approach_window", 15);
  c.action_normalisation =  // runs before it were pooled
      action_normalisation_from_string(j.value("action_normalisation", std::string("pooled")));
  c.fovea_zoom = j.value("fovea_zoom", 0.0);
  c.true_object_positions = j.value("true_object_positions", false);
  c.true_object_offsets = j.value("true_object_offsets", false);
  c.true_goal_slots = j.value("true_goal_slots", false);
  c.checkpoint_every = j.at("checkpoint_every");
}

}  // namespace clap::policy
