// Normaliser, tokenizer, resize, state and chunk targets (see transforms.h).
#include "clap/policy/transforms.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <set>
#include <stdexcept>
#include <utility>

#include "clap/data/episode_io.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/tasks/task_layout.h"

namespace clap::policy {

namespace {
constexpr float kNormEps = 1e-6f;  // pi0.5's epsilon in the quantile normaliser

float quantile(std::vector<float>& v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return static_cast<float>(v[lo] + frac * (v[hi] - v[lo]));
}
}  // namespace

QuantileNormalizer QuantileNormalizer::fit(const std::vector<float>& rows, int dim) {
  if (dim <= 0 || rows.empty() || rows.size() % static_cast<std::size_t>(dim) != 0)
    throw std::invalid_argument("QuantileNormalizer::fit: need a non-empty multiple of " +
                                std::to_string(dim) + " values, got " + std::to_string(rows.size()));
  const std::size_t n = rows.size() / dim;
  QuantileNormalizer q;
  std::vector<float> column(n);
  for (int d = 0; d < dim; ++d) {
    for (std::size_t i = 0; i < n; ++i) column[i] = rows[i * dim + d];
    if (std::any_of(column.begin(), column.end(), [](float x) { return !std::isfinite(x); }))
      throw std::invalid_argument("QuantileNormalizer::fit: non-finite value in dimension " +
                                  std::to_string(d));
    q.q01_.push_back(quantile(column, 0.01));
    q.q99_.push_back(quantile(column, 0.99));
  }
  return q;
}

void QuantileNormalizer::normalize(float* x) const {
  for (std::size_t d = 0; d < q01_.size(); ++d)
    x[d] = (x[d] - q01_[d]) / (q99_[d] - q01_[d] + kNormEps) * 2.0f - 1.0f;
}

void QuantileNormalizer::unnormalize(float* y) const {
  for (std::size_t d = 0; d < q01_.size(); ++d)
    y[d] = (y[d] + 1.0f) / 2.0f * (q99_[d] - q01_[d] + kNormEps) + q01_[d];
}

nlohmann::json QuantileNormalizer::to_json() const { return {{"q01", q01_}, {"q99", q99_}}; }

QuantileNormalizer QuantileNormalizer::from_quantiles(std::vector<float> q01, std::vector<float> q99) {
  if (q01.size() != q99.size()) throw std::invalid_argument("normaliser: q01/q99 sizes differ");
  QuantileNormalizer q;
  q.q01_ = std::move(q01);
  q.q99_ = std::move(q99);
  return q;
}

QuantileNormalizer QuantileNormalizer::from_json(const nlohmann::json& j) {
  return from_quantiles(j.at("q01").get<std::vector<float>>(), j.at("q99").get<std::vector<float>>());
}

namespace {
std::vector<std::string> split_words(const std::string& text) {
  std::vector<std::string> words;
  std::string cur;
  for (char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (std::isalnum(c)) {
      cur.push_back(static_cast<char>(std::tolower(c)));
    } else if (!cur.empty()) {
      words.push_back(cur);
      cur.clear();
    }
  }
  if (!cur.empty()) words.push_back(cur);
  return words;
}
}  // namespace

WordTokenizer WordTokenizer::build(const std::vector<std::string>& texts) {
  std::set<std::string> vocab;
  for (const auto& t : texts)
    for (auto& w : split_words(t)) vocab.insert(w);
  WordTokenizer tok;
  tok.words_.assign(vocab.begin(), vocab.end());
  return tok;
}

std::vector<std::int64_t> WordTokenizer::encode(const std::string& text, int max_tokens,
                                                std::vector<std::uint8_t>* mask) const {
  std::vector<std::int64_t> ids(static_cast<std::size_t>(max_tokens), 0);
  if (mask) mask->assign(static_cast<std::size_t>(max_tokens), 0);
  const auto words = split_words(text);
  for (std::size_t i = 0; i < words.size() && i < ids.size(); ++i) {
    const auto it = std::lower_bound(words_.begin(), words_.end(), words[i]);
    ids[i] = (it != words_.end() && *it == words[i]) ? (it - words_.begin()) + 2 : 1;
    if (mask) (*mask)[i] = 1;
  }
  return ids;
}

nlohmann::json WordTokenizer::to_json() const { return {{"words", words_}}; }

WordTokenizer WordTokenizer::from_json(const nlohmann::json& j) {
  WordTokenizer tok;
  tok.words_ = j.at("words").get<std::vector<std::string>>();
  if (!std::is_sorted(tok.words_.begin(), tok.words_.end()))
    throw std::invalid_argument("tokenizer: vocabulary is not sorted");
  return tok;
}

std::vector<std::uint8_t> resize_rgb(const std::uint8_t* rgb, int width, int height, int size) {
  if (rgb == nullptr || width <= 0 || height <= 0 || size <= 0)
    throw std::invalid_argument("resize_rgb: empty image (" + std::to_string(width) + "x" +
                                std::to_string(height) + ")");
  std::vector<std::uint8_t> out(static_cast<std::size_t>(size) * size * 3);
  if (width == size && height == size) {
    std::copy(rgb, rgb + out.size(), out.begin());
    return out;
  }
  // Box filter over the source pixels each output pixel covers (at least one).
  for (int oy = 0; oy < size; ++oy) {
    const int y0 = oy * height / size;
    const int y1 = std::max(y0 + 1, (oy + 1) * height / size);
    for (int ox = 0; ox < size; ++ox) {
      const int x0 = ox * width / size;
      const int x1 = std::max(x0 + 1, (ox + 1) * width / size);
      for (int c = 0; c < 3; ++c) {
        int sum = 0;
        for (int y = y0; y < y1; ++y)
          for (int x = x0; x < x1; ++x) sum += rgb[(static_cast<std::size_t>(y) * width + x) * 3 + c];
        out[(static_cast<std::size_t>(oy) * size + ox) * 3 + c] =
            static_cast<std::uint8_t>((sum + (y1 - y0) * (x1 - x0) / 2) / ((y1 - y0) * (x1 - x0)));
      }
    }
  }
  return out;
}

std::array<float, kToolStateDim> tool_state(const JointVector& q) {
  const kinematics::Transform t = kinematics::forward_kinematics(q, kinematics::Frame::kTool);
  const double p[3] = {t.position.x, t.position.y, t.position.z};
  const Vec3 axis = t.axis_x();  // the cup axis (sim/scene_mjcf.cpp's flange body)
  std::array<float, kToolStateDim> s{};
  for (int i = 0; i < 3; ++i)
    s[i] = static_cast<float>((p[i] - kToolStateCentreM[static_cast<std::size_t>(i)]) / kToolStateScaleM);
  s[3] = static_cast<float>(axis.x);
  s[4] = static_cast<float>(axis.y);
  s[5] = static_cast<float>(axis.z);
  return s;
}

std::array<float, kObjectOffsetDim> true_object_offsets(const std::vector<float>& labels) {
  if (labels.size() != kPrivilegedLabelDim)
    throw std::invalid_argument("true_object_offsets: expected " + std::to_string(kPrivilegedLabelDim) +
                                " privileged labels, got " + std::to_string(labels.size()));
  const double scale = kToolStateScaleM;
  const double tip_x = labels[0], tip_y = labels[1], tip_z = labels[2];
  if (!std::isfinite(tip_x) || !std::isfinite(tip_y) || !std::isfinite(tip_z) || !std::isfinite(labels[3]) ||
      !std::isfinite(labels[4]))
    throw std::invalid_argument("true_object_offsets: the cup tip or the pad is not finite in the labels");
  const double tip_azimuth = std::atan2(tip_y, tip_x), tip_radius = std::hypot(tip_x, tip_y);
  // The azimuth difference wrapped to (-pi, pi]: the base joint's turn to the object.
  const auto turn_to = [&](double x, double y) {
    return std::remainder(std::atan2(y, x) - tip_azimuth, 2 * std::numbers::pi);
  };
  std::array<float, kObjectOffsetDim> out{};
  std::size_t k = 0;
  const auto put = [&](double v) { out[k++] = static_cast<float>(v); };
  const double pad_x = labels[3], pad_y = labels[4];
  put((pad_x - tip_x) / scale);
  put((pad_y - tip_y) / scale);
  put(turn_to(pad_x, pad_y));
  put((std::hypot(pad_x, pad_y) - tip_radius) / scale);
  for (std::size_t b = 0; b < 4; ++b) {
    const std::size_t c = 9 + 5 * b;  // privileged_labels: x, y, z, cos 4 yaw, sin 4 yaw
    const double x = labels[c], y = labels[c + 1], z = labels[c + 2];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
      k += 6;  // absent: zeros
      continue;
    }
    put(1.0);
    put((x - tip_x) / scale);
    put((y - tip_y) / scale);
    put((z - tip_z) / scale);
    put(turn_to(x, y));
    put((std::hypot(x, y) - tip_radius) / scale);
  }
  return out;
}

