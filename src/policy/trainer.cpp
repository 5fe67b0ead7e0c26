// Training: data pipeline -> (optional encoder pretraining) -> AdamW with
// cosine schedule -> atomic checkpoints, loss CSV and PNG.
//
// Resumability: every random draw of step s comes from streams seeded by
// (seed, s) alone (batch indices, flow noise and tau), so a run resumed from
// the checkpoint at step s continues exactly as the uninterrupted one would.
#include <ATen/autocast_mode.h>
#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <set>
#include <sstream>

#include "clap/common/cpu.h"
#include "clap/common/files.h"
#include "clap/data/episode_io.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/common/progress.h"
#include "clap/common/rng.h"
#include "clap/policy/native_policy.h"
#include "clap/policy/transforms.h"
#include "clap/sim/camera_geometry.h"
#include "clap/sim/fovea.h"
#include "clap/sim/scene_spec.h"
#include "clap/viz/plot.h"
#include "model.h"

namespace clap::policy::detail {

LabelLoss label_loss(const torch::Tensor& pred, const torch::Tensor& target, const torch::Tensor& have,
                     const torch::Tensor& scale, bool measure) {
  static const torch::Tensor perms = [] {
    std::vector<std::int64_t> flat;
    std::array<std::int64_t, 4> p = {0, 1, 2, 3};
    do {
      for (std::int64_t i = 0; i < 4; ++i) flat.push_back(i * 4 + p[i]);
    } while (std::next_permutation(p.begin(), p.end()));
    return torch::tensor(flat, torch::kInt64);  // 24 x 4 indices into a 4 x 4 cost matrix
  }();
  const auto B = pred.size(0);
  const auto m = have.to(torch::kFloat);
  const auto fixed = ((pred - target).pow(2) * m).narrow(1, 0, kLabelBlocks).sum();
  const auto P = pred.narrow(1, kLabelBlocks, 20).view({B, 4, 1, 5});
  const auto T = target.narrow(1, kLabelBlocks, 20).view({B, 1, 4, 5});
  const auto M = m.narrow(1, kLabelBlocks, 20).view({B, 1, 4, 5});
  const auto sq = (P - T).pow(2) * M;                                   // (B, 4 pred, 4 true, 5)
  const auto cost = sq.sum(-1).view({B, 16}).index_select(1, perms).view({B, 24, 4}).sum(-1);
  const auto [best, which] = cost.min(1);                               // (B)
  LabelLoss out;
  out.loss = (fixed + best.sum()) / m.sum().clamp_min(1);
  if (!measure) return out;
  torch::NoGradGuard no_grad;
  const auto xy_scale = scale.narrow(0, kLabelBlocks, 2).view({1, 1, 1, 2});
  const auto xy = (sq.detach().narrow(-1, 0, 2) * xy_scale.pow(2)).sum(-1).view({B, 16});
  const auto chosen = perms.view({24, 4}).index_select(0, which);       // (B, 4)
  out.block_xy_sq_m2 = xy.gather(1, chosen).sum().item<double>();
  out.block_xy_count = M.narrow(-1, 0, 2).sum().item<double>();
  return out;
}

// Instructions longer than max_text_tokens are truncated; a multi-task
// policy must still tell its tasks apart, so two instructions that become
// the same tokens are a configuration error, not a silent merge.
void require_distinct_instructions(const WordTokenizer& tok, const std::vector<std::string>& texts,
                                   int max_tokens) {
  for (std::size_t i = 0; i < texts.size(); ++i)
    for (std::size_t j = i + 1; j < texts.size(); ++j)
      if (tok.encode(texts[i], max_tokens) == tok.encode(texts[j], max_tokens))
        throw std::invalid_argument("instructions '" + texts[i] + "' and '" + texts[j] +
                                    "' are the same in their first " + std::to_string(max_tokens) +
                                    " words (max_text_tokens): raise it or reword one");
}

namespace {
// Row i's cup tip (slot 0, when with_cup), pad centre (1) and block centres
// (2..5) through `camera`.
template <class Points, class Labels>
void put_points(Points& o, const Labels& l, std::int64_t i, const sim::CameraFrame& camera, bool with_cup) {
  const auto put = [&](std::int64_t slot, double x, double y, double z) {
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) return;
    if (const auto uv = sim::project(camera, {x, y, z})) {
      o[i][slot][0] = static_cast<float>((*uv)[0]);
      o[i][slot][1] = static_cast<float>((*uv)[1]);
    }
  };
  if (with_cup) put(0, l[i][0], l[i][1], l[i][2]);
  put(1, l[i][3], l[i][4], sim::kPadThicknessM);
  for (std::int64_t b = 0; b < 4; ++b) {
    const auto c = kLabelBlocks + 5 * b;
    put(2 + b, l[i][c], l[i][c + 1], l[i][c + 2]);
  }
}
}  // namespace

// Dense targets for encoder pretraining (keypoints > 0). The simulator's
// labels, projected through its fixed head camera (sim/camera_geometry.h),
// say where in the image the cup tip, the pad centre and each block centre
// are: (N, 6, 2) image coordinates in [-1, 1], rows cup, pad, four blocks,
// NaN where absent.
torch::Tensor head_camera_points(const torch::Tensor& labels) {
  const auto N = labels.size(0);
  auto out = torch::full({N, kHeatPoints, 2}, NAN);
  auto o = out.accessor<float, 3>();
  const auto l = labels.accessor<float, 2>();
  const sim::CameraFrame camera = sim::camera_frame(sim::kHeadCameraPose);
  for (std::int64_t i = 0; i < N; ++i) put_points(o, l, i, camera, /*with_cup=*/true);
  return out;
}

torch::Tensor wrist_camera_points(const torch::Tensor& labels, const torch::Tensor& joints) {
  const auto N = labels.size(0);
  auto out = torch::full({N, kHeatPoints, 2}, NAN);
  auto o = out.accessor<float, 3>();
  const auto l = labels.accessor<float, 2>();
  const auto q = joints.accessor<float, 2>();
  for (std::int64_t i = 0; i < N; ++i) {
    JointVector joint_angles{};
    for (int j = 0; j < kNumArmJoints; ++j) joint_angles[static_cast<std::size_t>(j)] = q[i][j];
    const auto flange = kinematics::forward_kinematics(joint_angles, kinematics::Frame::kFlange);
    const sim::CameraFrame camera =
        sim::wrist_camera_frame({flange.position.x, flange.position.y, flange.position.z}, flange.rotation);
    put_points(o, l, i, camera, /*with_cup=*/false);
  }
  return out;
}

torch::Tensor fovea_camera_points(const torch::Tensor& head_points, const torch::Tensor& joints, double zoom) {
  auto out = head_points.clone();
  auto o = out.accessor<float, 3>();
  const auto q = joints.accessor<float, 2>();
  for (std::int64_t i = 0; i < out.size(0); ++i) {
    JointVector joint_angles{};
    for (int j = 0; j < kNumArmJoints; ++j) joint_angles[static_cast<std::size_t>(j)] = q[i][j];
    const sim::ImageWindow window = sim::fovea_window(joint_angles, zoom);
    for (std::int64_t p = 0; p < out.size(1); ++p) {
      const auto uv = sim::to_window(window, {o[i][p][0], o[i][p][1]});  // NaN stays NaN
      o[i][p][0] = static_cast<float>(uv[0]);
      o[i][p][1] = static_cast<float>(uv[1]);
    }
  }
  return out;
}

// Each point's keypoint: the soft-argmax of its map (blocks 0, pad 1, cup
// tip 2) in the cell that holds the point. All (B, kHeatPoints); u, v are
// the points with NaN as 0, in_view false for absent or out-of-image ones.
struct PointKeypoints {
  torch::Tensor x, y, u, v, in_view;
};
PointKeypoints keypoints_at_points(const torch::Tensor& logits, const torch::Tensor& points,
                                   std::int64_t cells) {
  const auto B = logits.size(0), K = logits.size(1);
  const auto kp = cell_keypoints(logits, static_cast<int>(cells)).reshape({B, -1});  // cell * 3K + which
  PointKeypoints out;
  const auto u = points.select(2, 0), v = points.select(2, 1);
  out.in_view = (u.abs() < 1.0).logical_and(v.abs() < 1.0);
  out.u = torch::nan_to_num(u, 0.0);
  out.v = torch::nan_to_num(v, 0.0);
  const auto col = ((out.u + 1) / 2 * cells).floor().clamp(0, cells - 1).to(torch::kLong);
  const auto row = ((out.v + 1) / 2 * cells).floor().clamp(0, cells - 1).to(torch::kLong);
  const auto map = torch::tensor({2, 1, 0, 0, 0, 0}, torch::kLong).view({1, kHeatPoints}).expand({B, kHeatPoints});
  const auto at = (row * cells + col) * (3 * K) + map;
  out.x = kp.gather(1, at);
  out.y = kp.gather(1, at + K);
  return out;
}

// The head camera's first three keypoint maps learn heatmaps: map 0 the
// blocks, map 1 the pad, map 2 the cup tip, each a Gaussian of one map pixel
// (4 image pixels) around the projected point, by weighted binary cross
// entropy. Supervising every position is what makes localisation carry over
// to unseen layouts: a convolution learns "a block is here" once for all
// places, where a read-out of the whole image can learn each training scene.
torch::Tensor keypoint_heat_loss(const torch::Tensor& logits, const torch::Tensor& points, std::int64_t cells) {
  const auto B = logits.size(0), M = logits.size(2);
  const double half = static_cast<double>(M) / 2.0, sigma = 1.0;
  const auto coord = (torch::arange(M, torch::kFloat) + 0.5) / half - 1.0;
  const auto u = points.select(2, 0).view({B, kHeatPoints, 1, 1});
  const auto v = points.select(2, 1).view({B, kHeatPoints, 1, 1});
  const auto dx = (coord.view({1, 1, 1, M}) - u) * half, dy = (coord.view({1, 1, M, 1}) - v) * half;
  const auto g = torch::nan_to_num(0.9 * torch::exp(-(dx * dx + dy * dy) / (2 * sigma * sigma)), 0.0);
  const auto target = torch::stack({g.narrow(1, 2, 4).amax(1), g.select(1, 1), g.select(1, 0)}, 1);
  const auto weight = 1.0 + 10.0 * target;
  const auto heat = torch::binary_cross_entropy_with_logits(logits.narrow(1, 0, 3), target, weight);
  // A heatmap alone leaves the softmax inside a cell too flat to place its
  // keypoint on the block: the background's many positions outweigh a
  // moderate peak and pull the expectation to the cell's centre. So the
  // keypoint itself (the value the token carries) is also taught: in the
  // cell holding each visible point, its map's soft-argmax should be that
  // point, squared error in units of a cell's width.
  const auto at = keypoints_at_points(logits, points, cells);
  const auto err = ((at.x - at.u).pow(2) + (at.y - at.v).pow(2)) * (cells * cells / 4.0);
  const auto n = at.in_view.sum().clamp_min(1).to(torch::kFloat);
  return heat + torch::where(at.in_view, err, torch::zeros_like(err)).sum() / n;
}

