// The network of model.h and its checkpoint file.
#include "model.h"

#include <cmath>
#include <stdexcept>

#include "clap/common/files.h"
#include "clap/policy/native_policy.h"

namespace clap::policy::detail {

namespace nn = torch::nn;
using torch::Tensor;

Tensor gelu_tanh(const Tensor& x) { return torch::gelu(x.contiguous(), "tanh"); }

namespace {
// (B, S, D) -> (B, H, S, d_k)
Tensor split_heads(const Tensor& x, int heads) {
  const auto B = x.size(0), S = x.size(1), D = x.size(2);
  return x.view({B, S, heads, D / heads}).transpose(1, 2);
}
// (B, H, S, d_k) -> (B, S, D)
Tensor merge_heads(const Tensor& x) {
  const auto B = x.size(0), H = x.size(1), S = x.size(2), dk = x.size(3);
  return x.transpose(1, 2).contiguous().view({B, S, H * dk});
}
}  // namespace

AttentionImpl::AttentionImpl(int width, int heads_) : heads(heads_) {
  wq = register_module("wq", nn::Linear(width, width));
  wk = register_module("wk", nn::Linear(width, width));
  wv = register_module("wv", nn::Linear(width, width));
  wo = register_module("wo", nn::Linear(width, width));
}

AttentionImpl::KeyValue AttentionImpl::key_value(const Tensor& source) {
  return {split_heads(wk->forward(source), heads), split_heads(wv->forward(source), heads)};
}

Tensor AttentionImpl::forward(const Tensor& x, const KeyValue& kv, const Tensor& key_bias) {
  const auto q = split_heads(wq->forward(x), heads);
  auto scores = torch::matmul(q, kv.k.transpose(-2, -1)) / std::sqrt(static_cast<double>(q.size(-1)));
  if (key_bias.defined()) scores = scores + key_bias.to(scores.scalar_type());
  return wo->forward(merge_heads(torch::matmul(torch::softmax(scores, -1), kv.v)));
}

MlpImpl::MlpImpl(int width, int hidden) {
  fc1 = register_module("fc1", nn::Linear(width, hidden));
  fc2 = register_module("fc2", nn::Linear(hidden, width));
}
Tensor MlpImpl::forward(const Tensor& x) { return fc2->forward(gelu_tanh(fc1->forward(x))); }

BackboneLayerImpl::BackboneLayerImpl(int width, int heads, int hidden) {
  ln1 = register_module("ln1", nn::LayerNorm(nn::LayerNormOptions({width})));
  ln2 = register_module("ln2", nn::LayerNorm(nn::LayerNormOptions({width})));
  attn = register_module("attn", Attention(width, heads));
  mlp = register_module("mlp", Mlp(width, hidden));
}

Tensor BackboneLayerImpl::forward(const Tensor& x, const Tensor& key_bias) {
  const auto h = ln1->forward(x);
  auto y = x + attn->forward(h, attn->key_value(h), key_bias);
  return y + mlp->forward(ln2->forward(y));
}

ExpertLayerImpl::ExpertLayerImpl(int width, int heads, int hidden) {
  ln1 = register_module("ln1", nn::LayerNorm(nn::LayerNormOptions({width})));
  ln2 = register_module("ln2", nn::LayerNorm(nn::LayerNormOptions({width})));
  ln3 = register_module("ln3", nn::LayerNorm(nn::LayerNormOptions({width})));
  self_attn = register_module("self_attn", Attention(width, heads));
  cross_attn = register_module("cross_attn", Attention(width, heads));
  mlp = register_module("mlp", Mlp(width, hidden));
}

Tensor ExpertLayerImpl::forward(const Tensor& x, const AttentionImpl::KeyValue& prefix_kv,
                                const Tensor& key_bias) {
  const auto h = ln1->forward(x);
  auto y = x + self_attn->forward(h, self_attn->key_value(h));
  y = y + cross_attn->forward(ln2->forward(y), prefix_kv, key_bias);
  return y + mlp->forward(ln3->forward(y));
}

Tensor cell_keypoints(const Tensor& logits, int g) {
  const auto N = logits.size(0), K = logits.size(1), M = logits.size(2), c = M / g;
  const auto opts = logits.options();
  // Pixel-centre coordinates of the map, laid out like the cells below.
  const auto coord = (torch::arange(M, opts) + 0.5) * (2.0 / static_cast<double>(M)) - 1.0;
  const auto xs = coord.view({1, 1, 1, M}).expand({1, 1, M, M});
  const auto ys = coord.view({1, 1, M, 1}).expand({1, 1, M, M});
  auto cut = [&](const Tensor& t) {  // (n, k, M, M) -> (n, g*g, k, c*c)
    return t.reshape({t.size(0), t.size(1), g, c, g, c})
        .permute({0, 2, 4, 1, 3, 5})
        .reshape({t.size(0), g * g, t.size(1), c * c});
  };
  const auto l = cut(logits);
  const auto p = torch::softmax(l, -1);
  const auto ex = (p * cut(xs)).sum(-1), ey = (p * cut(ys)).sum(-1);
  const auto strength = torch::logsumexp(l, -1) - std::log(static_cast<double>(c * c));
  return torch::cat({ex, ey, strength}, -1).reshape({N, g * g, 3 * K});
}

ObjectPeaks object_peaks(const Tensor& logits, int blocks) {
  const auto B = logits.size(0), M = logits.size(2), P = static_cast<std::int64_t>(blocks) + 2;
  const auto maps = logits.narrow(1, 0, 3).to(torch::kFloat);
  const auto block = maps.select(1, 0);
  // A block peak is a position no lower than its 3 x 3 neighbourhood; the
  // strongest `blocks` of them, then the single strongest pad and cup tip.
  const auto local_max = torch::max_pool2d(block.unsqueeze(1), {3, 3}, {1, 1}, {1, 1}).squeeze(1);
  const auto peak_logit = torch::where(block >= local_max, block, torch::full_like(block, -1e9)).flatten(1);
  ObjectPeaks out;
  out.index = torch::cat({std::get<1>(peak_logit.topk(blocks, 1)), maps.select(1, 1).flatten(1).argmax(1, true),
                          maps.select(1, 2).flatten(1).argmax(1, true)},
                         1);
  std::vector<std::int64_t> kinds(static_cast<std::size_t>(blocks), 0);
  kinds.push_back(1);
  kinds.push_back(2);
  out.kind = torch::tensor(kinds, torch::kInt64);
  // Each peak's 3 x 3 neighbourhood in its own map; off the map reads -1e9
  // so that a peak on the border is not pulled outwards.
  const auto E = M + 2;
  const auto padded = torch::constant_pad_nd(maps, {1, 1, 1, 1}, -1e9).flatten(1);  // (B, 3 E E)
  const auto row = out.index.div(M, "floor"), col = out.index.remainder(M);
  const auto base = out.kind.view({1, P}) * (E * E) + (row + 1) * E + (col + 1);
  const std::vector<std::int64_t> around = {-E - 1, -E, -E + 1, -1, 0, 1, E - 1, E, E + 1};
  const auto offsets = torch::tensor(around, torch::kInt64);
  const auto window = padded.gather(1, (base.unsqueeze(2) + offsets.view({1, 1, 9})).view({B, P * 9})).view({B, P, 9});
  const auto w = torch::softmax(window, -1);
  const auto dx = torch::tensor({-1.f, 0.f, 1.f, -1.f, 0.f, 1.f, -1.f, 0.f, 1.f}).view({1, 1, 9});
  const auto dy = torch::tensor({-1.f, -1.f, -1.f, 0.f, 0.f, 0.f, 1.f, 1.f, 1.f}).view({1, 1, 9});
  const double to_image = 2.0 / static_cast<double>(M);
  const auto x = (col.to(torch::kFloat) + 0.5 + (w * dx).sum(-1)) * to_image - 1.0;
  const auto y = (row.to(torch::kFloat) + 0.5 + (w * dy).sum(-1)) * to_image - 1.0;
  out.xy = torch::stack({x, y}, -1);
  out.heat = torch::sigmoid(window.select(2, 4));
  return out;
}

Tensor object_turns(const ObjectPeaks& peaks, const Tensor& yaw_under) {
  const auto B = yaw_under.size(0), P = peaks.index.size(1), blocks = P - 2;
  // Unit harmonics, so that the product below is an angle, not a confidence.
  const auto unit = [](const Tensor& cs) { return cs / cs.norm(2, -1, true).clamp_min(1e-3); };
  const auto block = unit(yaw_under.narrow(1, 0, blocks).narrow(2, kBlockYawMap, 2));          // (B, n, 2)
  const auto pad = unit(yaw_under.select(1, blocks).narrow(1, kPadYawMap + 2, 2)).unsqueeze(1);  // (B, 1, 2)
  // e^{i 4 (pad - block)} = e^{i 4 pad} * conj(e^{i 4 block}).
  const auto c = pad.select(2, 0) * block.select(2, 0) + pad.select(2, 1) * block.select(2, 1);
  const auto s = pad.select(2, 1) * block.select(2, 0) - pad.select(2, 0) * block.select(2, 1);
  const auto turn = torch::stack({c, s, torch::atan2(s, c) / M_PI}, -1);  // atan2 / 4 / (pi / 4)
  // The cup tip's: the block peaks weighted by nearness to the tip's, a
  // block's width (about 0.2 in image units at 96 px) making the held block's
  // weight all but one.
  const auto xy = peaks.xy.detach();
  const auto tip = xy.select(1, P - 1).unsqueeze(1);
  const auto near = torch::softmax(-(xy.narrow(1, 0, blocks) - tip).pow(2).sum(-1) / 0.01, 1);
  const auto held = (near.unsqueeze(2) * turn).sum(1, true);
  return torch::cat({turn, torch::zeros({B, 1, kTurnValues}, turn.options()), held}, 1);
}

Tensor values_under_peaks(const ObjectPeaks& peaks, const Tensor& maps) {
  const auto B = maps.size(0), P = peaks.index.size(1);
  return maps.to(torch::kFloat).flatten(2).gather(2, peaks.index.unsqueeze(1).expand({B, maps.size(1), P}))
      .transpose(1, 2);
}

namespace {
// One row per peak from its position, heat and kind, the yaw values under
// it (B, P, kYawMaps) when defined, the turns from them when `turn` (with
// `turn_peaks` placing the blocks for the cup tip's), and the features under it.
Tensor object_rows(const ObjectPeaks& peaks, const Tensor& features, const Tensor& yaw_under, bool turn,
                   const ObjectPeaks& turn_peaks) {
  const auto B = features.size(0), P = peaks.index.size(1);
  const auto kind = torch::one_hot(peaks.kind, 3).to(torch::kFloat).unsqueeze(0).expand({B, P, 3});
  std::vector<Tensor> parts = {peaks.xy, peaks.heat.unsqueeze(2), kind};
  if (yaw_under.defined()) {
    // A block's peak keeps the block maps, the pad's the pad maps: the other
    // kind's values there were never taught and would only be noise.
    auto own = torch::zeros({P, kYawMaps});
    own.index_put_({peaks.kind == 0, torch::indexing::Slice(kBlockYawMap, kBlockYawMap + 2)}, 1.0);
    own.index_put_({peaks.kind == 1, torch::indexing::Slice(kPadYawMap, kPadYawMap + 4)}, 1.0);
    parts.push_back(yaw_under * own.to(yaw_under.device()).unsqueeze(0));
    // Detached: the yaw head is taught by its own targets, and atan2 has no
    // gradient where both harmonics vanish.
    if (turn) parts.push_back(object_turns(turn_peaks, yaw_under.detach()));
  }
  parts.push_back(values_under_peaks(peaks, features));
  return torch::cat(parts, 2);
}
}  // namespace

Tensor object_token_inputs(const ObjectPeaks& peaks, const Tensor& features, const Tensor& yaw, bool turn) {
  return object_rows(peaks, features, yaw.defined() ? values_under_peaks(peaks, yaw) : Tensor(), turn, peaks);
}

Tensor true_object_token_inputs(const TrueObjects& objects, const Tensor& features, bool yaw, bool turn) {
  const auto device = features.device();
  ObjectPeaks peaks = objects.peaks;
  peaks.index = peaks.index.to(device);
  peaks.xy = peaks.xy.to(device);
  peaks.heat = peaks.heat.to(device);
  // Absent blocks far off, so that the cup tip's turn is the held block's.
  ObjectPeaks turn_peaks = peaks;
  turn_peaks.xy = torch::where(objects.in_view.to(device).unsqueeze(2), peaks.xy, torch::full_like(peaks.xy, 10.0));
  return object_rows(peaks, features, yaw ? objects.yaw_under.to(device) : Tensor(), turn, turn_peaks);
}

ImageEncoderImpl::ImageEncoderImpl(const ModelConfig& c) {
  if (c.encoder == "convnet") {
    // Halve the resolution log2(patch) times; channels double from 16 up to D.
    stages = register_module("stages", nn::ModuleList());
    int in = 3 + 2;  // RGB and the pixel's (x, y) in [-1, 1] (CoordConv)
    for (int size = 1, i = 0; size < c.patch; size *= 2, ++i) {
      const bool last = size * 2 == c.patch;
      const int out = last ? c.width : std::min(c.width, 16 << i);
      stages->push_back(nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(2).padding(1)));
      if (i == 1 && c.keypoints > 0) {  // the quarter-resolution map (24 x 24 at 96 px)
        keypoint_maps = register_module(
            "keypoint_maps", nn::Conv2d(nn::Conv2dOptions(out, c.keypoints, 3).padding(1)));
        keypoint_proj = register_module("keypoint_proj", nn::Linear(3 * c.keypoints, c.width));
        if (c.object_tokens > 0) {
          object_tokens = c.object_tokens;
          object_turn = c.object_turn;
          true_objects = c.true_object_positions;
          const int yaw_values = (c.object_yaw ? kYawMaps : 0) + (c.object_turn ? kTurnValues : 0);
          object_proj = register_module("object_proj", nn::Linear(6 + yaw_values + out, c.width));
          if (c.object_yaw) {
            // Two layers: a harmonic of an edge's direction is not a linear
            // function of the features that see the edge.
            yaw_hidden = register_module("yaw_hidden", nn::Conv2d(nn::Conv2dOptions(out, kYawHidden, 3).padding(1)));
            yaw_maps = register_module("yaw_maps", nn::Conv2d(nn::Conv2dOptions(kYawHidden, kYawMaps, 1)));
          }
        }
      }
      in = out;
    }
  } else {
    // Two strided convolutions make a patch: 4 x 4 then (patch / 4) x (patch / 4).
    const int mid = std::max(16, c.width / 4);
    conv1 = register_module("conv1", nn::Conv2d(nn::Conv2dOptions(3, mid, 4).stride(4)));
    conv2 = register_module(
        "conv2", nn::Conv2d(nn::Conv2dOptions(mid, c.width, c.patch / 4).stride(c.patch / 4)));
  }
  cells = c.image_size / c.patch;
  cameras = c.cameras();
  position = register_parameter("position",
                                torch::randn({cameras, c.tokens_per_camera(), c.width}) * 0.02);
  if (cameras == 3 && object_proj)
    fovea_object_tag = register_parameter("fovea_object_tag", torch::randn({c.width}) * 0.02);
  ln = register_module("ln", nn::LayerNorm(nn::LayerNormOptions({c.width})));
}