std::array<float, kGoalSlotDim> true_goal_slots(const std::vector<float>& row) {
  const std::size_t blocks = row.size() >= 6 && (row.size() - 6) % 4 == 0 ? (row.size() - 6) / 4 : 0;
  if (blocks != 1 && blocks != 2 && blocks != 4)
    throw std::invalid_argument("true_goal_slots: a ground-truth row of " + std::to_string(row.size()) +
                                " values is not P1's, P2's or P4's (cup 3, pad 3, then 4 a block)");
  for (std::size_t i = 0; i < 6; ++i)
    if (!std::isfinite(row[i]))
      throw std::invalid_argument("true_goal_slots: the cup tip or the pad is not finite in the ground truth");
  sim::SceneSpec scene;
  scene.task = blocks == 1 ? sim::Task::kP1 : blocks == 2 ? sim::Task::kP2 : sim::Task::kP4;
  scene.pad.position = {row[3], row[4]};
  scene.pad.yaw = row[5];
  const auto slots = tasks::goal_slots(scene.task);
  const auto nominal = tasks::goal_poses(scene);
  const auto block_centre = [&](std::size_t b) -> Vec3 { return {row[6 + 4 * b], row[7 + 4 * b], row[8 + 4 * b]}; };
  // The block at the height of a slot centred at p nearest it and within
  // `across` of it, or -1.
  const auto nearest_within = [&](const Vec3& p, double across) {
    int best = -1;
    for (std::size_t b = 0; b < blocks; ++b) {
      const Vec3 c = block_centre(b);
      const double d = std::hypot(c.x - p.x, c.y - p.y);
      if (std::isfinite(d) && std::isfinite(c.z) && d <= across && std::fabs(c.z - p.z) <= kGoalSlotFilledVerticalM) {
        best = static_cast<int>(b);
        across = d;  // a later one must be nearer
      }
    }
    return best;
  };
  const auto filling = [&](const Vec3& p) { return nearest_within(p, kGoalSlotFilledLateralM); };
  std::vector<Vec3> centre(slots.size());
  std::array<float, kGoalSlotDim> out{};
  for (std::size_t s = 0; s < slots.size(); ++s) {
    centre[s] = nominal[s].position;
    if (slots[s].support >= 0) {  // slots come after their supports (task_layout.h)
      // Any block standing on the support's place, however far off it was set down.
      const int under = nearest_within(centre[static_cast<std::size_t>(slots[s].support)], tasks::kHalfEdgeM);
      if (under >= 0) {
        centre[s] = block_centre(static_cast<std::size_t>(under));
        centre[s].z += sim::kBlockEdgeM;
      }
    }
    float* v = out.data() + 5 * s;
    v[0] = 1.0f;
    v[1] = filling(centre[s]) >= 0 ? 1.0f : 0.0f;
    v[2] = static_cast<float>((centre[s].x - row[0]) / kToolStateScaleM);
    v[3] = static_cast<float>((centre[s].y - row[1]) / kToolStateScaleM);
    v[4] = static_cast<float>((centre[s].z - row[2]) / kToolStateScaleM);
  }
  return out;
}

