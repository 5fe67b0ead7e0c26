// Inference: the same transform chain as training, built from the
// checkpoint's saved tokenizer and normalisers.
#include "clap/policy/native_policy.h"

#include <ATen/CPUGeneratorImpl.h>

#include <chrono>

#include "clap/common/rng.h"
#include "clap/policy/transforms.h"
#include "model.h"

namespace clap::policy {

using torch::Tensor;

namespace {
CheckpointSummary summarise(const nlohmann::json& meta, torch::nn::Module& model) {
  CheckpointSummary s;
  s.variant = meta.at("variant").get<std::string>();
  s.model = meta.at("model").get<ModelConfig>();
  s.train = meta.at("train").get<TrainConfig>();
  s.step = meta.at("step").get<std::int64_t>();
  s.parameters = detail::count_parameters(model);
  s.tasks = meta.at("tasks").get<std::vector<std::string>>();
  s.instructions = meta.at("instructions").get<std::vector<std::string>>();
  s.last_loss = meta.value("last_loss", 0.0);
  s.ema = meta.value("ema", false);
  return s;
}
}  // namespace

CheckpointSummary read_checkpoint_summary(const std::filesystem::path& checkpoint) {
  const auto meta = detail::read_checkpoint_meta(checkpoint_file(checkpoint));
  auto model = detail::build_model(meta);  // counts parameters without loading weights
  return summarise(meta, *model);
}

struct NativePolicy::Impl {
  Options options;
  CheckpointSummary summary;
  const VariantSpec* variant = nullptr;
  detail::PolicyModel model{nullptr};
  WordTokenizer tokenizer;
  QuantileNormalizer state_norm;
  ChunkNormalizer action_norm;
  std::vector<std::int64_t> text_ids;
  std::vector<std::uint8_t> text_mask;
  std::string cached_instruction;
  at::Generator gen;

  void restart_noise() {
    gen = at::make_generator<at::CPUGeneratorImpl>(derive_seed(options.seed, "inference-noise"));
  }

  // The scene's ground truth as privileged_labels, for the simulation-only
  // diagnostics (`what` names the one asking); a real arm has none, and that
  // is refused by name.
  static const std::vector<float>& simulator_truth(const robot::Observation& obs, const std::string& who,
                                                   const char* what) {
    if (obs.ground_truth.empty())
      throw std::invalid_argument(who + ": this checkpoint " + what +
                                  " (a diagnostic) and the observation has no ground truth: it runs in simulation only");
    return obs.ground_truth;
  }
  static std::vector<float> simulator_labels(const robot::Observation& obs, const std::string& who,
                                             const char* what) {
    return privileged_labels(simulator_truth(obs, who, what));
  }