Tensor ImageEncoderImpl::forward_stacked(const Tensor& images, Tensor* keypoint_logits, Tensor* yaw_out,
                                         const Tensor& true_labels) {
  return forward(images.select(1, 0), images.select(1, 1), cameras == 3 ? images.select(1, 2) : Tensor(),
                 keypoint_logits, yaw_out, true_labels);
}

Tensor ImageEncoderImpl::forward(const Tensor& head, const Tensor& wrist, const Tensor& fovea, Tensor* keypoint_logits,
                                 Tensor* yaw_out, const Tensor& true_labels) {
  const auto B = head.size(0);
  if (true_objects && (!true_labels.defined() || true_labels.size(0) != B))
    throw std::invalid_argument(
        "this encoder places its object tokens at the simulator's true objects (true_object_positions) "
        "and needs their labels, one row per image: a real arm has none");
  if (fovea.defined() != (cameras == 3))
    throw std::invalid_argument(cameras == 3 ? "this encoder reads a fovea and none was given"
                                             : "this encoder reads no fovea and one was given");
  std::vector<Tensor> images = {head, wrist};
  if (fovea.defined()) images.push_back(fovea);
  // The cameras whose maps pretraining teaches, and so whose peaks become
  // object tokens: the head camera's (row block 0) and the fovea's (2).
  std::vector<std::int64_t> object_cameras = {0};
  if (fovea.defined()) object_cameras.push_back(2);
  Tensor objects;  // (B, (object_tokens + 2) per object camera, D) when object_tokens > 0
  // Every camera through the shared convs in one batch; pixels to [-1, 1].
  auto x = torch::cat(images, 0).permute({0, 3, 1, 2}).to(torch::kFloat) / 127.5 - 1.0;
  if (stages) {
    // Coordinate planes let the convolutions say WHERE a block is, not only
    // that it is there: translation-equivariant filters cannot regress
    // absolute position on their own (Liu et al., CoordConv, 2018), and
    // placing a block to millimetres is a question of position.
    const auto n = x.size(0), h = x.size(2), w = x.size(3);
    const auto ys = torch::linspace(-1.0, 1.0, h).view({1, 1, h, 1}).expand({n, 1, h, w});
    const auto xs = torch::linspace(-1.0, 1.0, w).view({1, 1, 1, w}).expand({n, 1, h, w});
    x = torch::cat({x, xs, ys}, 1);
    Tensor keypoints;  // (C B, g*g, 3K)
    for (std::size_t i = 0; i < stages->size(); ++i) {
      x = stages[i]->as<nn::Conv2d>()->forward(x);
      if (i + 1 < stages->size()) x = gelu_tanh(x);
      if (i == 1 && keypoint_maps) {
        const auto logits = keypoint_maps->forward(x).to(torch::kFloat);
        keypoints = cell_keypoints(logits, cells);
        if (keypoint_logits) *keypoint_logits = logits;
        if (object_proj) {  // the trained cameras' rows only
          std::vector<Tensor> yaws, groups;
          for (const auto cam : object_cameras) {
            const auto cam_logits = logits.narrow(0, cam * B, B);
            const auto cam_features = x.narrow(0, cam * B, B);
            Tensor yaw;
            if (yaw_maps) yaw = yaw_maps->forward(gelu_tanh(yaw_hidden->forward(cam_features))).to(torch::kFloat);
            if (yaw.defined()) yaws.push_back(yaw);
            const auto rows =
                true_objects && cam == 0
                    ? true_object_token_inputs(true_objects_of(true_labels, object_tokens, cam_logits.size(2)),
                                               cam_features, yaw.defined(), object_turn)
                    : object_token_inputs(object_peaks(cam_logits, object_tokens), cam_features, yaw, object_turn);
            auto group = object_proj->forward(rows);
            if (cam == 2) group = group + fovea_object_tag;
            groups.push_back(group);
          }
          if (yaw_out && !yaws.empty()) *yaw_out = torch::cat(yaws, 0);
          objects = torch::cat(groups, 1);
        }
      }
    }
    x = x.flatten(2).transpose(1, 2);  // (C B, g*g, D)
    if (keypoints.defined()) x = x + keypoint_proj->forward(keypoints);
  } else {
    x = conv2->forward(gelu_tanh(conv1->forward(x)));
    x = x.flatten(2).transpose(1, 2);
  }
  const auto C = static_cast<std::int64_t>(images.size());
  const auto per_camera = x.reshape({C, B, x.size(1), x.size(2)}) + position.unsqueeze(1);
  std::vector<Tensor> rows;
  for (std::int64_t c = 0; c < C; ++c) rows.push_back(per_camera[c]);
  if (objects.defined()) rows.push_back(objects.to(per_camera.scalar_type()));
  return ln->forward(torch::cat(rows, 1));  // (B, L, D)
}