std::vector<float> state_token_input(const std::array<float, kStateDim>& normalised_state,
                                     const JointVector& q, const ModelConfig& config,
                                     const std::vector<float>& labels, const std::vector<float>& goal_slots) {
  std::vector<float> row(normalised_state.begin(), normalised_state.end());
  if (config.tool_state) {
    const auto tool = tool_state(q);
    row.insert(row.end(), tool.begin(), tool.end());
  }
  if (config.true_object_offsets) {
    if (labels.empty())
      throw std::invalid_argument(
          "this model's state token reads the true object offsets (true_object_offsets, a diagnostic) and "
          "needs the simulator's labels: a real arm has none");
    const auto offsets = true_object_offsets(labels);
    row.insert(row.end(), offsets.begin(), offsets.end());
  }
  if (config.true_goal_slots) {
    if (goal_slots.size() != static_cast<std::size_t>(kGoalSlotDim))
      throw std::invalid_argument(
          "this model's state token reads the true goal slots (true_goal_slots, a diagnostic) and needs them "
          "from the simulator's ground truth: a real arm has none");
    row.insert(row.end(), goal_slots.begin(), goal_slots.end());
  }
  return row;
}

NormalisedSample normalised_sample(const ChunkDataset& dataset, std::size_t i, const JointVector& offset,
                                   const QuantileNormalizer& state_norm, const ChunkNormalizer& action_norm,
                                   const ModelConfig& config) {
  auto s = dataset.state(i);
  JointVector q{};
  for (int j = 0; j < kNumArmJoints; ++j) {
    s[j] += static_cast<float>(offset[j]);
    q[j] = s[j];
  }
  state_norm.normalize(s.data());
  NormalisedSample out{state_token_input(s, q, config, dataset.privileged(i), dataset.goal_slots(i)), {}};
  const int K = dataset.chunk();
  out.chunk.assign(dataset.actions(i), dataset.actions(i) + static_cast<std::size_t>(K) * kActionDim);
  for (int k = 0; k < K; ++k) {
    float* row = out.chunk.data() + static_cast<std::size_t>(k) * kActionDim;
    for (int j = 0; j < kNumArmJoints; ++j) row[j] -= static_cast<float>(offset[j]);
    action_norm.normalize(row, k);
  }
  return out;
}