std::vector<double> block_keypoint_errors(const torch::Tensor& logits, const torch::Tensor& points,
                                          int cells, int image_size) {
  const auto at = keypoints_at_points(logits, points, cells);
  const auto blocks = torch::indexing::Slice(2, kHeatPoints);
  const auto dist = ((at.x - at.u).pow(2) + (at.y - at.v).pow(2)).sqrt() * (image_size / 2.0);
  const auto picked = dist.index({torch::indexing::Slice(), blocks})
                          .masked_select(at.in_view.index({torch::indexing::Slice(), blocks}))
                          .to(torch::kDouble)
                          .contiguous();
  return {picked.data_ptr<double>(), picked.data_ptr<double>() + picked.numel()};
}

std::vector<double> object_block_errors(const torch::Tensor& logits, const torch::Tensor& points, int blocks,
                                        int image_size) {
  const auto peaks = object_peaks(logits, blocks).xy.narrow(1, 0, blocks);     // (B, n, 2)
  const auto centres = points.narrow(1, 2, kHeatPoints - 2);                     // (B, 4, 2)
  const auto in_view = (centres.abs() < 1.0).all(-1);                            // NaN compares false
  const auto gap = (centres.unsqueeze(2) - peaks.unsqueeze(1)).pow(2).sum(-1);   // (B, 4, n)
  const auto nearest = std::get<0>(gap.min(-1)).sqrt() * (image_size / 2.0);
  const auto picked = nearest.masked_select(in_view).to(torch::kDouble).contiguous();
  return {picked.data_ptr<double>(), picked.data_ptr<double>() + picked.numel()};
}

std::vector<double> object_landmark_errors(const torch::Tensor& logits, const torch::Tensor& points, int blocks,
                                           int kind, int image_size) {
  if (kind != 1 && kind != 2) throw std::invalid_argument("object_landmark_errors: kind is 1 (pad) or 2 (cup tip)");
  // object_peaks orders the blocks, then the pad, then the cup tip;
  // head_camera_points orders the cup tip, then the pad.
  const auto peak = object_peaks(logits, blocks).xy.select(1, blocks + kind - 1);  // (B, 2)
  const auto point = points.select(1, kind == 1 ? 1 : 0);                           // (B, 2)
  const auto in_view = (point.abs() < 1.0).all(-1);                                 // NaN compares false
  const auto gap = (point - peak).pow(2).sum(-1).sqrt() * (image_size / 2.0);
  const auto picked = gap.masked_select(in_view).to(torch::kDouble).contiguous();
  return {picked.data_ptr<double>(), picked.data_ptr<double>() + picked.numel()};
}

torch::Tensor yaw_targets(const torch::Tensor& labels) {
  const auto N = labels.size(0);
  auto out = torch::full({N, kHeatPoints, kYawMaps}, NAN);
  // The pad's harmonics are privileged_labels' columns 5..8 (after the cup
  // and the pad's x, y); each block's its last two of five.
  out.select(1, 1).narrow(1, kPadYawMap, 4).copy_(labels.narrow(1, 5, 4));
  for (std::int64_t b = 0; b < 4; ++b)
    out.select(1, 2 + b).narrow(1, kBlockYawMap, 2).copy_(labels.narrow(1, kLabelBlocks + 5 * b + 3, 2));
  return out;
}

TrueObjects true_objects_of(const torch::Tensor& labels, int blocks, std::int64_t map_size) {
  const auto B = labels.size(0), P = static_cast<std::int64_t>(blocks) + 2;
  const auto labels_cpu = labels.to(torch::kCPU, torch::kFloat).contiguous();
  const auto points = head_camera_points(labels_cpu);  // rows: cup tip, pad, four blocks
  const auto yaw = torch::nan_to_num(yaw_targets(labels_cpu), 0.0);
  // Peak p's row of those points: the blocks in label order, then the pad and the tip.
  std::vector<std::int64_t> rows, kinds;
  for (std::int64_t b = 0; b < blocks; ++b) {
    rows.push_back(b < kHeatPoints - 2 ? 2 + b : -1);
    kinds.push_back(0);
  }
  rows.insert(rows.end(), {1, 0});
  kinds.insert(kinds.end(), {1, 2});
  TrueObjects out;
  out.peaks.kind = torch::tensor(kinds, torch::kInt64);
  out.peaks.xy = torch::zeros({B, P, 2});
  out.yaw_under = torch::zeros({B, P, kYawMaps});
  for (std::int64_t p = 0; p < P; ++p) {
    if (rows[p] < 0) continue;
    out.peaks.xy.select(1, p).copy_(points.select(1, rows[p]));
    out.yaw_under.select(1, p).copy_(yaw.select(1, rows[p]));
  }
  out.in_view = (out.peaks.xy.abs() < 1.0).all(-1);  // NaN compares false
  out.peaks.xy = torch::where(out.in_view.unsqueeze(2), out.peaks.xy, torch::zeros_like(out.peaks.xy));
  out.peaks.heat = out.in_view.to(torch::kFloat);
  // The map pixel under each point (pixel centres at k + 0.5, as object_peaks).
  const auto pixel = ((out.peaks.xy + 1.0) / 2.0 * static_cast<double>(map_size)).floor().to(torch::kInt64)
                         .clamp(0, map_size - 1);
  out.peaks.index = pixel.select(2, 1) * map_size + pixel.select(2, 0);
  return out;
}

namespace {
// Each point's 3 x 3 map pixels around the one holding it: flat positions
// (B, points, 9), whether each is on the map and the point in view, and a
// Gaussian weight of one map pixel on its distance from the point.
struct PointWindows {
  torch::Tensor index, valid, weight;
};
PointWindows point_windows(const torch::Tensor& points, std::int64_t M) {
  const auto u = torch::nan_to_num(points.select(2, 0), 0.0), v = torch::nan_to_num(points.select(2, 1), 0.0);
  const auto in_view = (points.abs() < 1.0).all(-1);  // NaN compares false
  const auto fx = (u + 1) / 2 * M, fy = (v + 1) / 2 * M;  // map pixels, pixel centres at k + 0.5
  const auto off = torch::tensor({-1, 0, 1}, torch::kLong);
  const auto col = fx.floor().to(torch::kLong).unsqueeze(2) + off.repeat({3}).view({1, 1, 9});
  const auto row = fy.floor().to(torch::kLong).unsqueeze(2) + off.repeat_interleave(3).view({1, 1, 9});
  PointWindows w;
  w.valid = in_view.unsqueeze(2) & (col >= 0) & (col < M) & (row >= 0) & (row < M);
  w.index = (row.clamp(0, M - 1) * M + col.clamp(0, M - 1));
  const auto dx = col.to(torch::kFloat) + 0.5 - fx.unsqueeze(2), dy = row.to(torch::kFloat) + 0.5 - fy.unsqueeze(2);
  w.weight = torch::exp(-(dx * dx + dy * dy) / 2.0);
  return w;
}

// Wrapped difference of two angles, radians, in [0, pi].
torch::Tensor angle_gap(const torch::Tensor& a, const torch::Tensor& b) {
  return torch::atan2(torch::sin(a - b), torch::cos(a - b)).abs();
}
}  // namespace

// The yaw head learns each object's harmonics where the object is: every
// map pixel of the 3 x 3 around a labelled point regresses them (weighted
// by a one-pixel Gaussian), so whichever of them the object's peak lands on
// reads a taught value. Squared error, averaged over the taught values.
torch::Tensor object_yaw_loss(const torch::Tensor& yaw, const torch::Tensor& points, const torch::Tensor& targets) {
  const auto B = yaw.size(0), M = yaw.size(2), P = points.size(1);
  const auto w = point_windows(points, M);
  const auto pred = yaw.to(torch::kFloat).flatten(2)
                        .gather(2, w.index.view({B, 1, P * 9}).expand({B, kYawMaps, P * 9}))
                        .view({B, kYawMaps, P, 9})
                        .permute({0, 2, 3, 1});                    // (B, P, 9, maps)
  const auto target = targets.unsqueeze(2).expand({B, P, 9, kYawMaps});
  const auto taught = target.isfinite() & w.valid.unsqueeze(3);
  const auto weight = torch::where(taught, w.weight.unsqueeze(3).expand_as(target), torch::zeros_like(target));
  const auto err = (pred - torch::nan_to_num(target, 0.0)).pow(2);
  return (weight * err).sum() / weight.sum().clamp_min(1e-6);
}