LabelHeadImpl::LabelHeadImpl(int width, int heads, int labels) {
  queries = register_parameter("queries", torch::randn({1, kSlots, width}) * 0.02);
  attn = register_module("attn", Attention(width, heads));
  out = register_module("out", nn::Linear(kSlots * width, labels));
}

Tensor LabelHeadImpl::forward(const Tensor& visual) {
  const auto q = queries.expand({visual.size(0), kSlots, visual.size(2)});
  return out->forward(attn->forward(q, attn->key_value(visual)).flatten(1));
}

PressureQueryFusionImpl::PressureQueryFusionImpl(int width, int heads_) : heads(heads_) {
  proj = register_module("proj", nn::Linear(1, width));
  wq = register_module("wq", nn::Linear(width, width));
  wk = register_module("wk", nn::Linear(width, width));
  wv = register_module("wv", nn::Linear(width, width));
  wo = register_module("wo", nn::Linear(width, width));
  alpha = register_parameter("alpha", torch::zeros({1}));  // alpha_0 = 0 (eq. 6)
}

PressureQueryFusionImpl::Output PressureQueryFusionImpl::forward(const Tensor& u, const Tensor& visual,
                                                                 const Tensor& visual_keep) {
  const auto p = proj->forward(u.to(visual.scalar_type()).unsqueeze(1));  // eq. (3): (B, 1, D)
  const auto q = split_heads(wq->forward(p), heads);                     // (B, H, 1, d_k)
  const auto k = split_heads(wk->forward(visual), heads);                // (B, H, L, d_k)
  const auto v = split_heads(wv->forward(visual), heads);
  const double scale = 1.0 / std::sqrt(static_cast<double>(q.size(-1)));
  // eq. (4): one distribution over the L patches per head; softmax in fp32.
  auto logits = (torch::matmul(q, k.transpose(-2, -1)) * scale).to(torch::kFloat);  // (B, H, 1, L)
  if (visual_keep.defined())
    logits = logits.masked_fill(visual_keep.logical_not().view({visual.size(0), 1, 1, visual.size(1)}), -1e9);
  const auto a = torch::softmax(logits, -1);
  const auto g = wo->forward(merge_heads(torch::matmul(a.to(v.scalar_type()), v)));  // eq. (5): (B, 1, D)
  return {visual + alpha * g, a.squeeze(2)};  // eq. (6): broadcast over the L rows
}