std::array<float, kStateDim> make_state(const JointVector& q, double u) {
  std::array<float, kStateDim> s{};
  for (int j = 0; j < kNumArmJoints; ++j) s[j] = static_cast<float>(q[j]);
  s[kNumArmJoints] = static_cast<float>(u);
  return s;
}

const std::vector<std::string>& head_camera_keys() {
  static const std::vector<std::string> keys = {"third_person", "head", "cam_high", "base_0_rgb"};
  return keys;
}
const std::vector<std::string>& wrist_camera_keys() {
  static const std::vector<std::string> keys = {"wrist", "cam_wrist", "left_wrist_0_rgb"};
  return keys;
}

namespace {
const data::ImageSequence& find_camera(const data::Episode& ep,
                                       const std::vector<std::string>& keys, const char* role) {
  for (const auto& k : keys) {
    const auto it = ep.images.find(k);
    if (it != ep.images.end()) return it->second;
  }
  std::string have;
  for (const auto& [k, v] : ep.images) have += (have.empty() ? "" : ", ") + k;
  throw std::invalid_argument(std::string("episode (task ") + ep.meta.task + ", seed " +
                              std::to_string(ep.meta.seed) + ") has no " + role +
                              " camera; images present: [" + have + "]");
}

}  // namespace

std::vector<float> approach_loss_weights(const float* actions, const float* mask, int K, double weight,
                                         int window) {
  if (!(weight > 0)) throw std::invalid_argument("approach weight must be > 0");
  if (window < 0) throw std::invalid_argument("approach window must be >= 0 steps");
  auto sucks = [&](int k) {
    return suction_code_from_scalar(actions[k * kActionDim + kNumArmJoints]) == SuctionCode::kSuck;
  };
  std::vector<float> w(static_cast<std::size_t>(K), 1.0f);
  for (int k = 1; k < K; ++k)
    if (sucks(k) != sucks(k - 1))
      for (int j = std::max(0, k - window); j <= k; ++j) w[static_cast<std::size_t>(j)] = static_cast<float>(weight);
  for (int k = 0; k < K; ++k) w[static_cast<std::size_t>(k)] *= mask[k];
  return w;
}