ObjectYawErrors object_yaw_errors(const torch::Tensor& logits, const torch::Tensor& yaw, const torch::Tensor& points,
                                  const torch::Tensor& targets, int blocks) {
  const auto B = logits.size(0);
  const auto peaks = object_peaks(logits, blocks);
  const auto at_peaks = yaw.to(torch::kFloat).flatten(2)
                            .gather(2, peaks.index.unsqueeze(1).expand({B, kYawMaps, peaks.index.size(1)}))
                            .transpose(1, 2);  // (B, P, maps)
  const auto to_vector = [](const torch::Tensor& t) {
    const auto d = t.to(torch::kDouble).contiguous();
    return std::vector<double>(d.data_ptr<double>(), d.data_ptr<double>() + d.numel());
  };
  ObjectYawErrors out;
  // Blocks: the peak nearest each in-view block's centre, four-fold.
  const auto centres = points.narrow(1, 2, kHeatPoints - 2);
  const auto gap = (centres.unsqueeze(2) - peaks.xy.narrow(1, 0, blocks).unsqueeze(1)).pow(2).sum(-1);
  const auto nearest = std::get<1>(torch::nan_to_num(gap, 1e9).min(-1));  // (B, 4)
  const auto block_yaw = at_peaks.narrow(1, 0, blocks).gather(1, nearest.unsqueeze(2).expand({B, 4, kYawMaps}));
  const auto truth = targets.narrow(1, 2, kHeatPoints - 2);
  const auto harmonic = [](const torch::Tensor& t, std::int64_t c) {
    return torch::atan2(t.select(-1, c + 1), t.select(-1, c));
  };
  const auto block_in = (centres.abs() < 1.0).all(-1) & truth.select(-1, kBlockYawMap).isfinite();
  const auto block_deg = angle_gap(harmonic(block_yaw, kBlockYawMap), harmonic(truth, kBlockYawMap)) / 4.0 * 180.0 / M_PI;
  out.block_deg = to_vector(block_deg.masked_select(block_in));
  // The pad: its peak, four-fold (the harmonic every pad shares).
  const auto pad_in = (points.select(1, 1).abs() < 1.0).all(-1) & targets.select(1, 1).select(-1, kPadYawMap + 2).isfinite();
  const auto pad_deg = angle_gap(harmonic(at_peaks.select(1, blocks), kPadYawMap + 2),
                                 harmonic(targets.select(1, 1), kPadYawMap + 2)) / 4.0 * 180.0 / M_PI;
  out.pad_deg = to_vector(pad_deg.masked_select(pad_in));
  return out;
}

}  // namespace clap::policy::detail