PolicyModelImpl::PolicyModelImpl(const ModelConfig& c, FusionMode mode, int vocab_size)
    : config(c), fusion_mode(mode) {
  validate(c);
  const int D = c.width, hidden = c.width * c.mlp_ratio;
  encoder = register_module("encoder", ImageEncoder(c));
  if (mode == FusionMode::kPressureQuery || mode == FusionMode::kZeroed)
    fusion = register_module("fusion", PressureQueryFusion(D, c.heads));
  if (mode == FusionMode::kZeroed) {
    // "branch zeroed": same parameters, never trained, contributes nothing.
    for (auto& p : fusion->parameters()) p.set_requires_grad(false);
  }
  if (mode == FusionMode::kConcatToken) u_token = register_module("u_token", nn::Linear(1, D));
  text_embed = register_module("text_embed", nn::Embedding(vocab_size, D));
  text_position = register_parameter("text_position", torch::randn({c.max_text_tokens, D}) * 0.02);
  state_proj = register_module("state_proj", nn::Linear(c.state_width(), D));
  backbone = register_module("backbone", nn::ModuleList());
  for (int i = 0; i < c.backbone_layers; ++i) backbone->push_back(BackboneLayer(D, c.heads, hidden));
  backbone_ln = register_module("backbone_ln", nn::LayerNorm(nn::LayerNormOptions({D})));
  const int group_values = kActionDim * c.action_group;
  action_in = register_module("action_in", nn::Linear(group_values, D));
  time_mlp1 = register_module("time_mlp1", nn::Linear(2 * D, D));
  time_mlp2 = register_module("time_mlp2", nn::Linear(D, D));
  action_position = register_parameter("action_position", torch::randn({c.action_tokens(), D}) * 0.02);
  expert = register_module("expert", nn::ModuleList());
  for (int i = 0; i < c.expert_layers; ++i) expert->push_back(ExpertLayer(D, c.heads, hidden));
  expert_ln = register_module("expert_ln", nn::LayerNorm(nn::LayerNormOptions({D})));
  action_out = register_module("action_out", nn::Linear(D, group_values));
}

