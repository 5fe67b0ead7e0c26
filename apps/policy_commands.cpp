// `clap train`, `clap policy info`, `clap policy infer`: the native
// pressure-aware policy (src/policy).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <numbers>
#include <optional>
#include <nlohmann/json.hpp>

#include "clap/data/analysis.h"
#include "clap/data/episode_io.h"
#include "clap/policy/chunk_tracking.h"
#include "clap/policy/config.h"
#include "clap/policy/native_policy.h"
#include "clap/policy/suction_timing.h"
#include "clap/policy/transforms.h"
#include "clap/policy/turn_reading.h"
#include "clap/sim/camera_geometry.h"
#include "clap/sim/scene_spec.h"
#include "clap/viz/image_io.h"
#include "command_registry.h"
#include "clap/policy/synthetic.h"

namespace {

using clap::cli::CommandError;
namespace policy = clap::policy;

struct TrainArgs {
  std::string data, validation, out, variant = "full", preset = "quick", task, model, encoder, action_norm, init_from;
  std::int64_t steps = 0, pretrain_steps = -1;
  int batch = 0, threads = 0, keypoints = -1, object_tokens = -1, tool_state = -1, object_yaw = -1,
      object_turn = -1;
  std::uint64_t seed = 0;
  double ema = -1, lr = 0, head_grid_dropout = -1, fovea_zoom = 0;
  std::optional<double> approach_weight, state_offset_rad, state_offset_share;
  std::optional<int> approach_window;
  bool resume = false, fp32 = false, wrist_keypoints = false, true_object_positions = false,
       true_object_offsets = false, true_goal_slots = false;
};

void run_train(const TrainArgs& a) {
  policy::TrainOptions o;
  if (!a.init_from.empty()) {
    if (a.resume)
      throw CommandError("--init-from starts a new run from a checkpoint; --resume continues OUT's own: give one");
    // What builds the model, and what the weights' inputs and outputs mean, come with the checkpoint;
    // only the goal slots may be added (through new inputs that start at zero).
    const bool shapes_model = !a.model.empty() || !a.encoder.empty() || !a.action_norm.empty() ||
                              a.variant != "full" || a.keypoints >= 0 || a.object_tokens >= 0 ||
                              a.tool_state >= 0 || a.object_yaw >= 0 || a.object_turn >= 0 || a.fovea_zoom > 0 ||
                              a.wrist_keypoints || a.true_object_positions || a.true_object_offsets;
    if (shapes_model)
      throw CommandError(
          "--init-from: the model, variant, encoder, action normalisation and object-token options come with the "
          "checkpoint; leave them out (only --true-goal-slots may be added)");
    try {
      o.init_from = clap::policy::checkpoint_file(a.init_from);
    } catch (const std::exception& e) {
      throw CommandError(std::string("--init-from: ") + e.what());
    }
    if (!std::filesystem::exists(o.init_from))
      throw CommandError("--init-from: no checkpoint at '" + o.init_from.string() + "'");
  }
  try {
    o.config = policy::train_preset(a.preset);
    o.config.variant = policy::variant_by_name(a.variant).name;
    if (!a.model.empty()) o.config.model = a.model;
    if (!a.encoder.empty()) o.config.encoder = policy::encoder_mode_from_string(a.encoder);
    if (a.steps > 0) o.config.steps = a.steps, o.config.decay_steps = std::max(a.steps, o.config.warmup);
    if (a.batch > 0) o.config.batch = a.batch;
    if (a.pretrain_steps >= 0) o.config.pretrain_steps = a.pretrain_steps;
    if (a.keypoints >= 0) o.config.keypoints = a.keypoints;
    if (a.object_tokens >= 0) o.config.object_tokens = a.object_tokens;
    if (a.tool_state >= 0) o.config.tool_state = a.tool_state;
    if (a.object_yaw >= 0) o.config.object_yaw = a.object_yaw;
    if (a.object_turn >= 0) o.config.object_turn = a.object_turn;
    if (a.wrist_keypoints) o.config.wrist_keypoints = true;
    if (a.threads > 0) o.config.threads = a.threads;
    if (a.lr > 0) o.config.peak_lr = a.lr, o.config.end_lr = a.lr / 10;
    if (a.ema >= 0) o.config.ema_decay = a.ema;
    if (a.head_grid_dropout >= 0) o.config.head_grid_dropout = a.head_grid_dropout;
    if (a.state_offset_rad) o.config.state_offset_rad = *a.state_offset_rad;
    if (a.state_offset_share) o.config.state_offset_share = *a.state_offset_share;
    if (a.approach_weight) o.config.approach_weight = *a.approach_weight;
    if (a.approach_window) o.config.approach_window = *a.approach_window;
    if (!a.action_norm.empty()) o.config.action_normalisation = policy::action_normalisation_from_string(a.action_norm);
    o.config.fovea_zoom = a.fovea_zoom;
    o.config.true_object_positions = a.true_object_positions;
    o.config.true_object_offsets = a.true_object_offsets;
    o.config.true_goal_slots = a.true_goal_slots;
    if (a.fp32) o.config.bf16 = false;
    o.config.seed = a.seed;
    o.config.task = a.task;
    policy::validate(o.config);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  // A resumed run trains on to the step count it started with: the preset's
  // (the default preset's, when none is given) would silently lengthen a run
  // started with --steps. --steps given to the resume lengthens it on purpose.
  const auto own = std::filesystem::path(a.out) / "checkpoint.pt";
  if (a.resume && !std::filesystem::exists(own)) throw CommandError("--resume: no checkpoint at '" + own.string() + "'");
  if (a.resume && a.steps <= 0) {
    try {
      o.config.steps = policy::read_checkpoint_summary(own).train.steps;
    } catch (const policy::CheckpointError& e) {
      throw CommandError(std::string("--resume: ") + e.what());
    }
  }
  o.data_dir = a.data;
  o.validation_dir = a.validation;
  o.out_dir = a.out;
  o.resume = a.resume;
  policy::TrainReport r;
  try {
    r = policy::train(o);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  } catch (const clap::data::EpisodeFormatError& e) {
    throw CommandError(e.what());
  }
  std::printf("trained %s: step %lld, %zu samples, %lld parameters (%lld trainable)\n",
              o.config.variant.c_str(), static_cast<long long>(r.final_step), r.samples,
              static_cast<long long>(r.parameters), static_cast<long long>(r.trainable_parameters));
  std::printf("loss %.4f -> %.4f, %.1f s, %.1f samples/s", r.first_loss, r.last_loss, r.seconds,
              r.samples_per_second);
  if (r.token_frames > 0) std::printf(", tokens cached for %zu distinct frames", r.token_frames);
  if (a.resume && r.encoder_pretrain_seconds > 0) {
    std::printf(", token caching %.1f s (the encoder was pretrained by the first run: its figures are in config.json)",
                r.encoder_pretrain_seconds);
  } else if (!o.init_from.empty() && r.encoder_pretrain_seconds > 0) {
    std::printf(", token caching %.1f s (the encoder came pretrained with %s)", r.encoder_pretrain_seconds,
                o.init_from.c_str());
  } else if (r.encoder_pretrain_seconds > 0) {
    std::printf(", encoder pretraining and caching %.1f s (block x/y RMS error %.1f mm on training frames",
                r.encoder_pretrain_seconds, r.encoder_block_rmse_mm);
    if (r.encoder_block_rmse_mm_held_out > 0)
      std::printf(", %.1f mm on held-out episodes", r.encoder_block_rmse_mm_held_out);
    if (r.encoder_block_keypoint_px_held_out > 0)
      std::printf("; block keypoints %.2f px off there (median; 90th percentile %.2f px)",
                  r.encoder_block_keypoint_px_held_out, r.encoder_block_keypoint_px90_held_out);
    if (r.encoder_wrist_block_keypoint_px_held_out > 0)
      std::printf("; wrist camera %.2f px (90th percentile %.2f px)", r.encoder_wrist_block_keypoint_px_held_out,
                  r.encoder_wrist_block_keypoint_px90_held_out);
    if (r.encoder_object_block_px_held_out > 0)
      std::printf("; nearest block peak %.2f px (90th percentile %.2f px)", r.encoder_object_block_px_held_out,
                  r.encoder_object_block_px90_held_out);
    if (r.encoder_object_pad_px_held_out > 0)
      std::printf("; pad peak %.2f px (%.2f), cup-tip peak %.2f px (%.2f)", r.encoder_object_pad_px_held_out,
                  r.encoder_object_pad_px90_held_out, r.encoder_object_tip_px_held_out,
                  r.encoder_object_tip_px90_held_out);
    if (r.encoder_fovea_pad_px_held_out > 0)
      std::printf("; fovea: nearest block peak %.2f px (%.2f), pad peak %.2f px (%.2f) over %lld frames, "
                  "cup-tip peak %.2f px (%.2f)",
                  r.encoder_fovea_block_px_held_out, r.encoder_fovea_block_px90_held_out,
                  r.encoder_fovea_pad_px_held_out, r.encoder_fovea_pad_px90_held_out,
                  static_cast<long long>(r.encoder_fovea_frames_held_out), r.encoder_fovea_tip_px_held_out,
                  r.encoder_fovea_tip_px90_held_out);
    if (r.encoder_object_block_yaw_deg_held_out > 0)
      std::printf("; yaw at the block peaks %.1f deg off (%.1f), at the pad's %.1f deg (%.1f)",
                  r.encoder_object_block_yaw_deg_held_out, r.encoder_object_block_yaw_deg90_held_out,
                  r.encoder_object_pad_yaw_deg_held_out, r.encoder_object_pad_yaw_deg90_held_out);
    std::printf(")");
  }
  std::printf("\n");
  if (!a.validation.empty())
    std::printf("validation loss %.4f against %.4f on training samples with the same draw (lowest %.4f, at step %lld)\n",
                r.validation_loss, r.validation_training_loss, r.best_validation_loss,
                static_cast<long long>(r.best_validation_step));
  std::printf("output: %s/{checkpoint.pt,config.json,loss.csv,loss.png%s}\n", a.out.c_str(),
              a.validation.empty() ? "" : ",validation.csv");
}

void run_info(const std::string& ckpt) {
  policy::CheckpointSummary s;
  try {
    s = policy::read_checkpoint_summary(ckpt);
  } catch (const policy::CheckpointError& e) {
    throw CommandError(e.what());
  }
  const auto& v = policy::variant_by_name(s.variant);
  nlohmann::json j = {
      {"variant", s.variant},
      {"paper_label", v.paper_label},
      {"semantics", v.semantics == policy::StateSemantics::kPressure ? "pressure (u = 1 - h)" : "command"},
      {"fusion", policy::to_string(v.fusion)},
      {"abort_on_release", v.abort_on_release},
      {"phase_patches", v.phase_patches},
      {"step", s.step},
      {"parameters", s.parameters},
      {"last_loss", s.last_loss},
      {"ema", s.ema},
      {"tasks", s.tasks},
      {"instructions", s.instructions},
      {"model", s.model},
      {"train", s.train}};
  std::cout << j.dump(2) << "\n";
}

// The head-camera attention (mean over heads) as a red overlay on the image.
void write_attention_png(const std::string& path, const clap::robot::Image& head,
                         const policy::AttentionMap& map) {
  if (map.weights.empty())
    throw CommandError("this variant has no pressure-query branch: no attention map to draw");
  const int g = map.grid, per_cam = g * g;
  std::vector<float> mean(per_cam, 0.0f);
  for (int h = 0; h < map.heads; ++h)
    for (int i = 0; i < per_cam; ++i) mean[i] += map.weights[h * map.tokens + i] / map.heads;
  float mx = 1e-12f;
  for (float w : mean) mx = std::max(mx, w);
  clap::robot::Image out = head;
  for (int y = 0; y < head.height; ++y)
    for (int x = 0; x < head.width; ++x) {
      const float w = mean[(y * g / head.height) * g + x * g / head.width] / mx;
      auto* p = &out.rgb[(static_cast<std::size_t>(y) * head.width + x) * 3];
      p[0] = static_cast<std::uint8_t>(p[0] * (1 - 0.6f * w) + 255 * 0.6f * w);
      p[1] = static_cast<std::uint8_t>(p[1] * (1 - 0.6f * w));
      p[2] = static_cast<std::uint8_t>(p[2] * (1 - 0.6f * w));
    }
  clap::viz::write_png(path, out);
}

// The head image with the keypoint heatmaps blended in (blocks red, pad
// green, cup tip blue), the object tokens' peaks as squares in the same
// colours (only those with heat above one half) with the yaw they read, and, when the episode
// carries simulator labels, the true projected points as white crosses.
void write_keypoints_png(const std::string& path, const clap::robot::Image& head,
                         const policy::KeypointMaps& maps, const std::vector<float>* privileged) {
  if (maps.maps == 0) throw CommandError("this checkpoint's model has no keypoint maps (keypoints < 3)");
  // Drawn at least 384 px wide (nearest neighbour): a 96 px frame is too small to read.
  const int scale = std::max(1, 384 / std::max(1, head.width));
  clap::robot::Image out;
  out.width = head.width * scale;
  out.height = head.height * scale;
  out.rgb.resize(static_cast<std::size_t>(out.width) * out.height * 3);
  const int M = maps.size;
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x) {
      auto* p = &out.rgb[(static_cast<std::size_t>(y) * out.width + x) * 3];
      std::copy_n(&head.rgb[(static_cast<std::size_t>(y / scale) * head.width + x / scale) * 3], 3, p);
      const int cell = (y * M / out.height) * M + x * M / out.width;
      for (int c = 0; c < 3; ++c) {
        const float w = 0.8f * maps.heat[static_cast<std::size_t>(c * M * M + cell)];
        p[c] = static_cast<std::uint8_t>(p[c] * (1 - w) + 255 * w);
      }
    }
  for (const auto& peak : maps.peaks) {
    if (peak.heat < 0.5f) continue;
    const int cx = static_cast<int>((peak.x + 1) / 2 * out.width), cy = static_cast<int>((peak.y + 1) / 2 * out.height);
    const int r = 3 * scale;
    for (int d = -r; d <= r; ++d)
      for (const auto& [x, y] : {std::pair{cx + d, cy - r}, std::pair{cx + d, cy + r}, std::pair{cx - r, cy + d},
                                 std::pair{cx + r, cy + d}})
        if (x >= 0 && y >= 0 && x < out.width && y < out.height) {
          auto* p = &out.rgb[(static_cast<std::size_t>(y) * out.width + x) * 3];
          p[0] = p[1] = p[2] = 0;
          p[peak.kind] = 255;
        }
  }
  // The yaw a peak's token reads: a block's (four-fold) as a cross along its
  // faces' normals, the pad's (two-fold) as a line along its axis, drawn on
  // the table plane through the peak (a block's centre height on the table,
  // the pad's surface), 40 mm each way.
  const auto camera = clap::sim::camera_frame(clap::sim::kHeadCameraPose);
  for (const auto& peak : maps.peaks) {
    if (peak.heat < 0.5f || !std::isfinite(peak.yaw)) continue;
    const double z = peak.kind == 0 ? clap::sim::kBlockEdgeM / 2 : clap::sim::kPadThicknessM;
    const auto centre = clap::sim::unproject_to_height(camera, {peak.x, peak.y}, z);
    if (!centre) continue;
    for (int k = 0; k < (peak.kind == 0 ? 4 : 2); ++k) {
      const double a = peak.yaw + k * std::numbers::pi / (peak.kind == 0 ? 2 : 1);
      const auto end = clap::sim::project(camera, {(*centre)[0] + 0.04 * std::cos(a), (*centre)[1] + 0.04 * std::sin(a), z});
      if (!end) continue;
      for (int step = 0; step <= 32; ++step) {
        const double f = step / 32.0;
        const int x = static_cast<int>(((1 - f) * peak.x + f * (*end)[0] + 1) / 2 * out.width);
        const int y = static_cast<int>(((1 - f) * peak.y + f * (*end)[1] + 1) / 2 * out.height);
        if (x < 0 || y < 0 || x >= out.width || y >= out.height) continue;
        auto* p = &out.rgb[(static_cast<std::size_t>(y) * out.width + x) * 3];
        p[0] = p[1] = p[2] = 0;
        p[peak.kind] = 255;
      }
    }
  }
  if (privileged) {
    std::vector<std::array<double, 3>> points;
    const auto& r = *privileged;
    if (r.size() >= 6) points.push_back({r[0], r[1], r[2]}), points.push_back({r[3], r[4], clap::sim::kPadThicknessM});
    for (std::size_t b = 6; b + 3 < r.size(); b += 4) points.push_back({r[b], r[b + 1], r[b + 2]});
    for (const auto& w : points) {
      const auto uv = clap::sim::project(clap::sim::kHeadCameraPose, w);
      if (!uv) continue;
      const int cx = static_cast<int>(((*uv)[0] + 1) / 2 * out.width);
      const int cy = static_cast<int>(((*uv)[1] + 1) / 2 * out.height);
      for (int d = -2 * scale; d <= 2 * scale; ++d)
        for (const auto& [x, y] : {std::pair{cx + d, cy}, std::pair{cx, cy + d}})
          if (x >= 0 && y >= 0 && x < out.width && y < out.height)
            std::fill_n(&out.rgb[(static_cast<std::size_t>(y) * out.width + x) * 3], 3, std::uint8_t{255});
    }
  }
  clap::viz::write_png(path, out);
}

void run_infer(const std::string& ckpt, const std::string& episode, std::int64_t frame,
               const std::string& png, const std::string& keypoints_png, int threads, std::uint64_t seed) {
  std::unique_ptr<policy::NativePolicy> p;
  clap::data::Episode ep;
  clap::robot::Observation obs;
  try {
    p = policy::NativePolicy::load(ckpt, {.threads = threads, .seed = seed});
    ep = clap::data::read_episode(episode);
    if (frame < 0) throw std::out_of_range("--frame must be >= 0");
    obs = policy::observation_from_episode(ep, static_cast<std::size_t>(frame));
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  policy::AttentionMap map;
  const auto chunk = p->infer(obs, &map);
  std::printf("# %s, frame %lld of %s (%zu frames), inference %.1f ms\n", p->info().name.c_str(),
              static_cast<long long>(frame), episode.c_str(), ep.length(), chunk.inference_ms);
  std::printf("# k  q1..q6 target (rad)  suction  | recorded target  code\n");
  for (std::size_t k = 0; k < chunk.actions.size(); ++k) {
    const auto& a = chunk.actions[k];
    std::printf("%2zu", k);
    for (double q : a.q_target) std::printf(" %8.4f", q);
    std::printf("  %d", static_cast<int>(a.suction));
    const std::size_t t = static_cast<std::size_t>(frame) + k;
    if (t < ep.length()) {
      std::printf("  |");
      for (double q : ep.action_arm[t]) std::printf(" %8.4f", q);
      std::printf("  %d", static_cast<int>(ep.action_suction[t]));
    }
    std::printf("\n");
  }
  if (!png.empty()) {
    write_attention_png(png, obs.third_person, map);
    std::printf("# attention map (eq. 4, mean over %d heads) over the head image: %s\n", map.heads,
                png.c_str());
  }
  if (!keypoints_png.empty()) {
    const auto t = static_cast<std::size_t>(frame);
    write_keypoints_png(keypoints_png, obs.third_person, p->keypoint_maps(obs),
                        t < ep.privileged_state.size() ? &ep.privileged_state[t] : nullptr);
    std::printf("# keypoint heatmaps (blocks red, pad green, cup blue; labels white) over the head image: %s\n",
                keypoints_png.c_str());
  }
}

// A checkpoint and a spread of at most max_episodes of a folder's episodes
// (every n-th file, so that each task and kind of episode is in the sample).
struct OpenLoopInputs {
  std::unique_ptr<policy::NativePolicy> policy;
  std::vector<std::filesystem::path> files;
};
// The folder's episode files, `max_episodes` of them spread over it (0: all).
std::vector<std::filesystem::path> spread_episode_files(const std::string& data_dir, int max_episodes) {
  std::vector<std::filesystem::path> files;
  try {
    files = policy::episode_files(data_dir, "");
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  if (max_episodes > 0 && files.size() > static_cast<std::size_t>(max_episodes)) {
    std::vector<std::filesystem::path> every;
    const double step = double(files.size()) / max_episodes;
    for (int i = 0; i < max_episodes; ++i) every.push_back(files[static_cast<std::size_t>(i * step)]);
    files = every;
  }
  return files;
}

OpenLoopInputs open_loop_inputs(const std::string& ckpt, const std::string& data_dir, int max_episodes,
                                int threads, std::uint64_t seed) {
  OpenLoopInputs in;
  try {
    in.policy = policy::NativePolicy::load(ckpt, {.threads = threads, .seed = seed});
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  in.files = spread_episode_files(data_dir, max_episodes);
  return in;
}

// Runs add(episode) over the files, an error naming its file; after each
// file, progress() on one line of stderr ("<file>: <progress> so far").
template <class Add, class Describe>
void over_episodes(const std::vector<std::filesystem::path>& files, Add add, Describe progress) {
  for (const auto& file : files) {
    try {
      add(clap::data::read_episode(file));
    } catch (const std::exception& e) {
      throw CommandError(file.string() + ": " + e.what());
    }
    std::fprintf(stderr, "\r%s: %s so far", file.filename().c_str(), progress().c_str());
  }
  std::fprintf(stderr, "\n");
}

// policy::add_suction_timing over a spread of a folder's episodes; prints,
// per lead L, the quartiles of the first sucking step (K = none in the chunk).
void run_suction_timing(const std::string& ckpt, const std::string& data_dir, int max_episodes,
                        int max_lead, int threads, std::uint64_t seed) {
  auto [p, files] = open_loop_inputs(ckpt, data_dir, max_episodes, threads, seed);
  policy::SuctionTiming timing;
  over_episodes(
      files, [&](const clap::data::Episode& ep) { policy::add_suction_timing(*p, ep, max_lead, timing); },
      [&] { return std::to_string(timing.edges) + " suck edges"; });
  std::printf("# %s: first suck step of the inferred chunk, at L frames before %d recorded suck edges "
              "(%zu episodes); demonstrated: L\n", p->info().name.c_str(), timing.edges, files.size());
  std::printf("# landing: the cup tip at the first sucking step's target against the demonstration's on the "
              "edge, over the chunks that suck (mm)\n");
  std::printf("#  L   q25  median   q75  sucking  landing_lateral_q25  median  q75  landing_height_median\n");
  for (int lead = 0; lead <= max_lead; ++lead) {
    const auto L = static_cast<std::size_t>(lead);
    const auto q = clap::data::quartiles(timing.first_suck_step[L]);
    if (q.count == 0) continue;
    const auto lateral = clap::data::quartiles(timing.landing_lateral_m[L]);
    const auto height = clap::data::quartiles(timing.landing_vertical_m[L]);
    std::printf("%4d %5.1f %7.1f %5.1f %8zu", lead, q.q25, q.median, q.q75, timing.landing_lateral_m[L].size());
    if (lateral.count == 0)
      std::printf("  -\n");
    else
      std::printf(" %20.1f %7.1f %4.1f %22.1f\n", 1e3 * lateral.q25, 1e3 * lateral.median, 1e3 * lateral.q75,
                  1e3 * height.median);
  }
}


// policy::add_joint_tracking over a spread of a folder's episodes; prints, per
// joint, the demonstrated and predicted move over `step` steps of the phase,
// the error, the slope (1: follows, 0: holds still) and the normaliser's range.
void run_joint_tracking(const std::string& ckpt, const std::string& data_dir, const std::string& phase_name,
                        int max_episodes, int step, int stride, int threads, std::uint64_t seed) {
  policy::TrackedPhase phase{};
  try {
    phase = policy::tracked_phase_from_string(phase_name);
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  auto [p, files] = open_loop_inputs(ckpt, data_dir, max_episodes, threads, seed);
  policy::JointTracking tracking;
  over_episodes(
      files, [&](const clap::data::Episode& ep) { policy::add_joint_tracking(*p, ep, phase, step, stride, tracking); },
      [&] { return std::to_string(tracking.frames) + " " + policy::to_string(phase) + " frames"; });
  if (tracking.frames == 0)
    throw CommandError(std::string("no ") + policy::to_string(phase) + " frames in " + data_dir);
  const auto& norm = p->action_normalizer();
  constexpr double kDeg = 180.0 / std::numbers::pi;
  std::printf("# %s: joint moves over %d steps from the current joints at %d %s frames (%zu episodes)\n",
              p->info().name.c_str(), step, tracking.frames, policy::to_string(phase), files.size());
  std::printf("# joint  demonstrated_rms_deg  predicted_rms_deg  error_rms_deg  slope  normaliser_range_deg\n");
  for (std::size_t j = 0; j < clap::kNumArmJoints; ++j)
    std::printf("%7zu %21.2f %18.2f %14.2f %6.2f %21.1f\n", j + 1, kDeg * tracking.demonstrated_rms(j),
                kDeg * tracking.predicted_rms(j), kDeg * tracking.error_rms(j), tracking.slope(j),
                kDeg * norm.range(step, static_cast<int>(j)));
  std::printf("# cup tip (forward kinematics of the targets): demonstrated move %.1f mm rms; error %.1f mm "
              "lateral (%.1f along the demonstrated move, %.1f across it), %.1f mm vertical (rms)\n",
              1e3 * tracking.tip_move_rms(), 1e3 * tracking.tip_lateral_error_rms(),
              1e3 * tracking.tip_along_error_rms(), 1e3 * tracking.tip_across_error_rms(),
              1e3 * tracking.tip_vertical_error_rms());
  if (phase != policy::TrackedPhase::kSetDown) return;
  const auto release = clap::data::quartiles(tracking.planned_release_step);
  const auto let_go = clap::data::quartiles(tracking.planned_let_go_lateral_m);
  std::printf("# planned let-go: the chunk's first released step %.1f (%.1f-%.1f), demonstrated %d; %zu of %d "
              "chunks release, their last sucked target %.1f mm (%.1f-%.1f) from the demonstrated let-go "
              "(lateral, median and quartiles)\n",
              release.median, release.q25, release.q75, step + 1, tracking.planned_let_go_lateral_m.size(),
              tracking.frames, 1e3 * let_go.median, 1e3 * let_go.q25, 1e3 * let_go.q75);
}

// policy::add_turn_reading over a spread of a folder's episodes; prints how
// far the held block's turn, as the encoder reads it, is from the true one.
void run_turn_reading(const std::string& ckpt, const std::string& data_dir, int max_episodes, int stride,
                      int threads, std::uint64_t seed) {
  auto [p, files] = open_loop_inputs(ckpt, data_dir, max_episodes, threads, seed);
  policy::TurnReading reading;
  over_episodes(
      files, [&](const clap::data::Episode& ep) { policy::add_turn_reading(*p, ep, stride, reading); },
      [&] { return std::to_string(reading.frames()) + " carry frames"; });
  if (reading.frames() == 0) throw CommandError("no carry frames in " + data_dir);
  constexpr double kDeg = 180.0 / std::numbers::pi;
  auto errors = reading.abs_errors();
  std::sort(errors.begin(), errors.end());
  const auto at = [&](double q) { return kDeg * errors[static_cast<std::size_t>(q * double(errors.size() - 1))]; };
  std::printf("# %s: the held block's turn to the pad's yaw, read by the object tokens, at %zu carry frames "
              "(%zu episodes)\n", p->info().name.c_str(), reading.frames(), files.size());
  std::printf("# true_turn_rms_deg  error_median_deg  error_q75_deg  error_q90_deg  slope\n");
  std::printf("%19.2f %17.2f %14.2f %14.2f %6.2f\n", kDeg * reading.truth_rms(), at(0.5), at(0.75), at(0.9),
              reading.slope());
}

// The flow-matching loss probe of validation.csv, of any checkpoint on any folder.
void run_loss_probe(const std::string& ckpt, const std::string& data_dir, int max_episodes, int threads) {
  const auto files = spread_episode_files(data_dir, max_episodes);
  policy::LossProbe probe;
  try {
    probe = policy::probe_checkpoint_loss(ckpt, files, threads);
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  std::printf("# %s: flow-matching loss on %zu of the %zu samples of %zu episodes, one fixed draw of noise "
              "and flow times (validation.csv's probe)\n", ckpt.c_str(), probe.probed, probe.samples,
              files.size());
  std::printf("%.4f\n", probe.loss);
}

// The options every open-loop check over a folder of episodes takes.
struct OpenLoopArgs {
  std::string ckpt, data;
  int episodes = 40, threads = 1;
  std::uint64_t seed = 0;
};
void add_open_loop_options(CLI::App& sub, OpenLoopArgs& a, bool flow_noise = true) {
  sub.add_option("checkpoint", a.ckpt, "Checkpoint file or training output folder")->required();
  sub.add_option("--data", a.data, "Folder of HDF5 episodes")->required();
  sub.add_option("--episodes", a.episodes, "Spread this many episodes over the folder (0: all)")
      ->capture_default_str();
  sub.add_option("--threads", a.threads, "Torch threads");
  if (flow_noise) sub.add_option("--seed", a.seed, "Flow-noise seed");
}
struct TimingArgs {
  OpenLoopArgs in;
  int max_lead = 15;
};
struct TurnReadingArgs {
  OpenLoopArgs in;
  int stride = 3;
};
struct TrackingArgs {
  OpenLoopArgs in;
  std::string phase = "carry";
  int step = policy::kExecutedSteps - 1, stride = 3;
};

}  // namespace

CLAP_REGISTER_COMMANDS(policy, [](CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  auto* train = app.add_subcommand("train", "Train the native pressure-aware policy (libtorch)");
  train->add_option("--data", args->data, "Folder of HDF5 episodes")->required();
  train->add_option("--out", args->out, "Output folder (checkpoint.pt, config.json, loss.csv, loss.png)")
      ->required();
  train->add_option("--validation", args->validation,
                    "Folder of held-out HDF5 episodes: every checkpoint probes the loss on them and on "
                    "training samples alike (OUT/validation.csv, loss.png)");
  train->add_option("--variant", args->variant,
                    "full | no-interrupt | no-fusion | no-feedback | no-patches | no-all");
  train->add_option("--preset", args->preset, "smoke | quick | paper");
  train->add_option("--task", args->task, "Train on one task only (P1, P2, P4); default: all (multi-task)");
  train->add_option("--model", args->model, "Model size preset: tiny | small | base");
  train->add_option("--encoder", args->encoder, "end-to-end | pretrained (frozen, tokens cached)");
  train->add_option("--steps", args->steps,
                    "Override the preset's step count (with --resume: lengthen the run to this step; default: the run's own)");
  train->add_option("--batch", args->batch, "Override the preset's batch size");
  train->add_option("--pretrain-steps", args->pretrain_steps,
                    "Override the encoder's pretraining steps (--encoder pretrained)");
  train->add_option("--keypoints", args->keypoints,
                    "Override the model's soft-argmax keypoint maps per camera (0 = none)");
  train->add_option("--object-tokens", args->object_tokens,
                    "Override the model's object tokens: the head camera's N strongest block peaks, "
                    "plus pad and cup tip (0 = none)");
  train->add_option("--tool-state", args->tool_state,
                    "1: the state token also gets the cup pose by forward kinematics; 0: q and u only (the default)")
      ->check(CLI::Range(0, 1));
  train->add_option("--object-yaw", args->object_yaw,
                    "1: the object tokens also carry the blocks' and the pad's yaw, read by a pretrained yaw head; "
                    "0: position only (the default)")
      ->check(CLI::Range(0, 1));
  train->add_option("--object-turn", args->object_turn,
                    "1: the object tokens also carry each block's turn to the pad's yaw, and the cup tip's "
                    "that of the block it holds (needs --object-yaw 1); 0: not (the default)")
      ->check(CLI::Range(0, 1));
  train->add_flag("--wrist-keypoints", args->wrist_keypoints,
                  "Also teach the wrist camera's keypoint maps in encoder pretraining");
  train->add_option("--lr", args->lr, "Override the peak learning rate (end = peak / 10)");
  train->add_option("--ema", args->ema, "EMA decay (0 = off, the paper's setting)");
  train->add_option("--head-grid-dropout", args->head_grid_dropout,
                    "Chance per training sample that the head camera's grid tokens are hidden, so the sample "
                    "is learnt from the object tokens and the wrist camera (0 = off, the default)");
  train->add_option("--state-offset", args->state_offset_rad,
                    "Standard deviation, rad per joint, of a joint offset added to the state of a share of each "
                    "batch, the targets moved to end where the demonstration went, so the aim must come from "
                    "the images (0 = off, the default; 0.02 moves the cup about 12 mm, and measured there it does "
                    "not teach the aim: docs/results.md, run SO2)");
  train->add_option("--state-offset-share", args->state_offset_share,
                    "Share of each batch that --state-offset moves (default " +
                        std::to_string(policy::TrainConfig{}.state_offset_share).substr(0, 4) + ")");
  train->add_option("--approach-weight", args->approach_weight,
                    "Loss weight of the chunk steps that end an approach: those within --approach-window steps "
                    "before a change of the suction target (1 = every step alike, the default)");
  train->add_option("--approach-window", args->approach_window,
                    "Steps before a suction change that --approach-weight weighs (default " +
                        std::to_string(policy::TrainConfig{}.approach_window) + ")");
  train->add_option("--action-norm", args->action_norm,
                    "How the chunk targets are scaled: pooled (one range per joint over every chunk step, the "
                    "default, pi0.5's), per-step (each chunk step by its own spread) or companded (pooled over "
                    "joint moves on a logarithmic scale beyond a few degrees)")
      ->check(CLI::IsMember({"pooled", "per-step", "companded"}));
  train->add_option("--fovea-zoom", args->fovea_zoom,
                    "Also read the fovea, the head camera's window around the cup, at this zoom; the episodes "
                    "must be recorded with clap collect --fovea-zoom and the same zoom (0 = off, the default)");
  train->add_flag("--true-object-positions", args->true_object_positions,
                  "Diagnostic, simulation only: place the head camera's object tokens at the simulator's true "
                  "objects (and yaw) instead of the encoder's peaks, an upper bound for perfect perception");
  train->add_flag("--true-object-offsets", args->true_object_offsets,
                  "Diagnostic, simulation only: the state token also gets where the pad and each block are from "
                  "the cup tip in the arm's base frame, from the simulator's ground truth");
  train->add_flag("--true-goal-slots", args->true_goal_slots,
                  "Diagnostic, simulation only: the state token also gets where each of the task's goal slots is "
                  "from the cup tip and whether a block fills it, from the simulator's ground truth; with "
                  "--init-from, added to the checkpoint's model through inputs that start at zero");
  train->add_option("--threads", args->threads, "Torch threads");
  train->add_option("--seed", args->seed, "Root seed");
  train->add_flag("--fp32", args->fp32, "Train in float32 instead of bf16 autocast");
  train->add_flag("--resume", args->resume, "Continue from OUT/checkpoint.pt");
  train->add_option("--init-from", args->init_from,
                    "Fine-tune: start from this checkpoint's weights (file or training folder), with its model, "
                    "variant, encoder, tokenizer and normalisers, and a fresh optimiser and schedule "
                    "(--steps, --lr); a pretrained encoder is not pretrained again. Only --true-goal-slots may "
                    "add to the model");
  train->callback([args] { run_train(*args); });

  auto* pol = app.add_subcommand("policy", "Inspect and run native policy checkpoints");
  pol->require_subcommand(1);
  auto info_ckpt = std::make_shared<std::string>();
  auto* info = pol->add_subcommand("info", "Variant, sizes, training state of a checkpoint");
  info->add_option("checkpoint", *info_ckpt, "Checkpoint file or training output folder")->required();
  info->callback([info_ckpt] { run_info(*info_ckpt); });

  auto synth = std::make_shared<std::pair<std::string, int>>("", 4);
  auto* sy = pol->add_subcommand("synth-episodes",
                                 "Write synthetic demonstrations (HDF5) to smoke-test training without a simulator");
  sy->add_option("--out", synth->first, "Output folder")->required();
  sy->add_option("--count", synth->second, "Episodes")->check(CLI::PositiveNumber);
  sy->callback([synth] {
    std::filesystem::create_directories(synth->first);
    for (int i = 0; i < synth->second; ++i) {
      const auto path = std::filesystem::path(synth->first) / ("synthetic_" + std::to_string(i) + ".h5");
      clap::data::write_episode(path, policy::synthetic_episode(static_cast<std::uint64_t>(i), 90, 96));
    }
    std::printf("wrote %d synthetic 90-frame episodes (96 px) to %s\n", synth->second, synth->first.c_str());
  });

  struct InferArgs {
    std::string ckpt, episode, png, keypoints_png;
    std::int64_t frame = 0;
    int threads = 1;
    std::uint64_t seed = 0;
  };
  auto ia = std::make_shared<InferArgs>();
  auto* infer = pol->add_subcommand("infer", "Predict the 50-step chunk at one frame of an episode");
  infer->add_option("checkpoint", ia->ckpt, "Checkpoint file or training output folder")->required();
  infer->add_option("--episode", ia->episode, "HDF5 episode file")->required();
  infer->add_option("--frame", ia->frame, "Frame index");
  infer->add_option("--attention-png", ia->png, "Write the pressure query's attention over the head image");
  infer->add_option("--keypoints-png", ia->keypoints_png,
                    "Write the head camera's keypoint heatmaps (and the episode's true points) over the image");
  infer->add_option("--threads", ia->threads, "Torch threads");
  infer->add_option("--seed", ia->seed, "Flow-noise seed");
  infer->callback([ia] { run_infer(ia->ckpt, ia->episode, ia->frame, ia->png, ia->keypoints_png, ia->threads, ia->seed); });

  auto ta = std::make_shared<TimingArgs>();
  auto* timing = pol->add_subcommand(
      "suction-timing", "When the inferred chunks switch suction on, against the demonstrations' suck edges");
  add_open_loop_options(*timing, ta->in);
  timing->add_option("--max-lead", ta->max_lead, "Frames before each edge to infer at")
      ->check(CLI::Range(0, 49))->capture_default_str();
  timing->callback([ta] {
    run_suction_timing(policy::checkpoint_file(ta->in.ckpt).string(), ta->in.data, ta->in.episodes, ta->max_lead,
                       ta->in.threads, ta->in.seed);
  });

  auto ra = std::make_shared<TurnReadingArgs>();
  auto* turn = pol->add_subcommand(
      "turn-reading", "How well the object tokens read the turn a held block needs to reach the pad's yaw");
  add_open_loop_options(*turn, ra->in);
  turn->add_option("--stride", ra->stride, "Read at every n-th carry frame")
      ->check(CLI::PositiveNumber)->capture_default_str();
  turn->callback([ra] {
    run_turn_reading(policy::checkpoint_file(ra->in.ckpt).string(), ra->in.data, ra->in.episodes, ra->stride,
                     ra->in.threads, ra->in.seed);
  });

  auto la = std::make_shared<OpenLoopArgs>();
  auto* loss = pol->add_subcommand(
      "loss", "The flow-matching loss on a folder's episodes, as train --validation probes it every checkpoint");
  add_open_loop_options(*loss, *la, /*flow_noise=*/false);  // the probe's draw is fixed
  loss->callback([la] {
    run_loss_probe(policy::checkpoint_file(la->ckpt).string(), la->data, la->episodes, la->threads);
  });

  auto ca = std::make_shared<TrackingArgs>();
  auto* tracking = pol->add_subcommand(
      "joint-tracking", "How closely the inferred chunks follow the demonstrations' joint moves in one phase");
  add_open_loop_options(*tracking, ca->in);
  tracking->add_option("--phase", ca->phase,
                       "carry (holding a block), approach (to the next pick) or set-down (--step frames before each "
                       "let-go, compared where the block is let go)")
      ->capture_default_str();
  tracking->add_option("--step", ca->step, "Chunk step to compare (24: the last executed)")
      ->check(CLI::Range(0, 49))->capture_default_str();
  tracking->add_option("--stride", ca->stride, "Infer at every n-th frame (those in the phase)")
      ->check(CLI::PositiveNumber)->capture_default_str();
  tracking->callback([ca] {
    run_joint_tracking(policy::checkpoint_file(ca->in.ckpt).string(), ca->in.data, ca->phase, ca->in.episodes,
                       ca->step, ca->stride, ca->in.threads, ca->in.seed);
  });
});