std::vector<float> privileged_labels(const std::vector<float>& row) {
  // Yaw is regressed as harmonics that respect the objects' symmetry: a
  // square block looks the same every 90 deg (4 psi); the pads every 180 deg
  // (P4's long pad) or 90 deg (the square one), so both harmonics. The raw
  // angle would jump at +-pi and ask the encoder to tell apart views that are
  // identical. Blocks are sorted by world x: in the mono setting nothing in
  // an image says which block is "block 0", so index order is no target.
  std::vector<float> out(kPrivilegedLabelDim, std::nanf(""));
  if (row.size() < 6) return out;
  std::copy_n(row.begin(), 3, out.begin());  // cup tip xyz
  const float pad_yaw = row[5];
  const float pad[6] = {row[3], row[4], std::cos(2 * pad_yaw), std::sin(2 * pad_yaw),
                        std::cos(4 * pad_yaw), std::sin(4 * pad_yaw)};
  std::copy_n(pad, 6, out.begin() + 3);
  std::vector<std::array<float, 4>> blocks;
  for (std::size_t b = 6; b + 4 <= row.size() && blocks.size() < 4; b += 4)
    blocks.push_back({row[b], row[b + 1], row[b + 2], row[b + 3]});
  std::sort(blocks.begin(), blocks.end(), [](const auto& a, const auto& b) { return a[0] < b[0]; });
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const auto& k = blocks[i];
    const float f[5] = {k[0], k[1], k[2], std::cos(4 * k[3]), std::sin(4 * k[3])};
    std::copy_n(f, 5, out.begin() + 9 + 5 * static_cast<std::ptrdiff_t>(i));
  }
  return out;
}

ChunkDataset::ChunkDataset(const VariantSpec& variant, const ModelConfig& config, int stride,
                           const std::string& task)
    : variant_(&variant), stride_(stride), task_(task), image_size_(config.image_size),
      chunk_(config.chunk), cameras_(config.fovea_zoom > 0 ? 3 : 2), fovea_zoom_(config.fovea_zoom),
      goal_slots_(config.true_goal_slots) {
  if (stride < 1) throw std::invalid_argument("ChunkDataset: stride must be >= 1");
}

ChunkDataset::ChunkDataset(const std::vector<data::Episode>& episodes, const VariantSpec& variant,
                           const ModelConfig& config, int stride, const std::string& task)
    : ChunkDataset(variant, config, stride, task) {
  for (const auto& ep : episodes) add(ep);
  finish();
}

void ChunkDataset::add(const data::Episode& ep) {
  if (!task_.empty() && ep.meta.task != task_) return;
  if (!variant_->phase_patches && ep.meta.segment != data::SegmentKind::kFull) return;
  const std::size_t T = ep.length();
  if (T == 0) return;
  const auto bad = [&](const std::string& what) {
    return std::invalid_argument("episode (task " + ep.meta.task + ", seed " +
                                 std::to_string(ep.meta.seed) + "): " + what);
  };
  if (ep.action_arm.size() != T || ep.action_suction.size() != T ||
      ep.suction_command.size() != T || ep.u.size() != T)
    throw bad("per-frame fields differ in length from qpos (" + std::to_string(T) + ")");
  const auto& head = find_camera(ep, head_camera_keys(), "head");
  const auto& wrist = find_camera(ep, wrist_camera_keys(), "wrist");
  if (head.size() != T || wrist.size() != T)
    throw bad("camera frame count differs from qpos length " + std::to_string(T));
  std::vector<const data::ImageSequence*> cameras = {&head, &wrist};
  if (fovea_zoom_ > 0) {
    // The window the fovea shows is computed from the joints and the zoom,
    // so frames recorded at another zoom would be read at the wrong place.
    const auto it_fovea = ep.images.find(kFoveaCamera);
    if (it_fovea == ep.images.end() || ep.meta.fovea_zoom <= 0)
      throw bad("the model reads a fovea (zoom " + std::to_string(fovea_zoom_) +
                ") and this episode has none: record with clap collect --fovea-zoom");
    if (std::abs(ep.meta.fovea_zoom - fovea_zoom_) > 1e-9)
      throw bad("fovea recorded at zoom " + std::to_string(ep.meta.fovea_zoom) + ", the model reads zoom " +
                std::to_string(fovea_zoom_));
    if (it_fovea->second.size() != T) throw bad("fovea frame count differs from qpos length " + std::to_string(T));
    cameras.push_back(&it_fovea->second);
  }
  const bool have_priv = ep.privileged_state.size() == T;
  const auto it = std::find(instructions_.begin(), instructions_.end(), ep.meta.instruction);
  const auto instruction = static_cast<std::size_t>(it - instructions_.begin());
  if (it == instructions_.end()) instructions_.push_back(ep.meta.instruction);
  task_set_.insert(ep.meta.task);
  tasks_.assign(task_set_.begin(), task_set_.end());
  ++episodes_used_;
  for (std::size_t t = 0; t < T; t += static_cast<std::size_t>(stride_)) {
    Sample s;
    s.frame = frames_++;  // its images are appended below
    s.episode = episodes_used_ - 1;
    // eq. (2): the state field carries the pressure (u_t = 1 - h_t) or the command.
    const double u = variant_->semantics == StateSemantics::kPressure
                         ? static_cast<double>(ep.u[t])
                         : u_from_command(static_cast<SuctionCode>(ep.suction_command[t]));
    s.state = make_state(ep.qpos[t], u);
    s.actions.resize(static_cast<std::size_t>(chunk_) * kActionDim);
    s.mask.resize(static_cast<std::size_t>(chunk_));
    for (int k = 0; k < chunk_; ++k) {
      const std::size_t idx = std::min(t + static_cast<std::size_t>(k), T - 1);
      s.mask[k] = (t + k < T) ? 1.0f : 0.0f;
      float* a = &s.actions[static_cast<std::size_t>(k) * kActionDim];
      for (int j = 0; j < kNumArmJoints; ++j)
        a[j] = static_cast<float>(ep.action_arm[idx][j] - ep.qpos[t][j]);
      a[kNumArmJoints] = relaxed_suction_target(ep.action_suction[idx]);
    }
    s.instruction = instruction;
    if (have_priv) {
      s.privileged = privileged_labels(ep.privileged_state[t]);
      if (goal_slots_) {
        const auto slots = true_goal_slots(ep.privileged_state[t]);
        s.goal_slots.assign(slots.begin(), slots.end());
      }
    }
    for (const auto* cam : cameras) {
      const auto px = resize_rgb(cam->frames.data() + t * cam->width * cam->height * 3,
                                 cam->width, cam->height, image_size_);
      pixels_.insert(pixels_.end(), px.begin(), px.end());
    }
    samples_.push_back(std::move(s));
  }
}