PrefixCache PolicyModelImpl::encode_prefix(const PolicyInputs& in, bool bypass_fusion) {
  PrefixCache cache;
  auto visual = in.visual;
  if (!bypass_fusion && (fusion_mode == FusionMode::kPressureQuery)) {
    auto out = fusion->forward(in.u, visual, in.visual_keep);
    visual = out.fused;
    cache.attention = out.attention;
  }
  const auto B = visual.size(0);
  std::vector<Tensor> parts = {visual, text_embed->forward(in.text) + text_position,
                               state_proj->forward(in.state).unsqueeze(1)};
  if (fusion_mode == FusionMode::kConcatToken)
    parts.push_back(u_token->forward(in.u.to(in.state.scalar_type())).unsqueeze(1));
  auto x = torch::cat(parts, 1);
  // Padding text tokens are not attended to, nor hidden visual tokens;
  // state and u tokens always are.
  auto valid = torch::ones({B, x.size(1)}, torch::kBool);
  valid.narrow(1, visual.size(1), in.text_mask.size(1)).copy_(in.text_mask);
  if (in.visual_keep.defined()) valid.narrow(1, 0, visual.size(1)).copy_(in.visual_keep);
  cache.key_bias = torch::zeros({B, 1, 1, x.size(1)}).masked_fill(
      valid.logical_not().view({B, 1, 1, x.size(1)}), -1e9);
  for (const auto& layer : *backbone) x = layer->as<BackboneLayer>()->forward(x, cache.key_bias);
  x = backbone_ln->forward(x);
  for (const auto& layer : *expert)
    cache.kv.push_back(layer->as<ExpertLayer>()->cross_attn->key_value(x));
  return cache;
}