  // Both cameras resized and through the encoder: V_t (1, L, D), and the head
  // camera's keypoint logits when asked. Call under a NoGradGuard.
  torch::Tensor encode_cameras(const robot::Observation& obs, const char* who,
                               torch::Tensor* keypoint_logits = nullptr, torch::Tensor* yaw_maps = nullptr) {
    if (obs.third_person.empty() || obs.wrist.empty())
      throw std::invalid_argument(std::string(who) + ": the observation lacks a camera image");
    at::set_num_threads(options.threads);
    const int S = summary.model.image_size;
    const auto head = resize_rgb(obs.third_person.rgb.data(), obs.third_person.width, obs.third_person.height, S);
    const auto wrist = resize_rgb(obs.wrist.rgb.data(), obs.wrist.width, obs.wrist.height, S);
    std::vector<std::uint8_t> fovea;
    if (summary.model.fovea_zoom > 0) {
      if (obs.fovea.empty())
        throw std::invalid_argument(std::string(who) + ": this checkpoint reads the fovea (zoom " +
                                    std::to_string(summary.model.fovea_zoom) +
                                    ") and the observation has none: run the robot with fovea_zoom set");
      fovea = resize_rgb(obs.fovea.rgb.data(), obs.fovea.width, obs.fovea.height, S);
    }
    torch::Tensor true_labels;
    if (summary.model.true_object_positions) {
      auto labels = simulator_labels(
          obs, who, "places its object tokens at the simulator's true objects (true_object_positions)");
      true_labels = torch::from_blob(labels.data(), {1, static_cast<std::int64_t>(labels.size())}, torch::kFloat).clone();
    }
    return model->encoder->forward(detail::pixels_tensor(head.data(), 1, S), detail::pixels_tensor(wrist.data(), 1, S),
                                   fovea.empty() ? torch::Tensor() : detail::pixels_tensor(fovea.data(), 1, S),
                                   keypoint_logits, yaw_maps, true_labels);
  }
};

NativePolicy::NativePolicy(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
NativePolicy::~NativePolicy() = default;

std::unique_ptr<NativePolicy> NativePolicy::load(const std::filesystem::path& checkpoint,
                                                 const Options& options) {
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  auto loaded = detail::load_checkpoint(checkpoint_file(checkpoint));
  impl->model = (options.use_ema && !loaded.ema.is_empty()) ? loaded.ema : loaded.model;
  impl->model->eval();
  try {
    impl->summary = summarise(loaded.meta, *impl->model);
    impl->variant = &variant_by_name(impl->summary.variant);
    impl->tokenizer = WordTokenizer::from_json(loaded.meta.at("tokenizer"));
    impl->state_norm = QuantileNormalizer::from_json(loaded.meta.at("state_norm"));
    impl->action_norm = ChunkNormalizer::from_json(loaded.meta.at("action_norm"));
  } catch (const std::exception& e) {
    throw CheckpointError("checkpoint '" + checkpoint.string() + "': bad metadata: " + e.what());
  }
  if (impl->state_norm.dim() != kStateDim || impl->action_norm.at(0).dim() != kActionDim ||
      (impl->action_norm.per_step() && impl->action_norm.steps() != impl->summary.model.chunk))
    throw CheckpointError("checkpoint '" + checkpoint.string() + "': normaliser dimensions differ");
  if (options.euler_steps < 0) throw std::invalid_argument("NativePolicy: euler_steps must be >= 0");
  if (options.euler_steps > 0) impl->model->config.euler_steps = impl->summary.model.euler_steps = options.euler_steps;
  impl->restart_noise();
  return std::unique_ptr<NativePolicy>(new NativePolicy(std::move(impl)));
}

PolicyInfo NativePolicy::info() const {
  PolicyInfo info;
  info.name = "clap-" + impl_->variant->name;
  info.variant = impl_->variant->name;
  info.semantics = impl_->variant->semantics;
  info.chunk_size = impl_->summary.model.chunk;
  return info;
}

const VariantSpec& NativePolicy::variant() const { return *impl_->variant; }
const CheckpointSummary& NativePolicy::summary() const { return impl_->summary; }
const ChunkNormalizer& NativePolicy::action_normalizer() const { return impl_->action_norm; }

void NativePolicy::reset() { impl_->restart_noise(); }

ActionChunk NativePolicy::infer(const robot::Observation& obs) { return infer(obs, nullptr); }

KeypointMaps NativePolicy::keypoint_maps(const robot::Observation& obs) {
  auto& m = *impl_;
  const auto& mc = m.summary.model;
  KeypointMaps out;
  if (mc.keypoints < 3) return out;
  torch::NoGradGuard no_grad;
  torch::Tensor logits, yaw;
  m.encode_cameras(obs, "NativePolicy::keypoint_maps", &logits, &yaw);
  const auto heat = torch::sigmoid(logits[0].narrow(0, 0, 3)).contiguous();
  out.maps = 3;
  out.size = static_cast<int>(heat.size(1));
  out.heat.assign(heat.data_ptr<float>(), heat.data_ptr<float>() + heat.numel());
  if (mc.object_tokens > 0) {
    const auto peaks = detail::object_peaks(logits.narrow(0, 0, 1), mc.object_tokens);
    const auto yaw_under = yaw.defined() ? detail::values_under_peaks(peaks, yaw)[0] : torch::Tensor();
    for (std::int64_t i = 0; i < peaks.kind.size(0); ++i) {
      ObjectPeak peak{static_cast<int>(peaks.kind[i].item<std::int64_t>()), peaks.xy[0][i][0].item<float>(),
                      peaks.xy[0][i][1].item<float>(), peaks.heat[0][i].item<float>()};
      if (yaw.defined() && peak.kind < 2) {
        const auto at = yaw_under[i];
        const auto c = peak.kind == 0 ? detail::kBlockYawMap : detail::kPadYawMap;  // cos, sin of n psi
        const double n = peak.kind == 0 ? 4.0 : 2.0;
        peak.yaw = static_cast<float>(std::atan2(at[c + 1].item<double>(), at[c].item<double>()) / n);
      }
      out.peaks.push_back(peak);
    }
    if (yaw.defined()) {
      const auto turns = detail::object_turns(peaks, yaw_under.unsqueeze(0));  // (1, P, kTurnValues)
      out.held_turn = static_cast<float>(turns[0][peaks.kind.size(0) - 1][2].item<double>() * M_PI / 4);
    }
  }
  return out;
}

ActionChunk NativePolicy::infer(const robot::Observation& obs, AttentionMap* attention) {
  const auto t0 = std::chrono::steady_clock::now();
  auto& m = *impl_;
  const auto& mc = m.summary.model;
  torch::NoGradGuard no_grad;
  const auto visual = m.encode_cameras(obs, "NativePolicy::infer");
  if (obs.instruction != m.cached_instruction || m.text_ids.empty()) {
    m.text_ids = m.tokenizer.encode(obs.instruction, mc.max_text_tokens, &m.text_mask);
    m.cached_instruction = obs.instruction;
  }
  // eq. (2): the state field from the variant's semantics. A reading of
  // unknown regime, or older than max_contact_age_s, is never "held" (u = 1).
  robot::Observation gated = obs;
  if (!(obs.contact.age_s <= m.options.max_contact_age_s))
    gated.contact.regime = ContactRegime::kUnknown;
  const double u = state_suction_field(gated, m.variant->semantics);
  auto state = make_state(obs.q, u);
  m.state_norm.normalize(state.data());

  detail::PolicyInputs in;
  in.visual = visual;
  in.text = torch::from_blob(m.text_ids.data(), {1, mc.max_text_tokens}, torch::kInt64).clone();
  in.text_mask = torch::from_blob(m.text_mask.data(), {1, mc.max_text_tokens}, torch::kUInt8)
                     .to(torch::kBool);
  const std::vector<float> labels =
      mc.true_object_offsets
          ? Impl::simulator_labels(obs, "NativePolicy::infer",
                                   "reads the simulator's true object offsets in its state (true_object_offsets)")
          : std::vector<float>{};
  std::vector<float> goal_slots;
  if (mc.true_goal_slots) {
    const auto slots = true_goal_slots(Impl::simulator_truth(
        obs, "NativePolicy::infer", "reads the simulator's true goal slots in its state (true_goal_slots)"));
    goal_slots.assign(slots.begin(), slots.end());
  }
  std::vector<float> state_row = state_token_input(state, obs.q, mc, labels, goal_slots);
  in.state = torch::from_blob(state_row.data(), {1, static_cast<std::int64_t>(state_row.size())},
                              torch::kFloat).clone();
  in.u = torch::full({1, 1}, u);
  const auto prefix = m.model->encode_prefix(in);  // once per observation, reused by every Euler step
  const auto noise = torch::randn({1, mc.chunk, kActionDim}, m.gen) * m.options.noise_scale;
  const auto actions = m.model->sample(prefix, noise).contiguous();

  ActionChunk chunk;
  chunk.actions.resize(static_cast<std::size_t>(mc.chunk));
  const float* a = actions.data_ptr<float>();
  for (int k = 0; k < mc.chunk; ++k) {
    float row[kActionDim];
    std::copy_n(a + k * kActionDim, kActionDim, row);
    m.action_norm.unnormalize(row, k);
    auto& act = chunk.actions[k];
    for (int j = 0; j < kNumArmJoints; ++j) act.q_target[j] = obs.q[j] + row[j];  // displacement -> absolute
    act.suction = suction_code_from_scalar(row[kNumArmJoints]);                   // eq. (7)
  }
  if (attention) {
    *attention = {};
    if (prefix.attention.defined()) {
      const auto A = prefix.attention[0].to(torch::kFloat).contiguous();  // (H, L)
      attention->heads = static_cast<int>(A.size(0));
      attention->tokens = static_cast<int>(A.size(1));
      attention->grid = mc.image_size / mc.patch;
      attention->weights.assign(A.data_ptr<float>(), A.data_ptr<float>() + A.numel());
    }
  }
  chunk.inference_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return chunk;
}

}  // namespace clap::policy