void ChunkDataset::add(const data::Episode& ep, const std::string& source) {
  const std::size_t first = samples_.size(), used = episodes_used_;
  add(ep);
  readings_[source] = {first, samples_.size(), episodes_used_ != used};
}

bool ChunkDataset::add_again(const std::string& source) {
  const auto it = readings_.find(source);
  if (it == readings_.end()) return false;
  if (!it->second.used) return true;
  for (std::size_t i = it->second.first; i < it->second.last; ++i) {
    Sample again = samples_[i];  // its frame index points at the first reading's pixels
    again.episode = episodes_used_;
    samples_.push_back(std::move(again));
  }
  ++episodes_used_;
  return true;
}

void ChunkDataset::finish() {
  if (samples_.empty())
    throw std::invalid_argument("no training samples: no episode matches task '" +
                                (task_.empty() ? std::string("any") : task_) + "'" +
                                (variant_->phase_patches ? "" : " among full-task episodes"));
}

const std::uint8_t* ChunkDataset::head(std::size_t i) const {
  return pixels_.data() + samples_[i].frame * static_cast<std::size_t>(cameras_) * image_size_ * image_size_ * 3;
}
const std::uint8_t* ChunkDataset::wrist(std::size_t i) const {
  return head(i) + static_cast<std::size_t>(image_size_) * image_size_ * 3;
}
const std::uint8_t* ChunkDataset::fovea(std::size_t i) const {
  if (cameras_ < 3) throw std::logic_error("ChunkDataset::fovea: the dataset keeps no fovea");
  return head(i) + 2 * static_cast<std::size_t>(image_size_) * image_size_ * 3;
}

std::vector<float> ChunkDataset::state_rows() const {
  std::vector<float> rows;
  rows.reserve(samples_.size() * kStateDim);
  for (const auto& s : samples_) rows.insert(rows.end(), s.state.begin(), s.state.end());
  return rows;
}

std::vector<float> ChunkDataset::action_rows() const {
  std::vector<float> rows;
  for (const auto& s : samples_)
    for (int k = 0; k < chunk_; ++k)
      if (s.mask[k] > 0)
        rows.insert(rows.end(), s.actions.begin() + k * kActionDim,
                    s.actions.begin() + (k + 1) * kActionDim);
  return rows;
}

std::vector<float> ChunkDataset::action_rows_at(int step) const {
  if (step < 0 || step >= chunk_)
    throw std::out_of_range("chunk step " + std::to_string(step) + " is outside [0, " + std::to_string(chunk_) + ")");
  std::vector<float> rows;
  for (const auto& s : samples_)
    if (s.mask[step] > 0)
      rows.insert(rows.end(), s.actions.begin() + step * kActionDim, s.actions.begin() + (step + 1) * kActionDim);
  return rows;
}