Tensor PolicyModelImpl::velocity(const PrefixCache& prefix, const Tensor& x_tau, const Tensor& tau) {
  const int D = config.width;
  const auto B = x_tau.size(0), K = x_tau.size(1);
  // (B, K, 7) -> (B, K / G, 7 G): G consecutive actions per expert token.
  const auto grouped = x_tau.reshape({B, config.action_tokens(), kActionDim * config.action_group});
  // Sinusoidal embedding of tau (pi0), then an MLP over [action, time] per token.
  const auto freqs = torch::exp(torch::arange(D / 2, torch::kFloat) *
                                (-std::log(10000.0) / static_cast<double>(D / 2)));
  const auto angles = tau.to(torch::kFloat).unsqueeze(1) * 1000.0 * freqs.unsqueeze(0);  // (B, D/2)
  const auto temb = torch::cat({torch::sin(angles), torch::cos(angles)}, 1)
                        .unsqueeze(1)
                        .expand({B, grouped.size(1), D});
  auto h = torch::cat({action_in->forward(grouped), temb.to(x_tau.scalar_type())}, 2);
  h = time_mlp2->forward(torch::silu(time_mlp1->forward(h))) + action_position;
  for (std::size_t i = 0; i < expert->size(); ++i)
    h = expert[i]->as<ExpertLayer>()->forward(h, prefix.kv[i], prefix.key_bias);
  return action_out->forward(expert_ln->forward(h)).reshape({B, K, kActionDim});
}