namespace clap::policy {

using detail::PolicyModel;
using torch::Tensor;

std::filesystem::path checkpoint_file(const std::filesystem::path& p) {
  return std::filesystem::is_directory(p) ? p / "checkpoint.pt" : p;
}

namespace {

// Enables bf16 autocast on the CPU for a scope: 2-5x faster than fp32 on a
// CPU with native bf16 (FACTS §7), 15x slower on one without (train_impl
// falls back there).
struct AutocastScope {
  explicit AutocastScope(bool on) : on_(on) {
    if (!on_) return;
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
    at::autocast::set_cpu_enabled(true);
  }
  ~AutocastScope() {
    if (!on_) return;
    at::autocast::set_cpu_enabled(false);
    at::autocast::clear_cache();
  }
  bool on_;
};

// The dataset as tensors, normalised once.
struct TensorData {
  Tensor pixels;     // (F, C, S, S, 3) uint8 per image frame (a view over ChunkDataset's buffer)
  Tensor frame;      // (N) int64: each sample's row of `pixels` (repeated files share theirs)
  Tensor tokens;     // (U, L, D) cached visual tokens per distinct image frame, pretrained-encoder mode only
  Tensor token_row;  // (N) int64: each sample's row of `tokens`
  Tensor state;      // (N, ModelConfig::state_width()): normalised s_t, then the tool pose
  Tensor joints;     // (N, 6) measured joint angles, rad (where the wrist camera is)
  Tensor u;          // (N, 1) raw u_t
  Tensor actions;    // (N, K, 7) normalised
  Tensor mask;       // (N, K)
  Tensor loss_weight;  // (N, K): the mask, weighted near suction changes (TrainConfig::approach_weight)
  Tensor text;       // (N, T) int64
  Tensor text_mask;  // (N, T) bool
  Tensor privileged; // (N, P) float, NaN where absent
  Tensor episode;    // (N) int64, the sample's episode ordinal
};

// The images of samples `idx`, (B, C, S, S, 3).
Tensor sample_pixels(const TensorData& td, const Tensor& idx) {
  return td.pixels.index_select(0, td.frame.index_select(0, idx));
}

// Writes a normalised_sample into row `row` of a (N, state width) state and
// a (N, K, kActionDim) target tensor.
void put_sample(const NormalisedSample& sample, std::int64_t row, Tensor& state, Tensor& actions) {
  const auto K = actions.size(1);
  state[row].copy_(torch::from_blob(const_cast<float*>(sample.state.data()),
                                    {static_cast<std::int64_t>(sample.state.size())}));
  actions[row].copy_(torch::from_blob(const_cast<float*>(sample.chunk.data()), {K, kActionDim}));
}

TensorData to_tensors(const ChunkDataset& ds, const QuantileNormalizer& state_norm,
                      const ChunkNormalizer& action_norm, const WordTokenizer& tok,
                      const ModelConfig& mc) {
  const auto N = static_cast<std::int64_t>(ds.size());
  const int K = ds.chunk(), S = ds.image_size(), T = mc.max_text_tokens;
  TensorData td;
  td.pixels = torch::from_blob(const_cast<std::uint8_t*>(ds.head(0)),
                               {static_cast<std::int64_t>(ds.frames()), ds.cameras(), S, S, 3}, torch::kUInt8);
  td.frame = torch::empty({N}, torch::kInt64);
  td.state = torch::empty({N, mc.state_width()});
  td.joints = torch::empty({N, kNumArmJoints});
  td.u = torch::empty({N, 1});
  td.actions = torch::empty({N, K, kActionDim});
  td.mask = torch::empty({N, K});
  td.text = torch::empty({N, T}, torch::kInt64);
  td.text_mask = torch::empty({N, T}, torch::kBool);
  std::size_t priv_dim = 0;
  for (std::size_t i = 0; i < ds.size(); ++i) priv_dim = std::max(priv_dim, ds.privileged(i).size());
  td.privileged = torch::full({N, static_cast<std::int64_t>(priv_dim)}, NAN);
  td.episode = torch::empty({N}, torch::kInt64);
  auto mk = td.mask.accessor<float, 2>();
  auto tx = td.text.accessor<std::int64_t, 2>();
  auto tm = td.text_mask.accessor<bool, 2>();
  auto uu = td.u.accessor<float, 2>();
  auto jq = td.joints.accessor<float, 2>();
  auto pv = td.privileged.accessor<float, 2>();
  for (std::int64_t i = 0; i < N; ++i) {
    const auto& s = ds.state(i);
    uu[i][0] = s[kNumArmJoints];
    for (int j = 0; j < kNumArmJoints; ++j) jq[i][j] = s[j];
    put_sample(normalised_sample(ds, static_cast<std::size_t>(i), JointVector{}, state_norm, action_norm, mc), i,
               td.state, td.actions);
    for (int k = 0; k < K; ++k) mk[i][k] = ds.mask(i)[k];
    std::vector<std::uint8_t> m;
    const auto ids = tok.encode(ds.instruction(i), T, &m);
    for (int t = 0; t < T; ++t) tx[i][t] = ids[t], tm[i][t] = m[t] != 0;
    td.episode[i] = static_cast<std::int64_t>(ds.episode(static_cast<std::size_t>(i)));
    td.frame[i] = static_cast<std::int64_t>(ds.frame(static_cast<std::size_t>(i)));
    const auto& p = ds.privileged(i);
    for (std::size_t d = 0; d < p.size(); ++d) pv[i][static_cast<std::int64_t>(d)] = p[d];
  }
  return td;
}

// The training loss's per-step weights (TrainConfig::approach_weight): the
// mask itself when every step counts alike. Probes and validation keep the
// plain mask, so their losses compare across weightings.
Tensor approach_weighted_mask(const ChunkDataset& ds, const TrainConfig& cfg, const Tensor& mask) {
  if (cfg.approach_weight == 1.0) return mask;
  const int K = ds.chunk();
  auto out = torch::empty_like(mask);
  auto w = out.accessor<float, 2>();
  for (std::int64_t i = 0; i < out.size(0); ++i) {
    const auto row = approach_loss_weights(ds.actions(static_cast<std::size_t>(i)), ds.mask(static_cast<std::size_t>(i)), K,
                                           cfg.approach_weight, cfg.approach_window);
    for (int k = 0; k < K; ++k) w[i][k] = row[static_cast<std::size_t>(k)];
  }
  return out;
}

// The labels that place the object tokens at the true objects
// (ModelConfig::true_object_positions) for rows idx, or none.
Tensor true_labels(const TensorData& td, const PolicyModel& model, const Tensor& idx) {
  if (!model->encoder->true_objects) return {};
  if (td.privileged.size(1) != static_cast<std::int64_t>(kPrivilegedLabelDim))
    throw std::invalid_argument(
        "true_object_positions needs episodes with privileged_state (simulator labels); these have none");
  return td.privileged.index_select(0, idx);
}

detail::PolicyInputs batch_inputs(const TensorData& td, PolicyModel& model, const Tensor& idx) {
  detail::PolicyInputs in;
  if (td.tokens.defined()) {
    in.visual = td.tokens.index_select(0, td.token_row.index_select(0, idx)).to(torch::kFloat);
  } else {
    const auto px = sample_pixels(td, idx);
    in.visual = model->encoder->forward_stacked(px, nullptr, nullptr, true_labels(td, model, idx));
  }
  in.text = td.text.index_select(0, idx);
  in.text_mask = td.text_mask.index_select(0, idx);
  in.state = td.state.index_select(0, idx);
  in.u = td.u.index_select(0, idx);
  return in;
}

// Which visual tokens a training batch attends to (TrainConfig::head_grid_dropout):
// all but, on a drawn share of the samples, the head camera's grid (the first
// tokens_per_camera; the wrist camera's grid and the object tokens follow).
Tensor head_grid_keep(const TrainConfig& cfg, const ModelConfig& mc, std::int64_t step, std::int64_t batch) {
  auto gen = at::make_generator<at::CPUGeneratorImpl>(
      derive_seed(cfg.seed + static_cast<std::uint64_t>(step), "head-grid-dropout"));
  const auto hidden = torch::rand({batch}, gen) < cfg.head_grid_dropout;
  auto keep = torch::ones({batch, mc.visual_tokens()}, torch::kBool);
  keep.narrow(1, 0, mc.tokens_per_camera()).masked_fill_(hidden.unsqueeze(1), false);
  return keep;
}

// TrainConfig::state_offset_rad: on a drawn share of the batch, the state
// rows and targets of normalised_sample with a Gaussian joint offset, written
// over the batch's `state` and `actions` (rows in idx order).
void offset_states(const ChunkDataset& ds, const QuantileNormalizer& state_norm, const ChunkNormalizer& action_norm,
                   const ModelConfig& mc, const TrainConfig& cfg, std::int64_t step, const Tensor& idx,
                   Tensor& state, Tensor& actions) {
  auto rng = make_rng(cfg.seed + static_cast<std::uint64_t>(step), "state-offset");
  std::uniform_real_distribution<double> share(0.0, 1.0);
  std::normal_distribution<double> offset(0.0, cfg.state_offset_rad);
  for (std::int64_t b = 0; b < idx.size(0); ++b) {
    if (share(rng) >= cfg.state_offset_share) continue;
    JointVector d{};
    for (auto& x : d) x = offset(rng);
    put_sample(normalised_sample(ds, static_cast<std::size_t>(idx[b].item<std::int64_t>()), d, state_norm,
                                 action_norm, mc),
               b, state, actions);
  }
}

// How far the offsets of TrainConfig::state_offset_rad move the cup tip, the
// median over up to 512 of the dataset's states (a fixed draw): the size, in
// millimetres, of the corrections the offset samples teach.
double state_offset_tip_shift_mm(const ChunkDataset& ds, const TrainConfig& cfg) {
  auto rng = make_rng(cfg.seed, "state-offset-shift");
  std::normal_distribution<double> offset(0.0, cfg.state_offset_rad);
  const std::size_t n = std::min<std::size_t>(ds.size(), 512);
  std::vector<double> shifts;
  for (std::size_t s = 0; s < n; ++s) {
    const auto& state = ds.state(s * ds.size() / n);
    JointVector q{}, moved{};
    for (int j = 0; j < kNumArmJoints; ++j) q[j] = state[j], moved[j] = state[j] + offset(rng);
    const auto a = kinematics::forward_kinematics(q).position, b = kinematics::forward_kinematics(moved).position;
    shifts.push_back(1000.0 * std::hypot(a.x - b.x, a.y - b.y, a.z - b.z));
  }
  std::nth_element(shifts.begin(), shifts.begin() + static_cast<std::ptrdiff_t>(shifts.size() / 2), shifts.end());
  return shifts[shifts.size() / 2];
}

Tensor batch_indices(std::uint64_t seed, std::int64_t step, int batch, std::size_t n) {
  auto rng = make_rng(seed + static_cast<std::uint64_t>(step), "train-batch");
  std::uniform_int_distribution<std::int64_t> pick(0, static_cast<std::int64_t>(n) - 1);
  auto idx = torch::empty({batch}, torch::kInt64);
  for (int b = 0; b < batch; ++b) idx[b] = pick(rng);
  return idx;
}

// The frozen encoder's tokens, kept in bf16 (half the memory), once per
// distinct image frame: a file linked into a mixture more than once shares
// its pixels (`TensorData::frame`) and its labels, so its repeats share one
// row of tokens too. A large corpus takes minutes: `progress_label` non-empty
// shows them.
void cache_tokens(PolicyModel& model, TensorData& td, const std::string& progress_label = "") {
  torch::NoGradGuard no_grad;
  const auto N = td.frame.size(0);
  // One representative sample per distinct frame, in the order first met.
  std::vector<std::int64_t> row_of_frame(static_cast<std::size_t>(td.pixels.size(0)), -1);
  std::vector<std::int64_t> representative;
  td.token_row = torch::empty({N}, torch::kInt64);
  const auto frame = td.frame.accessor<std::int64_t, 1>();
  auto row = td.token_row.accessor<std::int64_t, 1>();
  for (std::int64_t i = 0; i < N; ++i) {
    auto& r = row_of_frame[static_cast<std::size_t>(frame[i])];
    if (r < 0) r = static_cast<std::int64_t>(representative.size()), representative.push_back(i);
    row[i] = r;
  }
  const auto U = static_cast<std::int64_t>(representative.size());
  const auto samples = torch::from_blob(representative.data(), {U}, torch::kInt64);
  std::unique_ptr<Progress> progress;
  if (!progress_label.empty()) progress = std::make_unique<Progress>(progress_label, U);
  std::vector<Tensor> chunks;
  for (std::int64_t i = 0; i < U; i += 64) {
    const auto rows = samples.narrow(0, i, std::min<std::int64_t>(64, U - i));
    const auto px = sample_pixels(td, rows);
    const auto labels = true_labels(td, model, rows);
    chunks.push_back(model->encoder->forward_stacked(px, nullptr, nullptr, labels).to(torch::kBFloat16));
    if (progress) progress->update(i + px.size(0));
  }
  if (progress) progress->finish();
  td.tokens = torch::cat(chunks, 0);
}

// The flow-matching loss over a fixed set of samples with a fixed draw of
// noise and flow times, so that two steps' figures differ by the weights
// alone. Training samples probed this way against held-out ones show how much
// of the fit is memorised. At most `kProbeSamples`, evenly spaced.
constexpr std::int64_t kProbeSamples = 1024;

Tensor probe_rows(std::int64_t n) {
  const auto k = std::min(n, kProbeSamples);
  return torch::linspace(0, static_cast<double>(n - 1), k, torch::kDouble).round().to(torch::kInt64);
}

double probe_loss(PolicyModel& model, const TensorData& td, const Tensor& rows, const TrainConfig& cfg) {
  torch::NoGradGuard no_grad;
  const bool was_training = model->is_training();
  model->eval();
  auto gen = at::make_generator<at::CPUGeneratorImpl>(derive_seed(cfg.seed, "loss-probe"));
  double sum = 0, weight = 0;
  for (std::int64_t i = 0; i < rows.size(0); i += cfg.batch) {
    const auto idx = rows.narrow(0, i, std::min<std::int64_t>(cfg.batch, rows.size(0) - i));
    AutocastScope autocast(cfg.bf16);
    const auto mask = td.mask.index_select(0, idx);
    const auto loss = model->flow_loss(model->encode_prefix(batch_inputs(td, model, idx)),
                                       td.actions.index_select(0, idx), mask, gen);
    const double w = mask.sum().item<double>();
    sum += loss.item<double>() * w;
    weight += w;
  }
  if (was_training) model->train();
  return weight > 0 ? sum / weight : 0.0;
}

// A resumed run does not pretrain its encoder again (the checkpoint holds
// the frozen weights), so the encoder's figures in `run` are zeros: the
// pretraining run's, from the config.json it wrote, replace them. A missing or
// unreadable file keeps the zeros (nothing to recover them from).
void keep_encoder_figures(const std::filesystem::path& config_json, nlohmann::json& run) {
  std::ifstream in(config_json);
  if (!in) return;
  const auto before = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!before.is_object()) return;
  for (const auto& [key, value] : before.items())
    if (key.rfind("encoder_", 0) == 0 && run.contains(key)) run[key] = value;
}

// Pretrains the image encoder to regress the privileged simulator labels
// (transforms.h: privileged_labels) from both cameras, then freezes it and
// caches its tokens per frame. Fills the report's pretraining fields.
void pretrain_and_cache_encoder(PolicyModel& model, TensorData& td, const TrainConfig& cfg,
                                bool pretrain, TrainReport& report, bool show_progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto N = td.frame.size(0);
  if (pretrain) {
    const auto have = td.privileged.isfinite();
    if (td.privileged.size(1) == 0 || !have.any().item<bool>())
      throw std::invalid_argument(
          "--encoder pretrained needs episodes with privileged_state (simulator labels); "
          "this data has none: use --encoder end-to-end");
    if (td.privileged.size(1) != static_cast<std::int64_t>(kPrivilegedLabelDim))
      throw std::invalid_argument("privileged labels have " + std::to_string(td.privileged.size(1)) +
                                  " columns, expected " + std::to_string(kPrivilegedLabelDim));
    // Standardise each label over the frames that have it; the four block
    // slots share one mean and scale per attribute, so that the loss below
    // can match predicted and true blocks in any order.
    const auto filled = torch::where(have, td.privileged, torch::zeros_like(td.privileged));
    const auto count = have.sum(0).clamp_min(1).to(torch::kFloat);
    auto mean = filled.sum(0) / count;
    auto var = (torch::where(have, td.privileged - mean, torch::zeros_like(filled)).pow(2)).sum(0) / count;
    {
      const auto bf = filled.narrow(1, detail::kLabelBlocks, 20).view({N, 4, 5});
      const auto bh = have.narrow(1, detail::kLabelBlocks, 20).view({N, 4, 5});
      const std::vector<std::int64_t> frames_and_slots = {0, 1};
      const auto bc = bh.sum(frames_and_slots).clamp_min(1).to(torch::kFloat);
      const auto bm = bf.sum(frames_and_slots) / bc;
      const auto bv = torch::where(bh, bf - bm, torch::zeros_like(bf)).pow(2).sum(frames_and_slots) / bc;
      mean.narrow(0, detail::kLabelBlocks, 20).copy_(bm.repeat({4}));
      var.narrow(0, detail::kLabelBlocks, 20).copy_(bv.repeat({4}));
    }
    const auto scale = var.sqrt() + 1e-3;
    const auto target_all = torch::where(have, (td.privileged - mean) / scale, torch::zeros_like(filled));
    const auto& mc = model->config;
    torch::manual_seed(derive_seed(cfg.seed, "encoder-head"));
    detail::LabelHead head(mc.width, mc.heads, static_cast<int>(td.privileged.size(1)));
    std::vector<Tensor> params = model->encoder->parameters();
    for (auto& p : head->parameters()) params.push_back(p);
    torch::optim::AdamW opt(params, torch::optim::AdamWOptions(1e-3).weight_decay(1e-4));
    // Every tenth episode is held out of pretraining (when there are ten or
    // more) to measure the encoder on frames it has not fitted.
    const auto held_out = td.episode.remainder(10) == 9;
    const bool measure_held_out = td.episode.max().item<std::int64_t>() >= 9;
    const auto fit_rows = measure_held_out ? torch::nonzero(held_out.logical_not()).flatten()
                                           : torch::arange(N, torch::kInt64);
    const auto n_fit = static_cast<std::size_t>(fit_rows.size(0));
    const int batch = std::min(cfg.batch, 64);
    const std::int64_t tail = std::max<std::int64_t>(1, cfg.pretrain_steps / 10);
    double tail_loss = 0, tail_sq_m = 0, tail_n = 0;
    std::unique_ptr<Progress> progress;
    if (show_progress) progress = std::make_unique<Progress>("pretrain encoder", cfg.pretrain_steps);
    const bool dense = mc.keypoints >= 3;
    const bool wrist = dense && cfg.wrist_keypoints;
    const std::int64_t cells = mc.image_size / mc.patch;
    const auto points = dense ? detail::head_camera_points(td.privileged) : Tensor();
    const auto wrist_points = wrist ? detail::wrist_camera_points(td.privileged, td.joints) : Tensor();
    // The fovea's maps are taught as the head camera's, in its window.
    const bool fovea = dense && mc.fovea_zoom > 0;
    const auto fovea_points = fovea ? detail::fovea_camera_points(points, td.joints, mc.fovea_zoom) : Tensor();
    const bool yaw = mc.object_yaw;
    const auto yaw_targets = yaw ? detail::yaw_targets(td.privileged) : Tensor();
    // dense_loss: the per-pixel targets' loss (keypoint heatmaps, and yaw
    // with object_yaw); logits_out: every camera's maps, head, wrist, fovea
    // (ImageEncoder::forward); yaw_out: the head camera's yaw maps, then the fovea's.
    auto predict = [&](const Tensor& idx, Tensor* dense_loss = nullptr, Tensor* logits_out = nullptr,
                       Tensor* yaw_out = nullptr) {
      const auto px = sample_pixels(td, idx);
      const auto B = idx.size(0);
      Tensor logits, yaw_maps;
      const auto v = model->encoder->forward_stacked(px, dense ? &logits : nullptr, yaw ? &yaw_maps : nullptr,
                                                     true_labels(td, model, idx));
      if (dense_loss && dense) {
        const auto head_points = points.index_select(0, idx);
        *dense_loss = detail::keypoint_heat_loss(logits.narrow(0, 0, B), head_points, cells);
        if (wrist)
          *dense_loss = *dense_loss + detail::keypoint_heat_loss(logits.narrow(0, B, B),
                                                               wrist_points.index_select(0, idx), cells);
        if (fovea)
          *dense_loss = *dense_loss + detail::keypoint_heat_loss(logits.narrow(0, 2 * B, B),
                                                               fovea_points.index_select(0, idx), cells);
        if (yaw) {
          const auto targets = yaw_targets.index_select(0, idx);
          *dense_loss = *dense_loss + detail::object_yaw_loss(yaw_maps.narrow(0, 0, B), head_points, targets);
          if (fovea)
            *dense_loss = *dense_loss + detail::object_yaw_loss(yaw_maps.narrow(0, B, B),
                                                                fovea_points.index_select(0, idx), targets);
        }
      }
      if (logits_out) *logits_out = logits;
      if (yaw_out) *yaw_out = yaw_maps;
      return head->forward(v).to(torch::kFloat);
    };
    for (std::int64_t s = 0; s < cfg.pretrain_steps; ++s) {
      const bool in_tail = s >= cfg.pretrain_steps - tail;  // the steps the report averages
      const auto idx =
          fit_rows.index_select(0, batch_indices(derive_seed(cfg.seed, "encoder-pretrain"), s, batch, n_fit));
      opt.zero_grad();
      detail::LabelLoss loss;
      {
        AutocastScope autocast(cfg.bf16);
        Tensor dense_loss;
        const auto pred = predict(idx, &dense_loss);
        loss = detail::label_loss(pred, target_all.index_select(0, idx), have.index_select(0, idx),
                                  scale, /*measure=*/in_tail);
        if (dense_loss.defined()) loss.loss = loss.loss + dense_loss;
      }
      loss.loss.backward();
      opt.step();
      if (in_tail) {
        tail_loss += loss.loss.item<double>();
        tail_sq_m += loss.block_xy_sq_m2;
        tail_n += loss.block_xy_count;
      }
      if (progress && (s % 10 == 0 || s + 1 == cfg.pretrain_steps)) {
        std::ostringstream d;
        d.precision(4);
        d << "label loss " << loss.loss.item<double>();
        progress->update(s + 1, d.str());
      }
    }
    if (progress) progress->finish();
    if (cfg.pretrain_steps > 0) {
      report.encoder_pretrain_loss = tail_loss / static_cast<double>(std::min(tail, cfg.pretrain_steps));
      report.encoder_block_rmse_mm = tail_n > 0 ? 1e3 * std::sqrt(tail_sq_m / tail_n) : 0.0;
    }
    if (measure_held_out && cfg.pretrain_steps > 0) {
      torch::NoGradGuard no_grad;
      AutocastScope autocast(cfg.bf16);
      const auto rows = torch::nonzero(held_out).flatten();
      double sq = 0, n = 0;
      std::vector<double> px, wrist_px, object_px, pad_px, tip_px, block_yaw_deg, pad_yaw_deg;
      std::vector<double> fovea_block_px, fovea_pad_px, fovea_tip_px;
      for (std::int64_t i = 0; i < rows.size(0); i += 64) {
        const auto idx = rows.narrow(0, i, std::min<std::int64_t>(64, rows.size(0) - i));
        const auto B = idx.size(0);
        Tensor logits, yaw_maps;
        const auto l = detail::label_loss(predict(idx, nullptr, &logits, &yaw_maps), target_all.index_select(0, idx),
                                          have.index_select(0, idx), scale);
        sq += l.block_xy_sq_m2;
        n += l.block_xy_count;
        if (dense) {
          const auto e = detail::block_keypoint_errors(logits.narrow(0, 0, B), points.index_select(0, idx),
                                                       static_cast<int>(cells), mc.image_size);
          px.insert(px.end(), e.begin(), e.end());
        }
        if (mc.object_tokens > 0) {
          const auto head_logits = logits.narrow(0, 0, B);
          const auto head_points = points.index_select(0, idx);
          const int blocks = mc.object_tokens;
          // One camera's peaks against its points: blocks, pad, cup tip.
          const auto peak_errors = [&](const Tensor& cam_logits, const Tensor& cam_points, std::vector<double>& block,
                                       std::vector<double>& pad, std::vector<double>& tip) {
            const auto append = [](std::vector<double>& to, const std::vector<double>& from) {
              to.insert(to.end(), from.begin(), from.end());
            };
            append(block, detail::object_block_errors(cam_logits, cam_points, blocks, mc.image_size));
            append(pad, detail::object_landmark_errors(cam_logits, cam_points, blocks, 1, mc.image_size));
            append(tip, detail::object_landmark_errors(cam_logits, cam_points, blocks, 2, mc.image_size));
          };
          peak_errors(head_logits, head_points, object_px, pad_px, tip_px);
          if (fovea)
            peak_errors(logits.narrow(0, 2 * B, B), fovea_points.index_select(0, idx), fovea_block_px, fovea_pad_px,
                        fovea_tip_px);
          if (yaw) {
            const auto y = detail::object_yaw_errors(head_logits, yaw_maps.narrow(0, 0, B), head_points,
                                                     yaw_targets.index_select(0, idx), blocks);
            block_yaw_deg.insert(block_yaw_deg.end(), y.block_deg.begin(), y.block_deg.end());
            pad_yaw_deg.insert(pad_yaw_deg.end(), y.pad_deg.begin(), y.pad_deg.end());
          }
        }
        if (wrist) {
          const auto e = detail::block_keypoint_errors(logits.narrow(0, B, B), wrist_points.index_select(0, idx),
                                                       static_cast<int>(cells), mc.image_size);
          wrist_px.insert(wrist_px.end(), e.begin(), e.end());
        }
      }
      report.encoder_block_rmse_mm_held_out = n > 0 ? 1e3 * std::sqrt(sq / n) : 0.0;
      // Median and 90th percentile: a block hidden under another or in the
      // cup's shadow has no visible centre, and a mean would mostly say how many.
      const auto median_and_p90 = [](std::vector<double> v, double& median, double& p90) {
        if (v.empty()) return;
        std::sort(v.begin(), v.end());
        median = v[v.size() / 2];
        p90 = v[v.size() * 9 / 10];
      };
      median_and_p90(px, report.encoder_block_keypoint_px_held_out, report.encoder_block_keypoint_px90_held_out);
      median_and_p90(wrist_px, report.encoder_wrist_block_keypoint_px_held_out,
                     report.encoder_wrist_block_keypoint_px90_held_out);
      median_and_p90(object_px, report.encoder_object_block_px_held_out,
                     report.encoder_object_block_px90_held_out);
      median_and_p90(pad_px, report.encoder_object_pad_px_held_out, report.encoder_object_pad_px90_held_out);
      median_and_p90(tip_px, report.encoder_object_tip_px_held_out, report.encoder_object_tip_px90_held_out);
      median_and_p90(block_yaw_deg, report.encoder_object_block_yaw_deg_held_out,
                     report.encoder_object_block_yaw_deg90_held_out);
      median_and_p90(pad_yaw_deg, report.encoder_object_pad_yaw_deg_held_out,
                     report.encoder_object_pad_yaw_deg90_held_out);
      median_and_p90(fovea_block_px, report.encoder_fovea_block_px_held_out, report.encoder_fovea_block_px90_held_out);
      median_and_p90(fovea_pad_px, report.encoder_fovea_pad_px_held_out, report.encoder_fovea_pad_px90_held_out);
      median_and_p90(fovea_tip_px, report.encoder_fovea_tip_px_held_out, report.encoder_fovea_tip_px90_held_out);
      report.encoder_fovea_frames_held_out = static_cast<std::int64_t>(fovea_pad_px.size());
    }
  }
  for (auto& p : model->encoder->parameters()) p.set_requires_grad(false);
  cache_tokens(model, td, show_progress ? "cache tokens" : "");
  report.token_frames = static_cast<std::size_t>(td.tokens.size(0));
  report.encoder_pretrain_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct LossRow {
  std::int64_t step;
  double loss, lr, seconds;
};

// One row of validation.csv: the probe (probe_loss) on training and on held-out samples.
struct ProbeRow {
  std::int64_t step;  // steps trained
  double training, validation;
};

std::string probe_csv(const std::vector<ProbeRow>& rows) {
  std::ostringstream os;
  os.precision(9);
  os << "step,training,validation\n";
  for (const auto& r : rows) os << r.step << ',' << r.training << ',' << r.validation << '\n';
  return os.str();
}

// The rows of a CSV the trainer wrote, header skipped, up to `up_to_step`
// (a resumed run drops those after its checkpoint); `parse` reads one row
// and says whether it could. None when the file is missing.
template <class Row, class Parse>
std::vector<Row> read_rows_up_to(const std::filesystem::path& path, std::int64_t up_to_step, Parse parse) {
  std::vector<Row> rows;
  if (!std::filesystem::exists(path)) return rows;
  std::istringstream is(read_text(path));
  std::string line;
  std::getline(is, line);  // header
  while (std::getline(is, line)) {
    Row r{};
    std::istringstream ls(line);
    if (parse(ls, r) && r.step <= up_to_step) rows.push_back(r);
  }
  return rows;
}

std::vector<ProbeRow> read_probe_csv(const std::filesystem::path& path, std::int64_t up_to_step) {
  return read_rows_up_to<ProbeRow>(path, up_to_step, [](std::istream& ls, ProbeRow& r) {
    char c;
    return static_cast<bool>(ls >> r.step >> c >> r.training >> c >> r.validation);
  });
}

std::string loss_csv(const std::vector<LossRow>& rows) {
  std::ostringstream os;
  os.precision(9);
  os << "step,loss,lr,seconds\n";
  for (const auto& r : rows) os << r.step << ',' << r.loss << ',' << r.lr << ',' << r.seconds << '\n';
  return os.str();
}

std::vector<LossRow> read_loss_csv(const std::filesystem::path& path, std::int64_t up_to_step) {
  return read_rows_up_to<LossRow>(path, up_to_step, [](std::istream& ls, LossRow& r) {
    char c;
    return static_cast<bool>(ls >> r.step >> c >> r.loss >> c >> r.lr >> c >> r.seconds);
  });
}

// The loss against step (log scale) as PNG, with the learning rate's shape.
// With a validation set, also the probes on training and held-out samples.
void write_loss_png(const std::filesystem::path& path, const std::vector<LossRow>& rows,
                    const std::vector<ProbeRow>& probes, const std::string& title) {
  if (rows.size() < 2) return;
  std::vector<double> steps, loss;
  for (const auto& r : rows) steps.push_back(static_cast<double>(r.step + 1)), loss.push_back(r.loss);
  viz::LinePlot plot(800, 400);
  plot.title(title).x_label("step").y_label("flow-matching loss").log_y();
  plot.add_series("train", steps, loss, viz::series_colour(0));
  if (probes.size() >= 2) {
    std::vector<double> at, training, validation;
    for (const auto& p : probes)
      at.push_back(static_cast<double>(p.step)), training.push_back(p.training), validation.push_back(p.validation);
    plot.add_series("training samples, fixed draw", at, training, viz::series_colour(1));
    plot.add_series("validation", at, validation, viz::series_colour(2));
  }
  plot.save_png(path);
}

// Copies every parameter and buffer of `from` into `to`, of the same build
// but for one difference allowed: a state token that reads more (the goal
// slots added to a fine-tune, appended last to its input row). Its new input
// columns start at zero, so before its first step the model acts as the one
// it came from, and the gradient teaches it what the new inputs say.
void copy_weights(const PolicyModel& from, PolicyModel& to) {
  torch::NoGradGuard no_grad;
  const auto src = from->named_parameters(), dst = to->named_parameters();
  for (const auto& p : src) {
    auto target = dst[p.key()];
    if (target.sizes() == p.value().sizes()) {
      target.copy_(p.value());
      continue;
    }
    const bool wider_state_input = p.key() == "state_proj.weight" && target.dim() == 2 &&
                                   target.size(0) == p.value().size(0) && target.size(1) > p.value().size(1);
    if (!wider_state_input)
      throw std::invalid_argument("copy_weights: " + p.key() + " differs in shape between the two models");
    target.zero_();
    target.narrow(1, 0, p.value().size(1)).copy_(p.value());
  }
  const auto src_buffers = from->named_buffers(), dst_buffers = to->named_buffers();
  for (const auto& b : src_buffers) dst_buffers[b.key()].copy_(b.value());
}

// `fill` adds the training episodes (one in memory at a time when read from
// files); `fill_validation`, when set, the held-out ones.
// planned_samples: at most how many samples `fill` gives (0: unknown, not checked).
TrainReport train_impl(const TrainOptions& opt, const std::function<void(ChunkDataset&)>& fill,
                       const std::function<void(ChunkDataset&)>& fill_validation, std::size_t planned_samples) {
  namespace fs = std::filesystem;
  TrainConfig cfg = opt.config;
  validate(cfg);
  const fs::path ckpt = opt.out_dir / "checkpoint.pt";
  at::set_num_threads(cfg.threads);

  // What the model, tokenizer and normalisers are taken from rather than
  // built: the run's own checkpoint when resuming, the one fine-tuned from
  // when initialising (--init-from); null when training from scratch.
  nlohmann::json resume_meta, init_meta;
  const bool initialising = !opt.resume && !opt.init_from.empty();
  if (opt.resume) {
    resume_meta = detail::read_checkpoint_meta(ckpt);
    // The resumed run keeps the configuration it started with.
    const auto steps = cfg.steps;
    cfg = resume_meta.at("train").get<TrainConfig>();
    cfg.steps = std::max(steps, cfg.steps);
    cfg.kill_after_step = opt.config.kill_after_step;
    cfg.poison_loss_at_step = opt.config.poison_loss_at_step;
  } else if (initialising) {
    init_meta = detail::read_checkpoint_meta(opt.init_from);
    // The weights' meaning comes with them: what built the model and what its
    // inputs and outputs are normalised by. The schedule is this run's own.
    const auto built = init_meta.at("train").get<TrainConfig>();
    cfg.variant = init_meta.at("variant").get<std::string>();
    cfg.model = built.model;
    cfg.encoder = built.encoder;
    cfg.keypoints = built.keypoints;
    cfg.object_tokens = built.object_tokens;
    cfg.tool_state = built.tool_state;
    cfg.object_yaw = built.object_yaw;
    cfg.object_turn = built.object_turn;
    cfg.fovea_zoom = built.fovea_zoom;
    cfg.true_object_positions = built.true_object_positions;
    cfg.true_object_offsets = built.true_object_offsets;
    // The one input a fine-tune may add: the goal slots (a diagnostic),
    // read through new zeroed columns of the state token (copy_weights).
    cfg.true_goal_slots = built.true_goal_slots || opt.config.true_goal_slots;
    cfg.wrist_keypoints = built.wrist_keypoints;
    cfg.action_normalisation = built.action_normalisation;
  }
  const nlohmann::json* inherited = opt.resume ? &resume_meta : initialising ? &init_meta : nullptr;
  const auto& variant = variant_by_name(cfg.variant);
  // bf16 pays only where the CPU does it natively; emulated (AVX2 only) a
  // batch-32 step measured 4.3 s against 0.29 s in fp32 (docs/results.md,
  // "Speed"). The run's config.json records what it ran with.
  if (cfg.bf16 && cpu_has_native_bf16() == false) {
    std::fprintf(stderr, "train: this CPU has no native bf16 (AVX-512 BF16 or AMX); training in fp32\n");
    cfg.bf16 = false;
  }
  ModelConfig mc = inherited ? inherited->at("model").get<ModelConfig>() : model_preset(cfg.model);
  if (!inherited && cfg.keypoints >= 0) mc.keypoints = cfg.keypoints;
  // Object tokens read the trained maps: fewer than three keypoint maps
  // turn them off unless they were asked for (then validation says why not).
  if (!inherited && mc.keypoints < 3) mc.object_tokens = 0;
  if (!inherited && cfg.object_tokens >= 0) mc.object_tokens = cfg.object_tokens;
  // Yaw is read at the object tokens' peaks: none, no yaw, unless asked for.
  if (!inherited && mc.object_tokens == 0) mc.object_yaw = false;
  if (!inherited && cfg.object_yaw >= 0) mc.object_yaw = cfg.object_yaw != 0;
  if (!inherited && !mc.object_yaw) mc.object_turn = false;  // the turn is a difference of yaws
  if (!inherited && cfg.object_turn >= 0) mc.object_turn = cfg.object_turn != 0;
  if (!inherited && cfg.tool_state >= 0) mc.tool_state = cfg.tool_state != 0;
  if (!inherited) mc.fovea_zoom = cfg.fovea_zoom;
  if (!inherited) mc.true_object_positions = cfg.true_object_positions;
  if (!inherited) mc.true_object_offsets = cfg.true_object_offsets;
  if (!inherited) mc.true_goal_slots = cfg.true_goal_slots;
  const bool adding_goal_slots = initialising && cfg.true_goal_slots && !mc.true_goal_slots;
  if (adding_goal_slots) {
    mc.true_goal_slots = true;
    std::fprintf(stderr, "train: the state token also reads the goal slots; their inputs start at zero\n");
  }
  validate(mc);
  if (planned_samples > 0) {
    const std::uint64_t per_sample = static_cast<std::uint64_t>(mc.fovea_zoom > 0 ? 3 : 2) *
                                     static_cast<std::uint64_t>(mc.image_size * mc.image_size * 3);
    require_memory_for_images(planned_samples * per_sample, available_memory_bytes(), planned_samples);
  }
  ChunkDataset ds(variant, mc, cfg.stride, cfg.task);
  fill(ds);
  ds.finish();

  const auto tok = inherited ? WordTokenizer::from_json(inherited->at("tokenizer"))
                             : WordTokenizer::build(ds.instructions());
  detail::require_distinct_instructions(tok, ds.instructions(), mc.max_text_tokens);
  const auto state_norm = inherited ? QuantileNormalizer::from_json(inherited->at("state_norm"))
                                    : QuantileNormalizer::fit(ds.state_rows(), kStateDim);
  const auto action_norm = inherited ? ChunkNormalizer::from_json(inherited->at("action_norm"))
                                     : ChunkNormalizer::fit(ds, cfg.action_normalisation);
  TensorData td = to_tensors(ds, state_norm, action_norm, tok, mc);
  td.loss_weight = approach_weighted_mask(ds, cfg, td.mask);
  // The validation set is normalised and tokenised as the training set is.
  const bool validating = static_cast<bool>(fill_validation);
  ChunkDataset validation_ds(variant, mc, cfg.stride, cfg.task);
  TensorData vtd;
  if (validating) {
    fill_validation(validation_ds);
    validation_ds.finish();
    if (validation_ds.size() == 0)
      throw std::invalid_argument("the validation episodes give no training samples for this variant and task");
    vtd = to_tensors(validation_ds, state_norm, action_norm, tok, mc);
  }

  nlohmann::json meta = {{"format", detail::kCheckpointFormat},
                         {"variant", variant.name},
                         {"model", mc},
                         {"train", cfg},
                         {"tokenizer", tok.to_json()},
                         {"state_norm", state_norm.to_json()},
                         {"action_norm", action_norm.to_json()},
                         {"tasks", ds.tasks()},
                         {"instructions", ds.instructions()},
                         {"ema", cfg.ema_decay > 0},
                         {"step", 0},
                         {"last_loss", 0.0}};
  if (initialising) {
    meta["initialised_from"] = opt.init_from.string();
    meta["initialised_from_step"] = init_meta.value("step", std::int64_t{0});
    if (adding_goal_slots) meta["goal_slots_added"] = true;
  } else if (opt.resume && resume_meta.contains("initialised_from")) {
    meta["initialised_from"] = resume_meta.at("initialised_from");
    meta["initialised_from_step"] = resume_meta.value("initialised_from_step", std::int64_t{0});
    if (resume_meta.value("goal_slots_added", false)) meta["goal_slots_added"] = true;
  }

  torch::manual_seed(derive_seed(cfg.seed, "init"));
  PolicyModel model = detail::build_model(meta);
  PolicyModel ema{nullptr};
  if (cfg.ema_decay > 0) {
    ema = detail::build_model(meta);
    for (auto& p : ema->parameters()) p.set_requires_grad(false);
  }
  TrainReport report;
  std::int64_t start = 0;
  std::vector<LossRow> rows;
  if (opt.resume) {
    // Weights first (the frozen encoder included), then freeze, then the optimizer.
    detail::load_checkpoint_into(ckpt, model, nullptr, ema.is_empty() ? nullptr : &ema);
    start = resume_meta.at("step").get<std::int64_t>();
    rows = read_loss_csv(opt.out_dir / "loss.csv", start - 1);
  } else if (initialising) {
    const auto from = detail::load_checkpoint(opt.init_from);
    const PolicyModel& served = from.ema.is_empty() ? from.model : from.ema;
    copy_weights(served, model);
    if (!ema.is_empty()) copy_weights(served, ema);
  }
  if (cfg.encoder == EncoderMode::kPretrained) {
    torch::manual_seed(derive_seed(cfg.seed, "encoder-pretrain"));
    pretrain_and_cache_encoder(model, td, cfg, inherited == nullptr, report, opt.show_progress);
    if (validating) cache_tokens(model, vtd, opt.show_progress ? "cache validation tokens" : "");
  }
  std::vector<Tensor> params;
  for (auto& p : model->parameters())
    if (p.requires_grad()) params.push_back(p);
  torch::optim::AdamW optimizer(params, torch::optim::AdamWOptions(cfg.peak_lr)
                                            .betas({cfg.beta1, cfg.beta2})
                                            .eps(cfg.eps)
                                            .weight_decay(cfg.weight_decay));
  if (opt.resume) {
    torch::serialize::InputArchive archive;
    archive.load_from(ckpt.string());
    torch::serialize::InputArchive sub;
    if (!archive.try_read("optimizer", sub))
      throw CheckpointError("checkpoint '" + ckpt.string() + "' has no optimizer state to resume");
    optimizer.load(sub);
  }

  report.samples = ds.size();
  if (cfg.state_offset_rad > 0) {
    report.state_offset_tip_shift_mm = state_offset_tip_shift_mm(ds, cfg);
    if (opt.show_progress)
      std::fprintf(stderr, "train: joint offsets of %.3f rad on %.0f %% of each batch move the cup tip %.1f mm (median)\n",
                   cfg.state_offset_rad, 100.0 * cfg.state_offset_share, report.state_offset_tip_shift_mm);
  }
  report.parameters = detail::count_parameters(*model);
  report.trainable_parameters = detail::count_parameters(*model, true);
  fs::create_directories(opt.out_dir);
  {
    nlohmann::json run = {{"train", cfg},
                          {"model", mc},
                          {"variant", variant.name},
                          {"data", opt.data_dir.string()},
                          {"validation_data", opt.validation_dir.string()},
                          {"validation_samples", validation_ds.size()},
                          {"samples", ds.size()},
                          {"token_frames", report.token_frames},
                          {"episodes", ds.episodes_used()},
                          {"parameters", report.parameters},
                          {"trainable_parameters", report.trainable_parameters},
                          {"resumed_from_step", start},
                          {"initialised_from", meta.value("initialised_from", "")},
                          {"initialised_from_step", meta.value("initialised_from_step", std::int64_t{0})},
                          {"goal_slots_added_at_init", meta.value("goal_slots_added", false)},
                          {"encoder_pretrain_seconds", report.encoder_pretrain_seconds},
                          {"encoder_pretrain_label_loss", report.encoder_pretrain_loss},
                          {"encoder_block_rmse_mm_held_out_episodes", report.encoder_block_rmse_mm_held_out},
                          {"encoder_block_keypoint_px_median_held_out_episodes", report.encoder_block_keypoint_px_held_out},
                          {"encoder_block_keypoint_px_p90_held_out_episodes", report.encoder_block_keypoint_px90_held_out},
                          {"encoder_wrist_block_keypoint_px_median_held_out_episodes",
                           report.encoder_wrist_block_keypoint_px_held_out},
                          {"encoder_wrist_block_keypoint_px_p90_held_out_episodes",
                           report.encoder_wrist_block_keypoint_px90_held_out},
                          {"encoder_object_block_px_median_held_out_episodes",
                           report.encoder_object_block_px_held_out},
                          {"encoder_object_block_px_p90_held_out_episodes", report.encoder_object_block_px90_held_out},
                          {"encoder_object_pad_px_median_held_out_episodes", report.encoder_object_pad_px_held_out},
                          {"encoder_object_pad_px_p90_held_out_episodes", report.encoder_object_pad_px90_held_out},
                          {"encoder_object_tip_px_median_held_out_episodes", report.encoder_object_tip_px_held_out},
                          {"encoder_object_tip_px_p90_held_out_episodes", report.encoder_object_tip_px90_held_out},
                          {"encoder_object_block_yaw_deg_median_held_out_episodes",
                           report.encoder_object_block_yaw_deg_held_out},
                          {"encoder_object_block_yaw_deg_p90_held_out_episodes",
                           report.encoder_object_block_yaw_deg90_held_out},
                          {"encoder_object_pad_yaw_deg_median_held_out_episodes",
                           report.encoder_object_pad_yaw_deg_held_out},
                          {"encoder_object_pad_yaw_deg_p90_held_out_episodes",
                           report.encoder_object_pad_yaw_deg90_held_out},
                          {"encoder_block_rmse_mm_train_frames", report.encoder_block_rmse_mm}};
    if (cfg.state_offset_rad > 0) run["state_offset_tip_shift_mm_median"] = report.state_offset_tip_shift_mm;
    if (mc.fovea_zoom > 0) {
      run["encoder_fovea_block_px_median_held_out_episodes"] = report.encoder_fovea_block_px_held_out;
      run["encoder_fovea_block_px_p90_held_out_episodes"] = report.encoder_fovea_block_px90_held_out;
      run["encoder_fovea_pad_px_median_held_out_episodes"] = report.encoder_fovea_pad_px_held_out;
      run["encoder_fovea_pad_px_p90_held_out_episodes"] = report.encoder_fovea_pad_px90_held_out;
      run["encoder_fovea_tip_px_median_held_out_episodes"] = report.encoder_fovea_tip_px_held_out;
      run["encoder_fovea_tip_px_p90_held_out_episodes"] = report.encoder_fovea_tip_px90_held_out;
      run["encoder_fovea_pad_frames_held_out_episodes"] = report.encoder_fovea_frames_held_out;
    }
    if (opt.resume) keep_encoder_figures(opt.out_dir / "config.json", run);
    write_text_atomically(opt.out_dir / "config.json", run.dump(2) + "\n");
  }

  // The probes, every checkpoint: the weights inference serves (the EMA's when kept).
  std::vector<ProbeRow> probes;
  if (opt.resume) probes = read_probe_csv(opt.out_dir / "validation.csv", start);
  const Tensor training_probe = validating ? probe_rows(td.frame.size(0)) : Tensor();
  const Tensor validation_probe = validating ? probe_rows(vtd.frame.size(0)) : Tensor();
  auto probe = [&](std::int64_t step) {
    auto& served = ema.is_empty() ? model : ema;
    probes.push_back({step, probe_loss(served, td, training_probe, cfg),
                      probe_loss(served, vtd, validation_probe, cfg)});
  };
  if (validating && start == 0) probe(0);

  auto save = [&](std::int64_t step, double last_loss) {
    meta["step"] = step;
    meta["last_loss"] = last_loss;
    detail::save_checkpoint(ckpt, meta, model, &optimizer, ema.is_empty() ? nullptr : &ema);
    write_text_atomically(opt.out_dir / "loss.csv", loss_csv(rows));
    if (validating) write_text_atomically(opt.out_dir / "validation.csv", probe_csv(probes));
  };

  std::unique_ptr<Progress> progress;
  if (opt.show_progress) progress = std::make_unique<Progress>("train " + variant.name, cfg.steps, start);
  const auto t0 = std::chrono::steady_clock::now();
  double elapsed_before = rows.empty() ? 0.0 : rows.back().seconds;
  double last_loss = 0.0;
  std::int64_t trained = 0;
  model->train();
  for (std::int64_t step = start; step < cfg.steps; ++step) {
    const double lr = learning_rate(cfg, step);
    for (auto& group : optimizer.param_groups())
      static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
    const auto idx = batch_indices(cfg.seed, step, cfg.batch, ds.size());
    auto gen = at::make_generator<at::CPUGeneratorImpl>(
        derive_seed(cfg.seed + static_cast<std::uint64_t>(step), "train-flow"));
    optimizer.zero_grad();
    Tensor loss;
    {
      AutocastScope autocast(cfg.bf16);
      auto in = batch_inputs(td, model, idx);
      auto targets = td.actions.index_select(0, idx);
      if (cfg.state_offset_rad > 0) offset_states(ds, state_norm, action_norm, mc, cfg, step, idx, in.state, targets);
      if (cfg.head_grid_dropout > 0) in.visual_keep = head_grid_keep(cfg, mc, step, in.visual.size(0));
      const auto prefix = model->encode_prefix(in);
      loss = model->flow_loss(prefix, targets, td.loss_weight.index_select(0, idx), gen);
    }
    if (step + 1 == cfg.poison_loss_at_step) loss = loss * std::numeric_limits<float>::quiet_NaN();
    const double value = loss.item<double>();
    if (!std::isfinite(value)) {
      if (progress) progress->finish("diverged");
      throw TrainingDiverged("training diverged at step " + std::to_string(step + 1) +
                             ": the loss is " + std::to_string(value) +
                             "; the last good checkpoint (step " +
                             std::to_string(meta["step"].get<std::int64_t>()) + ") is kept in '" +
                             ckpt.string() + "'");
    }
    loss.backward();
    torch::nn::utils::clip_grad_norm_(params, cfg.grad_clip);
    optimizer.step();
    if (!ema.is_empty()) {
      torch::NoGradGuard no_grad;
      auto src = model->parameters();
      auto dst = ema->parameters();
      for (std::size_t i = 0; i < src.size(); ++i)
        dst[i].mul_(cfg.ema_decay).add_(src[i].detach(), 1.0 - cfg.ema_decay);
    }
    ++trained;
    last_loss = value;
    if (report.first_loss == 0.0) report.first_loss = value;
    const double secs = elapsed_before +
                        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rows.push_back({step, value, lr, secs});
    if (progress) {
      std::ostringstream d;
      d.precision(4);
      d << "loss " << value << " lr " << lr;
      if (!probes.empty()) d << " validation " << probes.back().validation;
      progress->update(step + 1, d.str());
    }
    if (step + 1 == cfg.kill_after_step) {  // test hook: stop as a kill would, no final save
      report.final_step = step + 1;
      return report;
    }
    if ((step + 1) % cfg.checkpoint_every == 0 || step + 1 == cfg.steps) {
      if (!detail::all_finite(*model))
        throw TrainingDiverged("training diverged at step " + std::to_string(step + 1) +
                               ": the weights hold NaN or inf; the last good checkpoint (step " +
                               std::to_string(meta["step"].get<std::int64_t>()) + ") is kept");
      if (validating) probe(step + 1);
      save(step + 1, value);
    }
  }
  if (progress) progress->finish();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  report.final_step = std::max(start, cfg.steps);
  report.samples_per_second = report.seconds > 0 ? trained * cfg.batch / report.seconds : 0;
  {
    std::vector<double> durations;
    for (std::size_t i = static_cast<std::size_t>(std::max<std::int64_t>(0, static_cast<std::int64_t>(rows.size()) - trained)) + 2;
         i < rows.size(); ++i)
      durations.push_back(rows[i].seconds - rows[i - 1].seconds);
    if (!durations.empty()) {
      std::nth_element(durations.begin(), durations.begin() + durations.size() / 2, durations.end());
      report.median_step_seconds = durations[durations.size() / 2];
    } else if (trained > 0) {
      report.median_step_seconds = report.seconds / trained;
    }
  }
  {
    const std::size_t n = std::min<std::size_t>(rows.size(), 10);
    double sum = 0;
    for (std::size_t i = rows.size() - n; i < rows.size(); ++i) sum += rows[i].loss;
    report.last_loss = n ? sum / n : last_loss;
    if (!rows.empty()) report.first_loss = rows.front().loss;
  }
  if (!probes.empty()) {
    report.validation_loss = probes.back().validation;
    report.validation_training_loss = probes.back().training;
    const auto best = std::min_element(probes.begin(), probes.end(),
                                       [](const ProbeRow& a, const ProbeRow& b) { return a.validation < b.validation; });
    report.best_validation_loss = best->validation;
    report.best_validation_step = best->step;
  }
  write_loss_png(opt.out_dir / "loss.png", rows, probes,
                 "Training loss: " + variant.name + " (" + cfg.preset + ")");
  return report;
}

}  // namespace

LossProbe probe_checkpoint_loss(const std::filesystem::path& checkpoint,
                                const std::vector<std::filesystem::path>& files, int threads) {
  at::set_num_threads(threads);
  auto loaded = detail::load_checkpoint(checkpoint_file(checkpoint));
  const auto& meta = loaded.meta;
  const auto cfg = meta.at("train").get<TrainConfig>();
  const auto mc = meta.at("model").get<ModelConfig>();
  ChunkDataset ds(variant_by_name(meta.at("variant").get<std::string>()), mc, cfg.stride, cfg.task);
  for (const auto& f : files) ds.add(data::read_episode(f));
  ds.finish();
  if (ds.size() == 0)
    throw std::invalid_argument("the episodes give no samples for this checkpoint's variant and task");
  TensorData td = to_tensors(ds, QuantileNormalizer::from_json(meta.at("state_norm")),
                             ChunkNormalizer::from_json(meta.at("action_norm")),
                             WordTokenizer::from_json(meta.at("tokenizer")), mc);
  auto& served = loaded.ema.is_empty() ? loaded.model : loaded.ema;
  // Tokens from the frozen encoder, cached as training caches them.
  if (cfg.encoder == EncoderMode::kPretrained) cache_tokens(loaded.model, td);
  const auto rows = probe_rows(td.frame.size(0));
  return {probe_loss(served, td, rows, cfg), ds.size(), static_cast<std::size_t>(rows.size(0))};
}

TrainReport train_on_episodes(const TrainOptions& options, const std::vector<data::Episode>& episodes,
                              const std::vector<data::Episode>& validation) {
  std::function<void(ChunkDataset&)> fill_validation;
  if (!validation.empty())
    fill_validation = [&](ChunkDataset& ds) {
      for (const auto& ep : validation) ds.add(ep);
    };
  return train_impl(
      options,
      [&](ChunkDataset& ds) {
        for (const auto& ep : episodes) ds.add(ep);
      },
      fill_validation, 0);
}

namespace {
// The file an episode path names, links resolved: a mixture's links to one
// file share it (ChunkDataset::add_again).
std::string episode_source(const std::filesystem::path& path) {
  return std::filesystem::weakly_canonical(path).string();
}
}  // namespace

TrainReport train(const TrainOptions& options) {
  validate(options.config);
  std::string task = options.config.task;
  if (options.resume) task = detail::read_checkpoint_meta(options.out_dir / "checkpoint.pt")
                                 .at("train").at("task").get<std::string>();
  const auto files = episode_files(options.data_dir, task);
  // Reading a corpus of a thousand episodes takes minutes.
  auto read_all = [show = options.show_progress](const std::vector<std::filesystem::path>& paths,
                                                 const std::string& label, ChunkDataset& ds) {
    std::unique_ptr<Progress> progress;
    if (show) progress = std::make_unique<Progress>(label, static_cast<std::int64_t>(paths.size()));
    for (std::size_t i = 0; i < paths.size(); ++i) {
      // A mixture's further links to one file are kept without reading it again.
      const std::string source = episode_source(paths[i]);
      if (!ds.add_again(source)) ds.add(data::read_episode(paths[i]), source);
      if (progress) progress->update(static_cast<std::int64_t>(i + 1));
    }
    if (progress) progress->finish();
  };
  std::function<void(ChunkDataset&)> fill_validation;
  if (!options.validation_dir.empty()) {
    std::vector<std::filesystem::path> held_out;
    try {
      held_out = episode_files(options.validation_dir, task);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("validation episodes: ") + e.what());
    }
    fill_validation = [held_out, read_all](ChunkDataset& ds) { read_all(held_out, "read validation episodes", ds); };
  }
  // Each episode gives a sample every stride frames; its length is in the
  // metadata, so a corpus too large for memory is refused before it is read.
  // The images are kept once per distinct file (ChunkDataset::add_again).
  std::size_t planned_samples = 0;
  const auto stride = static_cast<std::size_t>(options.config.stride);
  std::set<std::string> distinct;
  for (const auto& f : files) {
    if (!distinct.insert(episode_source(f)).second) continue;
    std::size_t length = 0;
    (void)data::read_episode_meta(f, &length);
    planned_samples += (length + stride - 1) / stride;
  }
  return train_impl(
      options,
      [&](ChunkDataset& ds) { read_all(files, "read episodes", ds); }, fill_validation, planned_samples);
}

void require_memory_for_images(std::uint64_t needed, std::optional<std::uint64_t> available, std::size_t samples) {
  if (!available || static_cast<double>(needed) <= 0.9 * static_cast<double>(*available)) return;
  constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;
  char message[400];
  std::snprintf(message, sizeof message,
                "the training images need about %.1f GiB (%zu samples), and %.1f GiB of memory is available: "
                "train on fewer episodes, or stop what else holds the memory (another training?)",
                static_cast<double>(needed) / kGiB, samples, static_cast<double>(*available) / kGiB);
  throw std::invalid_argument(message);
}

}  // namespace clap::policy