namespace {
float compand(float x, double s) {
  return static_cast<float>(std::copysign(s * std::log1p(std::abs(x) / s), x));
}
float expand(float c, double s) { return static_cast<float>(std::copysign(s * std::expm1(std::abs(c) / s), c)); }
}  // namespace

ChunkNormalizer ChunkNormalizer::fit(const ChunkDataset& dataset, ActionNormalisation how) {
  ChunkNormalizer n;
  auto rows = dataset.action_rows();
  if (how == ActionNormalisation::kCompanded) {
    n.compand_rad_ = kCompandScaleRad;
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (i % kActionDim < kNumArmJoints) rows[i] = compand(rows[i], n.compand_rad_);
  }
  n.pooled_ = QuantileNormalizer::fit(rows, kActionDim);
  if (how != ActionNormalisation::kPerStep) return n;
  const auto& lo = n.pooled_.q01();
  const auto& hi = n.pooled_.q99();
  for (int k = 0; k < dataset.chunk(); ++k) {
    const auto step_rows = dataset.action_rows_at(k);
    if (step_rows.empty()) {  // episodes shorter than the chunk: nothing of its own to fit
      n.per_step_.push_back(n.pooled_);
      continue;
    }
    auto q = QuantileNormalizer::fit(step_rows, kActionDim);
    std::vector<float> q01 = q.q01(), q99 = q.q99();
    for (int d = 0; d < kActionDim; ++d) {
      const float floor = static_cast<float>(kMinPerStepRangeFraction) * (hi[d] - lo[d]);
      if (q99[d] - q01[d] < floor) {
        const float mid = 0.5f * (q01[d] + q99[d]);
        q01[d] = mid - 0.5f * floor, q99[d] = mid + 0.5f * floor;
      }
    }
    n.per_step_.push_back(QuantileNormalizer::from_quantiles(std::move(q01), std::move(q99)));
  }
  return n;
}

ActionNormalisation ChunkNormalizer::how() const {
  if (per_step()) return ActionNormalisation::kPerStep;
  return compand_rad_ > 0 ? ActionNormalisation::kCompanded : ActionNormalisation::kPooled;
}

const QuantileNormalizer& ChunkNormalizer::at(int step) const {
  if (per_step_.empty()) return pooled_;
  if (step < 0 || step >= steps())
    throw std::out_of_range("ChunkNormalizer: chunk step " + std::to_string(step) + " outside its " +
                            std::to_string(steps()) + " fitted steps");
  return per_step_[static_cast<std::size_t>(step)];
}

double ChunkNormalizer::range(int step, int dim) const {
  const auto& q = at(step);
  const auto d = static_cast<std::size_t>(dim);
  if (compand_rad_ > 0 && dim < kNumArmJoints)
    return expand(q.q99()[d], compand_rad_) - expand(q.q01()[d], compand_rad_);
  return q.q99()[d] - q.q01()[d];
}

void ChunkNormalizer::normalize(float* row, int step) const {
  if (compand_rad_ > 0)
    for (int j = 0; j < kNumArmJoints; ++j) row[j] = compand(row[j], compand_rad_);
  at(step).normalize(row);
}

void ChunkNormalizer::unnormalize(float* row, int step) const {
  const auto& q = at(step);
  q.unnormalize(row);
  if (compand_rad_ <= 0) return;
  for (int j = 0; j < kNumArmJoints; ++j) {
    const auto d = static_cast<std::size_t>(j);
    const float margin = static_cast<float>(kCompandMargin) * (q.q99()[d] - q.q01()[d]);
    row[j] = expand(std::clamp(row[j], q.q01()[d] - margin, q.q99()[d] + margin), compand_rad_);
  }
}

nlohmann::json ChunkNormalizer::to_json() const {
  if (how() == ActionNormalisation::kPooled) return pooled_.to_json();
  nlohmann::json j = {{"pooled", pooled_.to_json()}};
  if (compand_rad_ > 0) j["compand_rad"] = compand_rad_;
  if (per_step()) {
    j["per_step"] = nlohmann::json::array();
    for (const auto& q : per_step_) j["per_step"].push_back(q.to_json());
  }
  return j;
}