Tensor PolicyModelImpl::flow_loss(const PrefixCache& prefix, const Tensor& actions,
                                  const Tensor& mask, torch::Generator& gen) {
  const auto B = actions.size(0);
  const auto noise = torch::randn(actions.sizes(), gen, actions.options());
  // tau ~ Beta(1.5, 1) * 0.999 + 0.001 (pi0): the inverse CDF of Beta(1.5, 1) is U^(1/1.5).
  const auto tau = torch::pow(torch::rand({B}, gen), 1.0 / 1.5) * 0.999 + 0.001;
  const auto t3 = tau.view({B, 1, 1});
  const auto x_tau = t3 * noise + (1.0 - t3) * actions;
  const auto target = noise - actions;
  const auto err = (velocity(prefix, x_tau, tau).to(torch::kFloat) - target).pow(2).mean(-1);
  return (err * mask).sum() / mask.sum().clamp_min(1.0);
}

Tensor PolicyModelImpl::sample(const PrefixCache& prefix, const Tensor& noise) {
  auto x = noise;
  const double dt = -1.0 / config.euler_steps;
  for (int i = 0; i < config.euler_steps; ++i) {
    const double t = 1.0 + i * dt;
    const auto tau = torch::full({x.size(0)}, t);
    x = x + dt * velocity(prefix, x, tau).to(torch::kFloat);
  }
  return x;
}

std::int64_t count_parameters(torch::nn::Module& module, bool trainable_only) {
  std::int64_t n = 0;
  for (const auto& p : module.parameters())
    if (!trainable_only || p.requires_grad()) n += p.numel();
  return n;
}

bool all_finite(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (const auto& p : module.parameters())
    if (!torch::isfinite(p).all().item<bool>()) return false;
  return true;
}

Tensor pixels_tensor(const std::uint8_t* data, int batch, int size) {
  return torch::from_blob(const_cast<std::uint8_t*>(data), {batch, size, size, 3}, torch::kUInt8)
      .clone();
}