ChunkNormalizer ChunkNormalizer::from_json(const nlohmann::json& j) {
  ChunkNormalizer n;
  if (!j.contains("pooled")) {
    n.pooled_ = QuantileNormalizer::from_json(j);
    return n;
  }
  n.pooled_ = QuantileNormalizer::from_json(j.at("pooled"));
  n.compand_rad_ = j.value("compand_rad", 0.0);
  if (!std::isfinite(n.compand_rad_) || n.compand_rad_ < 0)
    throw std::invalid_argument("normaliser: compand_rad must be a finite value >= 0");
  if (j.contains("per_step")) {
    for (const auto& step : j.at("per_step")) n.per_step_.push_back(QuantileNormalizer::from_json(step));
    if (n.per_step_.empty()) throw std::invalid_argument("normaliser: per_step holds no step");
    if (n.compand_rad_ > 0)  // fit never makes both; how() could not say which it is
      throw std::invalid_argument("normaliser: both per_step and compand_rad; a normaliser is one or the other");
  }
  for (const auto& q : n.per_step_)
    if (q.dim() != n.pooled_.dim()) throw std::invalid_argument("normaliser: per-step and pooled dimensions differ");
  return n;
}

robot::Observation observation_from_episode(const data::Episode& ep, std::size_t t) {
  if (t >= ep.length())
    throw std::out_of_range("frame " + std::to_string(t) + " is past the episode's end (" +
                            std::to_string(ep.length()) + " frames)");
  robot::Observation obs;
  obs.time_s = t < ep.time_s.size() ? ep.time_s[t] : static_cast<double>(t) * kControlPeriodS;
  obs.q = ep.qpos[t];
  if (t < ep.suction_command.size())
    obs.suction_command = static_cast<SuctionCode>(ep.suction_command[t]);
  if (t < ep.contact_regime.size()) {
    obs.contact.regime = static_cast<ContactRegime>(ep.contact_regime[t]);
    obs.contact.age_s = 0.0;  // recorded synchronised to the frame
  }
  obs.instruction = ep.meta.instruction;
  if (t < ep.privileged_state.size()) obs.ground_truth = ep.privileged_state[t];
  const auto copy = [&](robot::Image& img, const std::vector<std::string>& keys, const char* role) {
    const auto& seq = find_camera(ep, keys, role);
    const std::size_t n = static_cast<std::size_t>(seq.width) * seq.height * 3;
    if (seq.frames.size() < (t + 1) * n)
      throw std::invalid_argument(std::string(role) + " camera has fewer frames than qpos");
    img.width = seq.width;
    img.height = seq.height;
    img.rgb.assign(seq.frames.begin() + static_cast<std::ptrdiff_t>(t * n),
                   seq.frames.begin() + static_cast<std::ptrdiff_t>((t + 1) * n));
  };
  copy(obs.third_person, head_camera_keys(), "head");
  copy(obs.wrist, wrist_camera_keys(), "wrist");
  if (ep.images.count(kFoveaCamera)) copy(obs.fovea, {kFoveaCamera}, "fovea");
  return obs;
}

std::vector<std::filesystem::path> episode_files(const std::filesystem::path& dir,
                                                 const std::string& task) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(dir))
    throw std::invalid_argument("data folder '" + dir.string() + "' does not exist");
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const auto ext = e.path().extension();
    if (e.is_regular_file() && (ext == ".h5" || ext == ".hdf5")) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<fs::path> kept;
  for (const auto& f : files) {
    const data::EpisodeMeta meta = data::read_episode_meta(f);
    // Raw disassemblies (collect writes them under raw/) train nothing: only
    // their eq. (8) reversal does.
    if (!data::is_training_episode(meta)) continue;
    if (task.empty() || meta.task == task) kept.push_back(f);
  }
  if (kept.empty())
    throw std::invalid_argument("no episode files (*.h5, *.hdf5)" +
                                (task.empty() ? std::string() : " of task " + task) + " in '" +
                                dir.string() + "'");
  return kept;
}

std::vector<data::Episode> load_episodes(const std::filesystem::path& dir, const std::string& task) {
  std::vector<data::Episode> episodes;
  for (const auto& f : episode_files(dir, task)) episodes.push_back(data::read_episode(f));
  return episodes;
}

}  // namespace clap::policy