// --- Checkpoints -----------------------------------------------------------

void save_checkpoint(const std::filesystem::path& path, const nlohmann::json& meta,
                     PolicyModel& model, torch::optim::Optimizer* optimizer, PolicyModel* ema) {
  if (!all_finite(*model))
    throw TrainingDiverged("refusing to write checkpoint '" + path.string() +
                           "': the weights hold NaN or inf");
  torch::serialize::OutputArchive archive;
  archive.write("meta", c10::IValue(meta.dump()));
  torch::serialize::OutputArchive model_archive;
  model->save(model_archive);
  archive.write("model", model_archive);
  if (optimizer) {
    torch::serialize::OutputArchive opt_archive;
    optimizer->save(opt_archive);
    archive.write("optimizer", opt_archive);
  }
  if (ema && !ema->is_empty()) {
    torch::serialize::OutputArchive ema_archive;
    (*ema)->save(ema_archive);
    archive.write("ema", ema_archive);
  }
  std::filesystem::create_directories(path.parent_path().empty() ? "." : path.parent_path());
  write_atomically(path, [&](const std::filesystem::path& tmp) { archive.save_to(tmp.string()); });
}

namespace {
torch::serialize::InputArchive open_archive(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path))
    throw CheckpointError("checkpoint '" + path.string() + "' does not exist");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path.string());
  } catch (const c10::Error& e) {
    throw CheckpointError("checkpoint '" + path.string() + "' is not a readable torch archive");
  }
  return archive;
}

nlohmann::json meta_of(torch::serialize::InputArchive& archive, const std::filesystem::path& path) {
  c10::IValue value;
  if (!archive.try_read("meta", value) || !value.isString())
    throw CheckpointError("checkpoint '" + path.string() + "' has no metadata (not a CLAP policy)");
  auto meta = nlohmann::json::parse(value.toStringRef(), nullptr, false);
  if (meta.is_discarded() || meta.value("format", "") != kCheckpointFormat)
    throw CheckpointError("checkpoint '" + path.string() + "' has format '" +
                          (meta.is_discarded() ? "?" : meta.value("format", "?")) +
                          "', expected '" + kCheckpointFormat + "'");
  return meta;
}
}  // namespace

nlohmann::json read_checkpoint_meta(const std::filesystem::path& path) {
  auto archive = open_archive(path);
  return meta_of(archive, path);
}

PolicyModel build_model(const nlohmann::json& meta) {
  const auto config = meta.at("model").get<ModelConfig>();
  const auto& variant = variant_by_name(meta.at("variant").get<std::string>());
  const int vocab = static_cast<int>(meta.at("tokenizer").at("words").size()) + 2;
  return PolicyModel(config, variant.fusion, vocab);
}

void load_checkpoint_into(const std::filesystem::path& path, PolicyModel& model,
                          torch::optim::Optimizer* optimizer, PolicyModel* ema) {
  auto archive = open_archive(path);
  (void)meta_of(archive, path);
  try {
    torch::serialize::InputArchive sub;
    archive.read("model", sub);
    model->load(sub);
    if (optimizer) {
      torch::serialize::InputArchive opt;
      archive.read("optimizer", opt);
      optimizer->load(opt);
    }
    if (ema && !ema->is_empty()) {
      torch::serialize::InputArchive e;
      if (archive.try_read("ema", e)) (*ema)->load(e);
    }
  } catch (const c10::Error& e) {
    throw CheckpointError("checkpoint '" + path.string() +
                          "' does not match the model its metadata describes");
  }
  if (!all_finite(*model) || (ema && !ema->is_empty() && !all_finite(**ema)))
    throw CheckpointError("checkpoint '" + path.string() +
                          "' holds NaN or inf weights: refusing to load it");
}

LoadedCheckpoint load_checkpoint(const std::filesystem::path& path) {
  LoadedCheckpoint out;
  out.meta = read_checkpoint_meta(path);
  out.model = build_model(out.meta);
  if (out.meta.value("ema", false)) out.ema = build_model(out.meta);
  load_checkpoint_into(path, out.model, nullptr, out.ema.is_empty() ? nullptr : &out.ema);
  return out;
}

}  // namespace clap::policy::detail
