// The native policy: fusion maths (eqs. 3-6), eq. (7), transforms, training,
// checkpoints, resume and divergence. Tiny models on synthetic episodes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <numbers>
#include <random>

#include "clap/common/cpu.h"
#include "clap/common/files.h"
#include "clap/data/episode_io.h"
#include "clap/policy/chunk_tracking.h"
#include "clap/policy/turn_reading.h"
#include "clap/policy/config.h"
#include "clap/policy/native_policy.h"
#include "clap/policy/suction_timing.h"
#include "clap/policy/transforms.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/camera_geometry.h"
#include "clap/sim/fovea.h"
#include "clap/sim/scene_spec.h"
#include "model.h"
#include "clap/policy/synthetic.h"

namespace clap::policy {
namespace {

namespace fs = std::filesystem;

robot::Observation observation_at(const data::Episode& ep, std::size_t t) {
  auto obs = observation_from_episode(ep, t);
  obs.contact.age_s = 0.01;
  return obs;
}

fs::path temp_dir(const std::string& name) {
  auto p = fs::temp_directory_path() / ("clap_policy_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

TrainOptions smoke_options(const fs::path& out) {
  TrainOptions o;
  o.config = train_preset("smoke");
  o.config.threads = 1;
  o.out_dir = out;
  o.show_progress = false;
  return o;
}

detail::PolicyInputs random_inputs(const ModelConfig& c, int B, torch::Tensor u) {
  detail::PolicyInputs in;
  in.visual = torch::randn({B, c.visual_tokens(), c.width});
  in.text = torch::randint(0, 5, {B, c.max_text_tokens}, torch::kInt64);
  in.text_mask = torch::ones({B, c.max_text_tokens}, torch::kBool);
  in.text_mask.narrow(1, 3, c.max_text_tokens - 3).fill_(false);
  in.state = torch::randn({B, c.state_width()});
  in.u = u;
  return in;
}

// --- eqs. (3)-(6) -----------------------------------------------------------

TEST(PressureQueryFusion, AlphaZeroEqualsModelWithoutBranch) {
  torch::manual_seed(1);
  const auto c = model_preset("tiny");
  detail::PolicyModel model(c, FusionMode::kPressureQuery, 5);
  const auto in = random_inputs(c, 3, torch::tensor({{0.f}, {1.f}, {1.f}}));
  const auto x = torch::randn({3, c.chunk, kActionDim});
  const auto tau = torch::full({3}, 0.7);
  torch::NoGradGuard ng;
  const auto fused = model->velocity(model->encode_prefix(in), x, tau);
  const auto plain = model->velocity(model->encode_prefix(in, /*bypass_fusion=*/true), x, tau);
  EXPECT_LT((fused - plain).abs().max().item<double>(), 1e-6);
  // With the gate open the branch changes the computation (the test can fail).
  model->fusion->alpha.fill_(0.5);
  const auto opened = model->velocity(model->encode_prefix(in), x, tau);
  EXPECT_GT((opened - plain).abs().max().item<double>(), 1e-4);
}

TEST(PressureQueryFusion, AttentionIsOneDistributionOverPatchesPerHead) {
  torch::manual_seed(2);
  const int D = 32, H = 8, L = 20, B = 2;
  detail::PressureQueryFusion fusion(D, H);
  const auto V = torch::randn({B, L, D});
  const auto out = fusion->forward(torch::tensor({{0.f}, {1.f}}), V);
  ASSERT_EQ(out.attention.sizes(), (std::vector<std::int64_t>{B, H, L}));
  EXPECT_LT((out.attention.sum(-1) - 1).abs().max().item<double>(), 1e-5);
  EXPECT_GE(out.attention.min().item<double>(), 0.0);
  // u_t chooses what is summarised: the two readings give different maps.
  EXPECT_GT((out.attention[0] - out.attention[1]).abs().max().item<double>(), 1e-4);
  // alpha_0 = 0: output equals V exactly at init; g is added to every row.
  EXPECT_TRUE(torch::equal(out.fused, V));
  fusion->alpha.data().fill_(1.0);
  const auto open = fusion->forward(torch::tensor({{0.f}, {1.f}}), V);
  const auto delta = open.fused - V;  // (B, L, D): the same vector on each row
  EXPECT_LT((delta - delta.narrow(1, 0, 1)).abs().max().item<double>(), 1e-5);
  EXPECT_GT(delta.abs().max().item<double>(), 1e-4);
}

TEST(PressureQueryFusion, AlphaReceivesAGradientAtZero) {
  torch::manual_seed(3);
  const auto c = model_preset("tiny");
  detail::PolicyModel model(c, FusionMode::kPressureQuery, 5);
  const auto in = random_inputs(c, 4, torch::tensor({{0.f}, {1.f}, {0.f}, {1.f}}));
  auto gen = at::make_generator<at::CPUGeneratorImpl>(7);
  const auto loss = model->flow_loss(model->encode_prefix(in), torch::randn({4, c.chunk, kActionDim}),
                                     torch::ones({4, c.chunk}), gen);
  loss.backward();
  ASSERT_TRUE(model->fusion->alpha.grad().defined());
  EXPECT_GT(model->fusion->alpha.grad().abs().item<double>(), 1e-8);
}

TEST(PressureQueryFusion, ZeroedBranchHasSameParametersButNoEffect) {
  const auto c = model_preset("tiny");
  detail::PolicyModel full(c, FusionMode::kPressureQuery, 5), zeroed(c, FusionMode::kZeroed, 5),
      none(c, FusionMode::kNone, 5);
  EXPECT_EQ(detail::count_parameters(*full), detail::count_parameters(*zeroed));
  EXPECT_LT(detail::count_parameters(*none), detail::count_parameters(*full));
  EXPECT_LT(detail::count_parameters(*zeroed, true), detail::count_parameters(*zeroed));
}

// --- eq. (7) and the variant table ------------------------------------------

// --- model shapes -------------------------------------------------------------

TEST(PolicyModel, GroupedActionTokensKeepTheChunkAndTheConvEncoderItsGrid) {
  torch::manual_seed(3);
  auto c = model_preset("small");
  ASSERT_EQ(c.encoder, "convnet");
  ASSERT_EQ(c.action_tokens(), c.chunk / c.action_group);
  detail::PolicyModel model(c, FusionMode::kPressureQuery, 5);
  torch::NoGradGuard ng;
  const auto px = torch::randint(0, 255, {2, c.image_size, c.image_size, 3}).to(torch::kUInt8);
  const auto visual = model->encoder->forward(px, px);
  EXPECT_EQ(visual.sizes(), (std::vector<std::int64_t>{2, c.visual_tokens(), c.width}));
  auto in = random_inputs(c, 2, torch::tensor({{0.f}, {1.f}}));
  in.visual = visual;
  const auto x = torch::randn({2, c.chunk, kActionDim});
  const auto v = model->velocity(model->encode_prefix(in), x, torch::full({2}, 0.5));
  EXPECT_EQ(v.sizes(), x.sizes());
  // Step k of the chunk depends on its own group's noise, and (through
  // attention) on the others': changing one action changes the output.
  auto x2 = x.clone();
  x2[0][7][2] += 1.0;
  const auto v2 = model->velocity(model->encode_prefix(in), x2, torch::full({2}, 0.5));
  EXPECT_GT((v2[0] - v[0]).abs().max().item<double>(), 1e-5);
  EXPECT_LT((v2[1] - v[1]).abs().max().item<double>(), 1e-6);  // rows independent
  // Checkpoints from before grouping read back as one token per action.
  nlohmann::json j = c;
  j.erase("action_group");
  j.erase("encoder");
  const auto old = j.get<ModelConfig>();
  EXPECT_EQ(old.action_group, 1);
  EXPECT_EQ(old.encoder, "patchify");
  j.erase("keypoints");
  EXPECT_EQ(j.get<ModelConfig>().keypoints, 0);  // nor keypoints before those
  c.action_group = 7;
  EXPECT_THROW(validate(c), std::invalid_argument);  // 7 does not divide 50
}

TEST(Keypoints, CellSoftArgmaxFindsAPeakInsideItsCell) {
  // An 8 x 8 map in 2 x 2 cells of 4 x 4; map 0 peaks at row 1, column 6
  // (cell 1, top right), map 1 is flat.
  auto logits = torch::zeros({1, 2, 8, 8});
  logits[0][0][1][6] = 30.0;
  const auto k = detail::cell_keypoints(logits, 2);  // (1, 4, 6): x0 x1 y0 y1 s0 s1
  ASSERT_EQ(k.sizes(), (std::vector<std::int64_t>{1, 4, 6}));
  const auto centre = [](int i) { return (i + 0.5) * 2.0 / 8.0 - 1.0; };
  EXPECT_NEAR(k[0][1][0].item<double>(), centre(6), 1e-5);
  EXPECT_NEAR(k[0][1][2].item<double>(), centre(1), 1e-5);
  EXPECT_NEAR(k[0][1][4].item<double>(), 30.0 - std::log(16.0), 1e-4);
  // The flat map sits at each cell's centre and reads strength 0.
  EXPECT_NEAR(k[0][0][1].item<double>(), -0.5, 1e-6);
  EXPECT_NEAR(k[0][0][3].item<double>(), -0.5, 1e-6);
  EXPECT_NEAR(k[0][3][1].item<double>(), 0.5, 1e-6);
  EXPECT_NEAR(k[0][2][5].item<double>(), 0.0, 1e-6);
  // A peak elsewhere does not move another cell's keypoint.
  EXPECT_NEAR(k[0][0][0].item<double>(), -0.5, 1e-6);
}

TEST(ObjectTokens, TwoBlocksInOneCellAreTwoPeaksWhereTheCellAveragesThem) {
  // A 24 x 24 map, one 8 x 8 cell per token at g = 3. Two blocks in the same
  // cell, four map pixels apart, the second a little off its pixel centre.
  const int M = 24;
  auto logits = torch::full({1, 3, M, M}, -6.0);
  logits[0][0][2][1] = 6.0;
  logits[0][0][2][5] = 6.0;
  logits[0][0][2][6] = 4.0;   // pulls the second peak towards column 6
  logits[0][1][20][12] = 5.0;  // pad
  logits[0][2][10][20] = 5.0;  // cup tip
  const auto px = [&](double i) { return (i + 0.5) * 2.0 / M - 1.0; };
  const auto peaks = detail::object_peaks(logits, 2);
  ASSERT_EQ(peaks.xy.sizes(), (std::vector<std::int64_t>{1, 4, 2}));
  EXPECT_EQ(peaks.kind[2].item<std::int64_t>(), 1);
  EXPECT_EQ(peaks.kind[3].item<std::int64_t>(), 2);
  std::vector<double> xs = {peaks.xy[0][0][0].item<double>(), peaks.xy[0][1][0].item<double>()};
  std::sort(xs.begin(), xs.end());
  EXPECT_NEAR(xs[0], px(1), 1e-4);                       // alone in its 3 x 3: exactly its pixel
  EXPECT_GT(xs[1], px(5) + 0.05 * 2.0 / M);              // sub-pixel, towards the weaker neighbour
  EXPECT_LT(xs[1], px(5.5));
  EXPECT_NEAR(peaks.xy[0][0][1].item<double>(), px(2), 1e-4);
  EXPECT_NEAR(peaks.xy[0][2][0].item<double>(), px(12), 1e-4);
  EXPECT_NEAR(peaks.xy[0][2][1].item<double>(), px(20), 1e-4);
  EXPECT_NEAR(peaks.xy[0][3][0].item<double>(), px(20), 1e-4);
  EXPECT_NEAR(peaks.heat[0][0].item<double>(), 1.0 / (1.0 + std::exp(-6.0)), 1e-5);
  // The cell's soft-argmax sees one point between the two blocks.
  const auto cell = detail::cell_keypoints(logits, 3);  // (1, 9, 9): x of maps 0..2, y, strength
  EXPECT_GT(cell[0][0][0].item<double>(), px(2));
  EXPECT_LT(cell[0][0][0].item<double>(), px(4.5));
  // The errors measured against the labels: both blocks found to the pixel
  // (in 96 px images: 4 image pixels per map pixel), an absent block ignored.
  auto points = torch::full({1, detail::kHeatPoints, 2}, NAN);
  points[0][2][0] = px(1), points[0][2][1] = px(2);
  points[0][3][0] = px(5), points[0][3][1] = px(2);
  const auto e = detail::object_block_errors(logits, points, 2, 96);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_LT(std::max(e[0], e[1]), 2.0);
  // The pad's and the cup tip's peaks against their own points: the pad on its
  // pixel, the tip labelled two map pixels (8 image pixels) to the right of
  // its peak, and no value while a point is out of view.
  EXPECT_TRUE(detail::object_landmark_errors(logits, points, 2, 1, 96).empty());
  points[0][1][0] = px(12), points[0][1][1] = px(20);
  points[0][0][0] = px(22), points[0][0][1] = px(10);
  const auto pad = detail::object_landmark_errors(logits, points, 2, 1, 96);
  const auto tip = detail::object_landmark_errors(logits, points, 2, 2, 96);
  ASSERT_EQ(pad.size(), 1u);
  ASSERT_EQ(tip.size(), 1u);
  EXPECT_LT(pad[0], 0.01);
  EXPECT_NEAR(tip[0], 8.0, 0.01);
  EXPECT_THROW(detail::object_landmark_errors(logits, points, 2, 0, 96), std::invalid_argument);
  // One token row per peak: x, y, heat, kind one-hot, then the features under it.
  auto features = torch::zeros({1, 5, M, M});
  features[0][3][20][12] = 7.0;
  const auto rows = detail::object_token_inputs(peaks, features);
  ASSERT_EQ(rows.sizes(), (std::vector<std::int64_t>{1, 4, 11}));
  EXPECT_EQ(rows[0][2][4].item<float>(), 1.0f);  // the pad's kind
  EXPECT_EQ(rows[0][2][6 + 3].item<float>(), 7.0f);
  EXPECT_EQ(rows[0][3][6 + 3].item<float>(), 0.0f);
}

TEST(ObjectYaw, IsTaughtAroundEachLabelledPointAndReadAtItsPeak) {
  // Labels as privileged_labels writes them: the pad turned 0.3 rad, one
  // block turned 0.2 rad (four-fold: 0.8 rad on its harmonic), the rest absent.
  std::vector<float> row = {0.1f, 0.0f, 0.2f, 0.5f, 0.1f, 0.3f, 0.4f, -0.1f, 0.04f, 0.2f};
  const auto labels_row = privileged_labels(row);
  const auto labels = torch::from_blob(const_cast<float*>(labels_row.data()),
                                       {1, static_cast<std::int64_t>(kPrivilegedLabelDim)}, torch::kFloat).clone();
  const auto targets = detail::yaw_targets(labels);
  ASSERT_EQ(targets.sizes(), (std::vector<std::int64_t>{1, detail::kHeatPoints, detail::kYawMaps}));
  EXPECT_NEAR(targets[0][2][detail::kBlockYawMap].item<double>(), std::cos(0.8), 1e-6);
  EXPECT_NEAR(targets[0][2][detail::kBlockYawMap + 1].item<double>(), std::sin(0.8), 1e-6);
  EXPECT_NEAR(targets[0][1][detail::kPadYawMap].item<double>(), std::cos(0.6), 1e-6);
  EXPECT_NEAR(targets[0][1][detail::kPadYawMap + 3].item<double>(), std::sin(1.2), 1e-6);
  EXPECT_TRUE(std::isnan(targets[0][2][detail::kPadYawMap].item<float>()));  // a block's row has no pad yaw
  EXPECT_TRUE(std::isnan(targets[0][3][0].item<float>()));                   // an absent block: nothing
  EXPECT_TRUE(std::isnan(targets[0][0][0].item<float>()));                   // the cup tip: nothing

  // A 24 x 24 map: the block at pixel (row 6, col 4), the pad at (18, 12).
  const int M = 24;
  const auto px = [&](double i) { return (i + 0.5) * 2.0 / M - 1.0; };
  auto points = torch::full({1, detail::kHeatPoints, 2}, NAN);
  points[0][2][0] = px(4), points[0][2][1] = px(6);
  points[0][1][0] = px(12), points[0][1][1] = px(18);
  auto logits = torch::full({1, 3, M, M}, -6.0);
  logits[0][0][6][4] = 6.0;
  logits[0][1][18][12] = 6.0;
  logits[0][2][2][2] = 6.0;
  // Yaw maps that hold the right values on the 3 x 3 around each object.
  auto yaw = torch::zeros({1, detail::kYawMaps, M, M});
  for (int c = 0; c < 2; ++c)
    yaw[0][detail::kBlockYawMap + c].narrow(0, 5, 3).narrow(1, 3, 3).fill_(targets[0][2][detail::kBlockYawMap + c]);
  for (int c = 0; c < 4; ++c)
    yaw[0][detail::kPadYawMap + c].narrow(0, 17, 3).narrow(1, 11, 3).fill_(targets[0][1][detail::kPadYawMap + c]);
  EXPECT_LT(detail::object_yaw_loss(yaw, points, targets).item<double>(), 1e-10);
  const auto right = detail::object_yaw_errors(logits, yaw, points, targets, 2);
  ASSERT_EQ(right.block_deg.size(), 1u);
  ASSERT_EQ(right.pad_deg.size(), 1u);
  EXPECT_LT(right.block_deg[0], 1e-3);
  EXPECT_LT(right.pad_deg[0], 1e-3);
  // The block's maps say 0.2 + 0.1 rad: 0.1 rad off, read at its peak; the
  // values far from any object are not taught and do not count.
  auto turned = yaw.clone();
  turned[0][detail::kBlockYawMap][6][4] = std::cos(1.2);
  turned[0][detail::kBlockYawMap + 1][6][4] = std::sin(1.2);
  turned[0][0][0][20] = 5.0;
  EXPECT_GT(detail::object_yaw_loss(turned, points, targets).item<double>(), 1e-3);
  EXPECT_NEAR(detail::object_yaw_errors(logits, turned, points, targets, 2).block_deg[0], 0.1 * 180 / M_PI, 1e-3);
  auto far = yaw.clone();
  far[0][0][0][20] = 5.0;
  EXPECT_LT(detail::object_yaw_loss(far, points, targets).item<double>(), 1e-10);

  // The tokens: a block's row carries the block maps, the pad's the pad
  // maps, the cup tip's none, between the kind and the features.
  const auto peaks = detail::object_peaks(logits, 2);
  const auto rows = detail::object_token_inputs(peaks, torch::zeros({1, 5, M, M}), yaw);
  ASSERT_EQ(rows.sizes(), (std::vector<std::int64_t>{1, 4, 6 + detail::kYawMaps + 5}));
  const int block = peaks.index[0][0].item<std::int64_t>() == 6 * M + 4 ? 0 : 1;
  EXPECT_NEAR(rows[0][block][6 + detail::kBlockYawMap].item<double>(), std::cos(0.8), 1e-6);
  EXPECT_EQ(rows[0][block][6 + detail::kPadYawMap].item<float>(), 0.0f);
  EXPECT_NEAR(rows[0][2][6 + detail::kPadYawMap + 1].item<double>(), std::sin(0.6), 1e-6);
  EXPECT_EQ(rows[0][2][6 + detail::kBlockYawMap].item<float>(), 0.0f);
  EXPECT_EQ(rows[0][3].narrow(0, 6, detail::kYawMaps).abs().sum().item<float>(), 0.0f);
}

TEST(ObjectTurn, IsThePadsYawLessEachBlocksAndTheCupTipCarriesTheHeldOnes) {
  // A 24 x 24 map: block a at (row 6, col 4) turned 0.2 rad, block b at
  // (6, 16) turned -1.0 rad, the pad at (18, 12) turned 0.3 rad, the cup tip
  // one pixel below block a (holding it).
  const int M = 24;
  auto logits = torch::full({1, 3, M, M}, -6.0);
  logits[0][0][6][4] = 6.0;
  logits[0][0][6][16] = 5.0;
  logits[0][1][18][12] = 6.0;
  logits[0][2][7][4] = 6.0;
  auto yaw = torch::zeros({1, detail::kYawMaps, M, M});
  const auto fill = [&](int map, int row, int col, double value) {
    yaw[0][map].narrow(0, row - 1, 3).narrow(1, col - 1, 3).fill_(value);
  };
  // Harmonics at half strength: the turn reads their angle, not their length.
  fill(detail::kBlockYawMap, 6, 4, 0.5 * std::cos(4 * 0.2));
  fill(detail::kBlockYawMap + 1, 6, 4, 0.5 * std::sin(4 * 0.2));
  fill(detail::kBlockYawMap, 6, 16, std::cos(4 * -1.0));
  fill(detail::kBlockYawMap + 1, 6, 16, std::sin(4 * -1.0));
  fill(detail::kPadYawMap + 2, 18, 12, std::cos(4 * 0.3));
  fill(detail::kPadYawMap + 3, 18, 12, std::sin(4 * 0.3));
  const auto peaks = detail::object_peaks(logits, 2);
  const auto rows = detail::object_token_inputs(peaks, torch::zeros({1, 5, M, M}), yaw, true);
  ASSERT_EQ(rows.sizes(), (std::vector<std::int64_t>{1, 4, 6 + detail::kYawMaps + detail::kTurnValues + 5}));
  const auto turn = rows[0].narrow(1, 6 + detail::kYawMaps, detail::kTurnValues);
  const int a = peaks.index[0][0].item<std::int64_t>() == 6 * M + 4 ? 0 : 1, b = 1 - a;
  const auto expect_turn = [&](int row, double d) {
    EXPECT_NEAR(turn[row][0].item<double>(), std::cos(4 * d), 1e-5) << "row " << row;
    EXPECT_NEAR(turn[row][1].item<double>(), std::sin(4 * d), 1e-5) << "row " << row;
    EXPECT_NEAR(turn[row][2].item<double>(), d / (M_PI / 4), 1e-5) << "row " << row;
  };
  expect_turn(a, 0.1);                 // 0.3 - 0.2
  expect_turn(b, 1.3 - M_PI / 2);      // 0.3 + 1.0, the same slot a quarter turn back
  EXPECT_EQ(turn[2].abs().sum().item<float>(), 0.0f);  // the pad's own row
  expect_turn(3, 0.1);                 // the cup tip: block a's, the one under it
  // Without the option the rows are as before.
  EXPECT_EQ(detail::object_token_inputs(peaks, torch::zeros({1, 5, M, M}), yaw).size(2), 6 + detail::kYawMaps + 5);
}

TEST(ObjectTokens, FollowTheCameraTokensAndNeedTheTrainedMaps) {
  torch::manual_seed(4);
  auto c = model_preset("small");
  ASSERT_EQ(c.object_tokens, 4);
  c.object_tokens = 0;
  const int cameras = c.visual_tokens();
  c.object_tokens = 4;
  EXPECT_EQ(c.visual_tokens(), cameras + 6);
  detail::PolicyModel model(c, FusionMode::kPressureQuery, 5);
  torch::NoGradGuard ng;
  const auto px = torch::randint(0, 255, {2, c.image_size, c.image_size, 3}).to(torch::kUInt8);
  const auto visual = model->encoder->forward(px, px);
  EXPECT_EQ(visual.sizes(), (std::vector<std::int64_t>{2, c.visual_tokens(), c.width}));
  EXPECT_TRUE(visual.isfinite().all().item<bool>());
  // The wrist image does not move the object tokens; the head image does.
  const auto other = torch::randint(0, 255, px.sizes()).to(torch::kUInt8);
  const auto objects = [&](const torch::Tensor& v) { return v.narrow(1, cameras, 6); };
  EXPECT_LT((objects(model->encoder->forward(px, other)) - objects(visual)).abs().max().item<double>(), 1e-5);
  EXPECT_GT((objects(model->encoder->forward(other, px)) - objects(visual)).abs().max().item<double>(), 1e-3);
  nlohmann::json j = c;
  EXPECT_EQ(j.get<ModelConfig>().object_tokens, 4);
  j.erase("object_tokens");
  EXPECT_EQ(j.get<ModelConfig>().object_tokens, 0);  // checkpoints from before read back without
  EXPECT_FALSE(j.get<ModelConfig>().object_yaw);  // off unless asked for
  c.object_yaw = true;
  j = c;
  EXPECT_TRUE(j.get<ModelConfig>().object_yaw);
  j.erase("object_yaw");
  EXPECT_FALSE(j.get<ModelConfig>().object_yaw);  // nor yaw in them
  {
    auto no_tokens = c;
    no_tokens.object_tokens = 0;
    EXPECT_THROW(validate(no_tokens), std::invalid_argument);  // yaw is read at the object peaks
    no_tokens.object_yaw = false;
    EXPECT_NO_THROW(validate(no_tokens));
  }
  EXPECT_FALSE(j.get<ModelConfig>().object_turn);  // off unless asked for
  c.object_turn = true;
  j = c;
  EXPECT_TRUE(j.get<ModelConfig>().object_turn);
  j.erase("object_turn");
  EXPECT_FALSE(j.get<ModelConfig>().object_turn);  // checkpoints from before read back without
  {
    auto no_yaw = c;
    no_yaw.object_yaw = false;
    EXPECT_THROW(validate(no_yaw), std::invalid_argument);  // the turn is a difference of yaws
  }
  c.object_turn = false;
  c.keypoints = 2;
  EXPECT_THROW(validate(c), std::invalid_argument);
}

TEST(HeadGridDropout, HiddenTokensReachNoAttentionAndTheRateIsValidated) {
  torch::manual_seed(6);
  const auto c = model_preset("tiny");
  detail::PolicyModel model(c, FusionMode::kPressureQuery, 5);
  model->fusion->alpha.data().fill_(0.5);  // the fusion branch open: it attends over the tokens too
  torch::NoGradGuard ng;
  auto in = random_inputs(c, 2, torch::tensor({{1.f}, {1.f}}));
  const int grid = c.tokens_per_camera();
  in.visual_keep = torch::ones({2, c.visual_tokens()}, torch::kBool);
  in.visual_keep[0].narrow(0, 0, grid).fill_(false);  // sample 0 without its head camera's grid
  auto changed = in;
  changed.visual = in.visual.clone();
  changed.visual.narrow(1, 0, grid).add_(torch::randn({2, grid, c.width}));  // both samples' grids
  const auto x = torch::randn({2, c.chunk, kActionDim});
  const auto tau = torch::full({2}, 0.6);
  const auto before = model->velocity(model->encode_prefix(in), x, tau);
  const auto after = model->velocity(model->encode_prefix(changed), x, tau);
  EXPECT_LT((after[0] - before[0]).abs().max().item<double>(), 1e-5);  // hidden: no effect
  EXPECT_GT((after[1] - before[1]).abs().max().item<double>(), 1e-4);  // seen: an effect
  auto cfg = train_preset("smoke");
  cfg.head_grid_dropout = 0.5;
  nlohmann::json j = cfg;
  EXPECT_EQ(j.get<TrainConfig>().head_grid_dropout, 0.5);
  j.erase("head_grid_dropout");
  EXPECT_EQ(j.get<TrainConfig>().head_grid_dropout, 0.0);  // runs from before had none
  cfg.head_grid_dropout = 1.0;  // nothing would ever see the scene
  EXPECT_THROW(validate(cfg), std::invalid_argument);
}

TEST(ToolState, IsTheCupPoseByForwardKinematicsScaledToCentimetres) {
  const JointVector q = {0.3, 1.2, -1.0, -0.4, 0.1, 0.2};
  const kinematics::Transform t = kinematics::forward_kinematics(q, kinematics::Frame::kTool);
  const auto s = tool_state(q);
  EXPECT_NEAR(s[0], (t.position.x - 0.4) / 0.1, 1e-5);
  EXPECT_NEAR(s[1], t.position.y / 0.1, 1e-5);
  EXPECT_NEAR(s[2], (t.position.z - 0.1) / 0.1, 1e-5);
  const Vec3 axis = t.axis_x();
  EXPECT_NEAR(s[3], axis.x, 1e-6);
  EXPECT_NEAR(s[4], axis.y, 1e-6);
  EXPECT_NEAR(s[5], axis.z, 1e-6);
  // A millimetre of lip height is 0.01 wherever the arm is.
  JointVector lower = q;
  lower[1] += 1e-3;
  const double dz = kinematics::forward_kinematics(lower, kinematics::Frame::kTool).position.z - t.position.z;
  EXPECT_NEAR(tool_state(lower)[2] - s[2], dz / 0.1, 1e-5);
}

TEST(ToolState, FollowsTheNormalisedStateInTheStateTokenWhenOn) {
  auto c = model_preset("tiny");
  c.tool_state = true;
  std::array<float, kStateDim> normalised{};
  for (int d = 0; d < kStateDim; ++d) normalised[static_cast<std::size_t>(d)] = 0.1f * float(d);
  const JointVector q = {0.0, 1.0, -1.2, 0.0, 0.0, 0.0};
  const auto row = state_token_input(normalised, q, c, {});
  ASSERT_EQ(static_cast<int>(row.size()), c.state_width());
  ASSERT_EQ(c.state_width(), kStateDim + kToolStateDim);
  EXPECT_EQ(row[kStateDim - 1], normalised[kStateDim - 1]);
  EXPECT_EQ(row[kStateDim + 2], tool_state(q)[2]);
  c.tool_state = false;
  EXPECT_EQ(state_token_input(normalised, q, c, {}).size(), static_cast<std::size_t>(kStateDim));
  nlohmann::json j = c;
  j["tool_state"] = true;
  EXPECT_TRUE(j.get<ModelConfig>().tool_state);
  j.erase("tool_state");
  EXPECT_FALSE(j.get<ModelConfig>().tool_state);  // checkpoints from before read back without
}

// The last release -> suck edge of an episode's executed suction (0: none).
std::size_t last_suck_edge(const data::Episode& ep) {
  std::size_t edge = 0;
  for (std::size_t t = 1; t < ep.length(); ++t)
    if (ep.action_suction[t] == 2 && ep.action_suction[t - 1] != 2) edge = t;
  return edge;
}

// A policy that sucks from a fixed step of every chunk, or, given the time
// of the demonstration's suck edge, exactly from the step that reaches it.
class ScheduledSuction final : public Policy {
 public:
  ScheduledSuction(int step, double edge_time_s = -1) : step_(step), edge_time_s_(edge_time_s) {}
  PolicyInfo info() const override { return {}; }
  ActionChunk infer(const robot::Observation& obs) override {
    ActionChunk chunk;
    chunk.actions.resize(kChunkSize);
    const int from = edge_time_s_ < 0 ? step_
                                      : static_cast<int>(std::lround((edge_time_s_ - obs.time_s) / kControlPeriodS));
    for (int k = std::max(from, 0); k < kChunkSize; ++k) chunk.actions[static_cast<std::size_t>(k)].suction = SuctionCode::kSuck;
    return chunk;
  }

 private:
  int step_;
  double edge_time_s_;
};

TEST(SuctionTiming, LeadBeforeEachEdgeAgainstTheFirstSuckingStep) {
  const auto ep = synthetic_episode(9, 40, 32);
  const std::size_t edge = last_suck_edge(ep);
  ASSERT_GT(edge, 5u);
  ScheduledSuction on_time(0, ep.time_s[edge]);
  SuctionTiming timing;
  add_suction_timing(on_time, ep, 5, timing);
  EXPECT_EQ(timing.edges, 1);
  ASSERT_EQ(timing.first_suck_step.size(), 6u);
  for (std::size_t lead = 0; lead <= 5; ++lead) {
    ASSERT_EQ(timing.first_suck_step[lead].size(), 1u);
    EXPECT_EQ(timing.first_suck_step[lead][0], static_cast<double>(lead));
  }
  // Without a clock the onset is the same at every lead; a chunk that never
  // sucks counts as its length; leads before the episode's start are skipped.
  ScheduledSuction flat(3), never(kChunkSize);
  SuctionTiming flat_timing, never_timing;
  add_suction_timing(flat, ep, static_cast<int>(edge) + 4, flat_timing);
  add_suction_timing(never, ep, 2, never_timing);
  EXPECT_EQ(flat_timing.first_suck_step[edge].size(), 1u);
  EXPECT_TRUE(flat_timing.first_suck_step[edge + 1].empty());
  for (std::size_t lead = 0; lead <= edge; ++lead) EXPECT_EQ(flat_timing.first_suck_step[lead][0], 3.0);
  EXPECT_EQ(never_timing.first_suck_step[2][0], static_cast<double>(kChunkSize));
  EXPECT_THROW(add_suction_timing(flat, ep, -1, flat_timing), std::invalid_argument);
}

// Replays an episode's own targets (scaled by `gain` about the current
// joints) and its suction: gain 1 follows the demonstration, gain 0 holds
// every joint still.
class ScaledReplay final : public Policy {
 public:
  ScaledReplay(const data::Episode& episode, double gain) : episode_(episode), gain_(gain) {}
  PolicyInfo info() const override { return {}; }
  ActionChunk infer(const robot::Observation& obs) override {
    const auto t = static_cast<std::size_t>(std::lround(obs.time_s * 30.0));
    ActionChunk chunk;
    chunk.actions.resize(kChunkSize);
    for (std::size_t k = 0; k < chunk.actions.size(); ++k) {
      const auto& target = episode_.action_arm[std::min(t + k, episode_.length() - 1)];
      for (std::size_t j = 0; j < target.size(); ++j)
        chunk.actions[k].q_target[j] = episode_.qpos[t][j] + gain_ * (target[j] - episode_.qpos[t][j]);
      chunk.actions[k].suction = static_cast<SuctionCode>(episode_.action_suction[std::min(t + k, episode_.length() - 1)]);
    }
    return chunk;
  }

 private:
  const data::Episode& episode_;
  double gain_;
};

// Following the demonstration, the press lands where it pressed; holding
// still, it lands where the cup was L frames out, and no farther off.
TEST(SuctionTiming, LandingIsWhereTheFirstSuckingTargetPutsTheCup) {
  const auto ep = synthetic_episode(9, 40, 32);
  const std::size_t edge = last_suck_edge(ep);
  ASSERT_GT(edge, 5u);
  ScaledReplay follows(ep, 1.0), still(ep, 0.0);
  SuctionTiming f, s;
  add_suction_timing(follows, ep, 5, f);
  add_suction_timing(still, ep, 5, s);
  const auto tip = [](const JointVector& q) { return kinematics::forward_kinematics(q, kinematics::Frame::kTool).position; };
  const auto pressed = tip(ep.action_arm[edge]);
  for (std::size_t lead = 0; lead <= 5; ++lead) {
    SCOPED_TRACE(lead);
    ASSERT_EQ(f.landing_lateral_m[lead].size(), 1u);
    EXPECT_EQ(f.first_suck_step[lead][0], static_cast<double>(lead));
    EXPECT_NEAR(f.landing_lateral_m[lead][0], 0.0, 1e-9);
    EXPECT_NEAR(f.landing_vertical_m[lead][0], 0.0, 1e-9);
    const auto from = tip(ep.qpos[edge - lead]);
    ASSERT_EQ(s.landing_lateral_m[lead].size(), 1u);
    EXPECT_NEAR(s.landing_lateral_m[lead][0], std::hypot(from.x - pressed.x, from.y - pressed.y), 1e-9);
    EXPECT_NEAR(s.landing_vertical_m[lead][0], from.z - pressed.z, 1e-9);
  }
  // A chunk that never sucks plans no press: timed, not landed.
  ScheduledSuction never(kChunkSize);
  SuctionTiming n;
  add_suction_timing(never, ep, 2, n);
  EXPECT_EQ(n.first_suck_step[2].size(), 1u);
  EXPECT_TRUE(n.landing_lateral_m[2].empty());
}

TEST(TurnReading, TurnsAreFourFoldAndTheSummariesSayHowCloseTheReadingIs) {
  EXPECT_NEAR(four_fold_turn(0.2, 0.3), 0.1, 1e-12);
  EXPECT_NEAR(four_fold_turn(-1.0, 0.3), 1.3 - M_PI / 2, 1e-12);  // a quarter turn is the same slot
  EXPECT_NEAR(four_fold_turn(0.3, 0.3 + M_PI), 0.0, 1e-12);
  TurnReading r;
  r.truth = {0.2, -0.4, 0.0};
  r.read = {0.1, -0.2, 0.0};  // half of each turn
  EXPECT_NEAR(r.slope(), 0.5, 1e-12);
  EXPECT_NEAR(r.truth_rms(), std::sqrt((0.04 + 0.16) / 3), 1e-12);
  const auto e = r.abs_errors();
  ASSERT_EQ(e.size(), 3u);
  EXPECT_NEAR(e[0], 0.1, 1e-12);
  EXPECT_NEAR(e[1], 0.2, 1e-12);
  r.read[2] = M_PI / 2 - 0.05;  // wraps: 0.05 rad off, not 1.52
  EXPECT_NEAR(r.abs_errors()[2], 0.05, 1e-12);
  EXPECT_TRUE(std::isnan(TurnReading{}.slope()));
  // A model without object yaw reads no turn, and says so.
  const auto out = temp_dir("noyaw");
  auto o = smoke_options(out);
  train_on_episodes(o, {synthetic_episode(61)});
  auto plain = NativePolicy::load(out);
  EXPECT_THROW(add_turn_reading(*plain, synthetic_episode(61), 2, r), std::invalid_argument);
  fs::remove_all(out);
}

TEST(ChunkTracking, SlopeSaysWhetherTheChunkMakesTheDemonstratedMoveInEachPhase) {
  const auto ep = synthetic_episode(9, 60, 32);
  const std::size_t edge = last_suck_edge(ep);
  ASSERT_GT(edge, 10u);
  for (const auto phase : {TrackedPhase::kCarry, TrackedPhase::kApproach}) {
    SCOPED_TRACE(to_string(phase));
    ScaledReplay follows(ep, 1.0), half(ep, 0.5), still(ep, 0.0);
    JointTracking f, h, s;
    add_joint_tracking(follows, ep, phase, 5, 1, f);
    add_joint_tracking(half, ep, phase, 5, 1, h);
    add_joint_tracking(still, ep, phase, 5, 1, s);
    // Only the phase's frames count: held and sucking through the step, or
    // holding nothing and released through the step before the suck edge.
    int frames = 0;
    for (std::size_t t = 0; t + 5 < ep.length(); ++t) {
      const bool carry = phase == TrackedPhase::kCarry;
      bool in = ep.u[t] == (carry ? 0.0f : 1.0f) && (carry || t + 5 < edge);
      for (std::size_t i = t; i <= t + 5; ++i) in = in && (ep.action_suction[i] == 2) == carry;
      frames += in;
    }
    ASSERT_GT(frames, 3);
    EXPECT_EQ(f.frames, frames);
    EXPECT_TRUE(f.planned_release_step.empty());  // set-down only
    std::size_t moving = 0;
    for (std::size_t j = 0; j < kNumArmJoints; ++j) {
      if (f.demonstrated_rms(j) < 1e-6) continue;
      ++moving;
      EXPECT_NEAR(f.slope(j), 1.0, 1e-9);
      EXPECT_NEAR(f.error_rms(j), 0.0, 1e-9);
      EXPECT_NEAR(h.slope(j), 0.5, 1e-9);
      EXPECT_NEAR(h.error_rms(j), 0.5 * f.demonstrated_rms(j), 1e-9);
      EXPECT_NEAR(s.slope(j), 0.0, 1e-12);
      EXPECT_NEAR(s.error_rms(j), s.demonstrated_rms(j), 1e-12);
    }
    EXPECT_GT(moving, 0u);
    // The cup tip: where the demonstration goes, no error; holding still, the error is the whole move.
    EXPECT_GT(f.tip_move_rms(), 1e-4);
    EXPECT_NEAR(f.tip_lateral_error_rms(), 0.0, 1e-9);
    EXPECT_NEAR(f.tip_vertical_error_rms(), 0.0, 1e-9);
    EXPECT_NEAR(std::hypot(s.tip_lateral_error_rms(), s.tip_vertical_error_rms()), s.tip_move_rms(), 1e-9);
    EXPECT_GT(h.tip_lateral_error_rms() + h.tip_vertical_error_rms(), 0.0);
    // Holding still is all pace: the error is the move itself, along it
    // (but for frames that move under a millimetre in the plane).
    EXPECT_LT(s.tip_across_error_rms(), JointTracking::kMinPlanarMoveM);
    EXPECT_GT(s.tip_along_error_rms(), 0.9 * s.tip_lateral_error_rms());
    EXPECT_NEAR(s.tip_along_error_sq + s.tip_across_error_sq, s.tip_lateral_error_sq, 1e-12);
    EXPECT_NEAR(h.tip_along_error_sq + h.tip_across_error_sq, h.tip_lateral_error_sq, 1e-12);
    JointTracking strided;
    add_joint_tracking(follows, ep, phase, 5, 4, strided);
    EXPECT_LT(strided.frames, f.frames);
    EXPECT_GT(strided.frames, 0);
    EXPECT_THROW(add_joint_tracking(follows, ep, phase, kChunkSize, 1, f), std::invalid_argument);
    EXPECT_THROW(add_joint_tracking(follows, ep, phase, 5, 0, f), std::invalid_argument);
  }
  EXPECT_EQ(tracked_phase_from_string("approach"), TrackedPhase::kApproach);
  EXPECT_THROW(tracked_phase_from_string("lift"), std::invalid_argument);
}

TEST(ChunkTracking, SetDownComparesTheStepWhereTheDemonstrationLetsGo) {
  auto ep = synthetic_episode(9, 60, 32);  // sucks from frame 30, holds from 32
  constexpr std::size_t kRelease = 50;     // let go here: released from 50 on
  for (std::size_t t = kRelease; t < ep.length(); ++t) ep.action_suction[t] = 1;
  // One frame per let-go, `step` before its last sucked frame; none where the
  // cup did not yet hold at that frame, or the step reaches past the release.
  EXPECT_EQ(phase_frames(ep, TrackedPhase::kSetDown, 5, 3), std::vector<std::size_t>{kRelease - 6});
  EXPECT_EQ(phase_frames(ep, TrackedPhase::kSetDown, 17, 1), std::vector<std::size_t>{kRelease - 18});
  EXPECT_TRUE(phase_frames(ep, TrackedPhase::kSetDown, 18, 1).empty());  // frame 31: sucking, not yet held
  ScaledReplay follows(ep, 1.0), still(ep, 0.0);
  JointTracking f, s;
  add_joint_tracking(follows, ep, TrackedPhase::kSetDown, 5, 1, f);
  add_joint_tracking(still, ep, TrackedPhase::kSetDown, 5, 1, s);
  ASSERT_EQ(f.frames, 1);
  EXPECT_NEAR(f.tip_lateral_error_rms(), 0.0, 1e-9);
  EXPECT_GT(s.tip_lateral_error_rms() + s.tip_vertical_error_rms(), 1e-4);  // the let-go is where the demo went
  // The planned let-go: both release where the demonstration does; holding
  // still lets go where the cup is, the demonstrated move away.
  EXPECT_EQ(f.planned_release_step, std::vector<double>{6.0});
  EXPECT_EQ(s.planned_release_step, std::vector<double>{6.0});
  ASSERT_EQ(f.planned_let_go_lateral_m.size(), 1u);
  EXPECT_NEAR(f.planned_let_go_lateral_m[0], 0.0, 1e-9);
  const auto tip = [](const JointVector& q) { return kinematics::forward_kinematics(q, kinematics::Frame::kTool).position; };
  const auto now = tip(ep.qpos[kRelease - 6]), let_go = tip(ep.action_arm[kRelease - 1]);
  EXPECT_NEAR(s.planned_let_go_lateral_m.at(0), std::hypot(now.x - let_go.x, now.y - let_go.y), 1e-9);
  EXPECT_EQ(tracked_phase_from_string("set-down"), TrackedPhase::kSetDown);
  EXPECT_STREQ(to_string(TrackedPhase::kSetDown), "set-down");
}

TEST(Keypoints, DenseTargetsAreTheProjectedLabelsAndPreferMapsThatPeakThere) {
  std::vector<float> row = {0.30f, -0.05f, 0.20f, 0.25f, 0.28f, 0.3f, 0.40f, 0.10f, 0.04f, 0.0f};
  const auto labels = torch::tensor(privileged_labels(row)).unsqueeze(0);
  const auto points = detail::head_camera_points(labels);
  ASSERT_EQ(points.sizes(), (std::vector<std::int64_t>{1, detail::kHeatPoints, 2}));
  const auto cup = sim::project(sim::kHeadCameraPose, {0.30, -0.05, 0.20});
  const auto block = sim::project(sim::kHeadCameraPose, {0.40, 0.10, 0.04});
  EXPECT_NEAR(points[0][0][0].item<double>(), (*cup)[0], 1e-6);
  EXPECT_NEAR(points[0][0][1].item<double>(), (*cup)[1], 1e-6);
  EXPECT_NEAR(points[0][2][0].item<double>(), (*block)[0], 1e-6);
  EXPECT_TRUE(std::isnan(points[0][3][0].item<double>()));  // one block: slots 1..3 absent
  // Maps that fire where the points are beat maps that fire a few pixels off,
  // and absent blocks add nothing (no NaN).
  const int M = 24;
  auto at = [&](const torch::Tensor& p, double shift) {
    auto l = torch::full({1, 4, M, M}, -4.0);
    for (int slot : {0, 1, 2}) {
      const int map = slot == 0 ? 2 : slot == 1 ? 1 : 0;
      const int col = std::clamp(static_cast<int>((p[0][slot][0].item<double>() + shift + 1) / 2 * M), 0, M - 1);
      const int r = std::clamp(static_cast<int>((p[0][slot][1].item<double>() + 1) / 2 * M), 0, M - 1);
      l[0][map][r][col] = 4.0;
    }
    return l;
  };
  const double good = detail::keypoint_heat_loss(at(points, 0.0), points, 3).item<double>();
  const double off = detail::keypoint_heat_loss(at(points, 0.3), points, 3).item<double>();
  EXPECT_TRUE(std::isfinite(good));
  EXPECT_LT(good, off);
}

// The wrist targets follow the joints: the same labels land elsewhere in the
// image when the arm turns, where the wrist camera the kinematics place sees
// them; the cup tip, fixed in that image, has none.
TEST(Keypoints, WristTargetsAreTheLabelsSeenFromWhereTheJointsPutTheCamera) {
  std::vector<float> row = {0.25f, 0.0f, 0.10f, 0.40f, 0.28f, 0.3f, 0.27f, 0.01f, 0.04f, 0.0f};
  const auto labels = torch::tensor(privileged_labels(row)).unsqueeze(0).repeat({2, 1});
  const JointVector home{0.0, 1.0, -1.2, 0.2, 0.0, 0.0};
  const JointVector turned{0.15, 1.0, -1.2, 0.2, 0.0, 0.0};
  auto joints = torch::empty({2, kNumArmJoints});
  for (int j = 0; j < kNumArmJoints; ++j) {
    joints[0][j] = home[static_cast<std::size_t>(j)];
    joints[1][j] = turned[static_cast<std::size_t>(j)];
  }
  const auto points = detail::wrist_camera_points(labels, joints);
  ASSERT_EQ(points.sizes(), (std::vector<std::int64_t>{2, detail::kHeatPoints, 2}));
  for (int i = 0; i < 2; ++i) {
    const auto f = kinematics::forward_kinematics(i == 0 ? home : turned, kinematics::Frame::kFlange);
    const auto camera = sim::wrist_camera_frame({f.position.x, f.position.y, f.position.z}, f.rotation);
    const auto block = sim::project(camera, {0.27, 0.01, 0.04});
    ASSERT_TRUE(block.has_value());
    EXPECT_NEAR(points[i][2][0].item<double>(), (*block)[0], 1e-5);
    EXPECT_NEAR(points[i][2][1].item<double>(), (*block)[1], 1e-5);
    EXPECT_TRUE(std::isnan(points[i][0][0].item<double>()));  // no cup-tip target
  }
  EXPECT_GT(std::abs(points[0][2][0].item<double>() - points[1][2][0].item<double>()), 0.05);
}

TEST(PrivilegedLabels, RespectSymmetryAndIgnoreBlockIndices) {
  // cup xyz, pad x y yaw, two blocks x y z yaw
  const std::vector<float> row = {0.1f, 0.2f, 0.3f, 0.4f, 0.0f, 0.3f,
                                  0.5f, 0.1f, 0.04f, 0.2f, 0.3f, -0.1f, 0.04f, -1.0f};
  const auto a = privileged_labels(row);
  ASSERT_EQ(a.size(), kPrivilegedLabelDim);
  // A square block turned by 90 deg and a pad turned by 180 deg look the same.
  auto turned = row;
  turned[9] += static_cast<float>(std::numbers::pi / 2);
  turned[5] += static_cast<float>(std::numbers::pi);
  const auto b = privileged_labels(turned);
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!std::isnan(a[i])) {
      EXPECT_NEAR(a[i], b[i], 1e-5) << i;
    }
  // Swapping the blocks' indices changes nothing: they are sorted by x.
  std::vector<float> swapped(row.begin(), row.begin() + 6);
  swapped.insert(swapped.end(), row.begin() + 10, row.end());
  swapped.insert(swapped.end(), row.begin() + 6, row.begin() + 10);
  const auto c = privileged_labels(swapped);
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!std::isnan(a[i])) {
      EXPECT_FLOAT_EQ(a[i], c[i]) << i;
    }
  EXPECT_FLOAT_EQ(a[9], 0.3f);   // the block with the smaller x comes first
  EXPECT_TRUE(std::isnan(a[9 + 5 * 2]));  // no third block
}

TEST(PrivilegedLabels, PretrainingLossMatchesBlocksInAnyOrder) {
  torch::manual_seed(4);
  const auto D = static_cast<std::int64_t>(kPrivilegedLabelDim);
  const auto target = torch::randn({3, D});
  auto have = torch::ones({3, D}, torch::kBool);
  have[2].narrow(0, detail::kLabelBlocks + 10, 10).fill_(false);  // a two-block scene
  const auto scale = torch::full({D}, 0.1);
  // A prediction that is right up to the order of the blocks costs nothing.
  auto shuffled = target.clone();
  const auto blocks = target.narrow(1, detail::kLabelBlocks, 20).view({3, 4, 5});
  shuffled.narrow(1, detail::kLabelBlocks, 20).copy_(
      blocks.index_select(1, torch::tensor({2, 0, 3, 1})).reshape({3, 20}));
  // (row 2 keeps its two real blocks in slots 0, 1, swapped)
  shuffled[2].narrow(0, detail::kLabelBlocks, 10).copy_(
      torch::cat({target[2].narrow(0, detail::kLabelBlocks + 5, 5), target[2].narrow(0, detail::kLabelBlocks, 5)}));
  const auto exact = detail::label_loss(shuffled, target, have, scale);
  EXPECT_LT(exact.loss.item<double>(), 1e-10);
  EXPECT_LT(exact.block_xy_sq_m2, 1e-12);
  EXPECT_EQ(exact.block_xy_count, 2 * 4 + 2 * 4 + 2 * 2);
  // Moving one block's x by 2 standard units costs 4 / (number of labels),
  // and 0.2 m on that block's x in metres.
  auto off = shuffled.clone();
  off[0][detail::kLabelBlocks] += 2.0;
  const auto moved = detail::label_loss(off, target, have, scale);
  EXPECT_NEAR(moved.loss.item<double>(), 4.0 / have.sum().item<double>(), 1e-6);
  EXPECT_NEAR(moved.block_xy_sq_m2, 0.2 * 0.2, 1e-6);
}

TEST(SuctionThreshold, Eq7) {
  EXPECT_EQ(suction_code_from_scalar(0.49), SuctionCode::kRelease);
  EXPECT_EQ(suction_code_from_scalar(0.5), SuctionCode::kSuck);
  EXPECT_EQ(suction_code_from_scalar(1.3), SuctionCode::kSuck);
  EXPECT_EQ(suction_code_from_scalar(std::nan("")), SuctionCode::kRelease);
  EXPECT_EQ(static_cast<int>(suction_code_from_scalar(0.49)), 1);
  EXPECT_EQ(static_cast<int>(suction_code_from_scalar(0.5)), 2);
}

TEST(Variants, TableMatchesSecIVC) {
  EXPECT_EQ(variant_table().size(), 6u);
  const auto& fb = variant_by_name("no-feedback");
  EXPECT_EQ(fb.semantics, StateSemantics::kCommand);
  EXPECT_EQ(fb.fusion, FusionMode::kZeroed);
  EXPECT_FALSE(fb.abort_on_release);
  const auto& nf = variant_by_name("no-fusion");
  EXPECT_EQ(nf.semantics, StateSemantics::kPressure);
  EXPECT_EQ(nf.fusion, FusionMode::kConcatToken);
  EXPECT_TRUE(nf.abort_on_release);
  EXPECT_FALSE(variant_by_name("no-interrupt").abort_on_release);
  EXPECT_FALSE(variant_by_name("no-patches").phase_patches);
  EXPECT_EQ(variant_by_name("no-all").fusion, FusionMode::kNone);
  try {
    (void)variant_by_name("no-fuson");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no-fusion"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)train_preset("quik"), std::invalid_argument);
}

// --- transforms ---------------------------------------------------------------

TEST(QuantileNormalizer, QuantilesAndRoundTrip) {
  std::vector<float> rows;
  for (int i = 0; i <= 100; ++i) rows.push_back(static_cast<float>(i)), rows.push_back(5.0f - 0.1f * i);
  const auto q = QuantileNormalizer::fit(rows, 2);
  EXPECT_NEAR(q.q01()[0], 1.0, 1e-5);
  EXPECT_NEAR(q.q99()[0], 99.0, 1e-5);
  float x[2] = {1.0f, 0.0f};
  q.normalize(x);
  EXPECT_NEAR(x[0], -1.0, 1e-6);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> d(-50, 150);
  for (int i = 0; i < 100; ++i) {
    float v[2] = {d(rng), d(rng) / 10}, w[2] = {v[0], v[1]};
    q.normalize(w);
    q.unnormalize(w);
    EXPECT_NEAR(w[0], v[0], 1e-4);
    EXPECT_NEAR(w[1], v[1], 1e-5);
  }
  const auto back = QuantileNormalizer::from_json(q.to_json());
  EXPECT_EQ(back.q01(), q.q01());
  EXPECT_THROW(QuantileNormalizer::fit({1, 2, 3}, 2), std::invalid_argument);
}

TEST(Transforms, TokenizerAndLearningRate) {
  const auto tok = WordTokenizer::build({"Place the block on the pad", "stack two blocks"});
  std::vector<std::uint8_t> mask;
  const auto ids = tok.encode("place THE zebra", 6, &mask);
  EXPECT_GT(ids[0], 1);
  EXPECT_EQ(ids[2], 1);  // unknown word
  EXPECT_EQ(ids[3], 0);  // padding
  EXPECT_EQ(mask, (std::vector<std::uint8_t>{1, 1, 1, 0, 0, 0}));
  // Truncation may shorten instructions but not merge two of them.
  const std::vector<std::string> tasks = {"stack the two blocks on the pad", "stack the two blocks side by side"};
  const auto tok2 = WordTokenizer::build(tasks);
  EXPECT_NO_THROW(detail::require_distinct_instructions(tok2, tasks, 5));
  EXPECT_THROW(detail::require_distinct_instructions(tok2, tasks, 4), std::invalid_argument);
  const auto mine = model_preset("small");
  const std::vector<std::string> ours = {"put the block on the pad", "stack the two blocks on the pad",
                                         "build two stacks of two blocks side by side on the pad"};
  EXPECT_NO_THROW(detail::require_distinct_instructions(WordTokenizer::build(ours), ours, mine.max_text_tokens));
  auto c = train_preset("paper");
  EXPECT_NEAR(learning_rate(c, 0), 2.5e-5 / 1001, 1e-15);
  EXPECT_NEAR(learning_rate(c, 1000), 2.5e-5, 1e-15);
  EXPECT_NEAR(learning_rate(c, 30000), 2.5e-6, 1e-15);
  EXPECT_LT(learning_rate(c, 15000), 2.5e-5);
  EXPECT_GT(learning_rate(c, 15000), 2.5e-6);
}

TEST(ChunkDataset, DisplacementTargetsPaddingAndSemantics) {
  const auto ep = synthetic_episode(5, 40, 32);
  const auto c = model_preset("tiny");
  const ChunkDataset ds({ep}, variant_by_name("full"), c, 4, "");
  ASSERT_EQ(ds.size(), 10u);
  // Sample 9 is frame 36: targets relative to q_36; frames past 39 padded.
  const std::size_t i = 9, t = 36;
  for (int k = 0; k < c.chunk; ++k) {
    const std::size_t idx = std::min<std::size_t>(t + k, 39);
    EXPECT_NEAR(ds.actions(i)[k * kActionDim + 2], ep.action_arm[idx][2] - ep.qpos[t][2], 1e-6);
    EXPECT_EQ(ds.actions(i)[k * kActionDim + 6], ep.action_suction[idx] == 2 ? 1.0f : 0.0f);
    EXPECT_EQ(ds.mask(i)[k], t + k < 40 ? 1.0f : 0.0f);
  }
  // Frame 20: suction commanded (command semantics read 0) but not yet sealed (pressure reads 1).
  const std::size_t s20 = 5;
  EXPECT_EQ(ds.state(s20)[6], 1.0f);
  const ChunkDataset cmd({ep}, variant_by_name("no-feedback"), c, 4, "");
  EXPECT_EQ(cmd.state(s20 + 1)[6], 0.0f);  // frame 24: command suck
  EXPECT_EQ(ds.state(s20 + 1)[6], 0.0f);   // and sealed
  // Without phase patches the pick segment is dropped.
  const auto patch = synthetic_episode(6, 40, 32, data::SegmentKind::kPick);
  EXPECT_EQ(ChunkDataset({ep, patch}, variant_by_name("no-patches"), c, 4, "").episodes_used(), 1u);
  EXPECT_EQ(ChunkDataset({ep, patch}, variant_by_name("full"), c, 4, "").episodes_used(), 2u);
  EXPECT_THROW(ChunkDataset({ep}, variant_by_name("full"), c, 4, "P4"), std::invalid_argument);
}

// A mixture's second link to one file: the same samples again, as another
// episode, on the first reading's pixels, exactly as reading it twice gives.
TEST(ChunkDataset, AFileAddedAgainRepeatsItsSamplesOnTheSamePixels) {
  const auto a = synthetic_episode(5, 40, 32), b = synthetic_episode(6, 24, 32);
  const auto c = model_preset("tiny");
  const auto& v = variant_by_name("full");
  // The repeat between two readings: the samples after it keep their own pixels.
  const ChunkDataset read_twice({a, a, b}, v, c, 4, "");
  ChunkDataset linked(v, c, 4, "");
  EXPECT_FALSE(linked.add_again("a.hdf5"));
  linked.add(a, "a.hdf5");
  EXPECT_TRUE(linked.add_again("a.hdf5"));
  linked.add(b, "b.hdf5");
  linked.finish();
  ASSERT_EQ(linked.size(), read_twice.size());
  EXPECT_EQ(linked.episodes_used(), 3u);
  const std::size_t image = std::size_t(c.image_size) * c.image_size * 3;
  for (std::size_t i = 0; i < linked.size(); ++i) {
    EXPECT_EQ(linked.episode(i), read_twice.episode(i));
    EXPECT_EQ(linked.state(i), read_twice.state(i));
    EXPECT_TRUE(std::equal(linked.actions(i), linked.actions(i) + c.chunk * kActionDim, read_twice.actions(i)));
    EXPECT_TRUE(std::equal(linked.head(i), linked.head(i) + image, read_twice.head(i)));
    EXPECT_TRUE(std::equal(linked.wrist(i), linked.wrist(i) + image, read_twice.wrist(i)));
  }
  // The repeat points at the first reading's frames: no pixels were kept for it.
  const std::size_t from_a = 10;
  EXPECT_EQ(linked.head(from_a), linked.head(0));
  EXPECT_EQ(linked.head(2 * from_a), linked.head(from_a - 1) + linked.cameras() * image);
  // A source the task filter dropped is known, and kept again as nothing.
  ChunkDataset p4_only(v, c, 4, "P4");
  p4_only.add(a, "a.hdf5");
  EXPECT_TRUE(p4_only.add_again("a.hdf5"));
  EXPECT_EQ(p4_only.size(), 0u);
  EXPECT_EQ(p4_only.episodes_used(), 0u);
}

// A joint offset reads the state as q + d and moves every arm target by -d,
// so the chunk still ends at the demonstrated joints; the suction targets and
// the recorded sample (zero offset) stay as they were.
TEST(ChunkDataset, JointOffsetMovesTheStateAndKeepsWhereTheChunkEnds) {
  const auto ep = synthetic_episode(5, 40, 32);
  auto c = model_preset("tiny");
  c.tool_state = true;  // the tool pose must come from the offset joints too
  const ChunkDataset ds({ep}, variant_by_name("full"), c, 4, "");
  const auto state_norm = QuantileNormalizer::fit(ds.state_rows(), kStateDim);
  for (const auto how : {ActionNormalisation::kPooled, ActionNormalisation::kPerStep, ActionNormalisation::kCompanded}) {
    const auto action_norm = ChunkNormalizer::fit(ds, how);
    const std::size_t i = 3, t = 12;
    const JointVector d{0.03, -0.02, 0.01, 0.0, 0.05, -0.04};
    const auto plain = normalised_sample(ds, i, JointVector{}, state_norm, action_norm, c);
    const auto moved = normalised_sample(ds, i, d, state_norm, action_norm, c);
    ASSERT_EQ(moved.state.size(), static_cast<std::size_t>(c.state_width()));
    ASSERT_EQ(moved.chunk.size(), static_cast<std::size_t>(c.chunk * kActionDim));
    auto raw = ds.state(i);
    JointVector q{};
    for (int j = 0; j < kNumArmJoints; ++j) raw[j] += static_cast<float>(d[j]), q[j] = raw[j];
    state_norm.normalize(raw.data());
    const auto expected_state = state_token_input(raw, q, c, {});
    for (std::size_t k = 0; k < expected_state.size(); ++k) EXPECT_NEAR(moved.state[k], expected_state[k], 1e-6) << k;
    EXPECT_NE(moved.state[kStateDim], plain.state[kStateDim]);  // the tool pose moved
    EXPECT_EQ(moved.state[kNumArmJoints], plain.state[kNumArmJoints]);  // the pressure reading did not
    // Each target, normalised, is the move from q + d to the demonstrated
    // joints (companded unnormalising clamps, so the check goes this way).
    for (int k = 0; k < c.chunk; ++k) {
      const std::size_t frame = std::min<std::size_t>(t + k, 39);
      float expected[kActionDim];
      for (int j = 0; j < kNumArmJoints; ++j)
        expected[j] = static_cast<float>(ep.action_arm[frame][j] - (ds.state(i)[j] + d[j]));
      expected[6] = ds.actions(i)[k * kActionDim + 6];  // the suction target as recorded
      action_norm.normalize(expected, k);
      for (int j = 0; j < kActionDim; ++j)
        EXPECT_NEAR(moved.chunk[static_cast<std::size_t>(k * kActionDim + j)], expected[j], 2e-4)
            << to_string(how) << " step " << k << " dim " << j;
    }
  }
}

// Two episodes longer than a chunk, so every chunk step has targets to fit.
ChunkDataset long_chunk_dataset(const ModelConfig& c) {
  return ChunkDataset({synthetic_episode(5, 120, 32), synthetic_episode(6, 120, 32)}, variant_by_name("full"), c, 2, "");
}

// Per step, each chunk step gets its own range: the first steps' small moves
// are not scaled by the last steps' large ones, and a step that barely moves
// is floored at a fraction of the pooled range.
TEST(ChunkNormalizer, PerStepRangesFollowEachStepAndAreFloored) {
  const auto c = model_preset("tiny");
  const auto ds = long_chunk_dataset(c);
  const auto pooled = ChunkNormalizer::fit(ds, ActionNormalisation::kPooled);
  const auto per_step = ChunkNormalizer::fit(ds, ActionNormalisation::kPerStep);
  EXPECT_FALSE(pooled.per_step());
  ASSERT_TRUE(per_step.per_step());
  ASSERT_EQ(per_step.steps(), c.chunk);
  const auto range = [](const QuantileNormalizer& q, int d) { return q.q99()[d] - q.q01()[d]; };
  const int last = c.chunk - 1;
  bool floored = false, own = false;
  for (int d = 0; d < kNumArmJoints; ++d) {
    const float full = range(pooled.at(0), d);
    // The first step moves least: its range is the floor or its own, below the pooled one.
    EXPECT_LT(range(per_step.at(0), d), full) << "joint " << d;
    EXPECT_LT(range(per_step.at(0), d), range(per_step.at(last), d)) << "joint " << d;
    for (int k = 0; k < c.chunk; ++k) {
      const float r = range(per_step.at(k), d);
      EXPECT_GE(r, ChunkNormalizer::kMinPerStepRangeFraction * full * (1 - 1e-5)) << "step " << k;
      const auto own_fit = QuantileNormalizer::fit(ds.action_rows_at(k), kActionDim);
      if (std::abs(r - ChunkNormalizer::kMinPerStepRangeFraction * full) < 1e-6f * full) {
        floored = true;
        EXPECT_LE(range(own_fit, d), r);
      } else {
        own = true;
        EXPECT_FLOAT_EQ(per_step.at(k).q01()[d], own_fit.q01()[d]);
        EXPECT_FLOAT_EQ(per_step.at(k).q99()[d], own_fit.q99()[d]);
      }
    }
  }
  EXPECT_TRUE(floored);
  EXPECT_TRUE(own);
  // Round trips: a step's values through its own normaliser, and the JSON.
  float row[kActionDim] = {0.05f, -0.1f, 0.2f, 0.0f, 0.01f, -0.02f, 1.0f};
  float back[kActionDim];
  std::copy_n(row, kActionDim, back);
  per_step.normalize(back, 3);
  per_step.unnormalize(back, 3);
  for (int d = 0; d < kActionDim; ++d) EXPECT_NEAR(back[d], row[d], 1e-5);
  const auto again = ChunkNormalizer::from_json(per_step.to_json());
  ASSERT_EQ(again.steps(), c.chunk);
  EXPECT_EQ(again.at(last).q99(), per_step.at(last).q99());
  EXPECT_THROW((void)per_step.at(c.chunk), std::out_of_range);
  // Pooled keeps the form checkpoints before per-step scaling hold.
  const auto pooled_json = pooled.to_json();
  EXPECT_TRUE(pooled_json.contains("q01"));
  EXPECT_FALSE(pooled_json.contains("per_step"));
  EXPECT_EQ(ChunkNormalizer::from_json(pooled_json).at(17).q01(), pooled.at(0).q01());
  EXPECT_THROW(ChunkNormalizer::from_json({{"pooled", pooled_json}, {"per_step", nlohmann::json::array()}}),
               std::invalid_argument);
  EXPECT_THROW((void)ds.action_rows_at(c.chunk), std::out_of_range);
  // Steps no episode reaches (40 frames, stride 4: the last sample is frame 36) keep the pooled range.
  const ChunkDataset short_ds({synthetic_episode(5, 40, 32)}, variant_by_name("full"), c, 4, "");
  const auto short_fit = ChunkNormalizer::fit(short_ds, ActionNormalisation::kPerStep);
  EXPECT_EQ(short_fit.at(45).q99(), ChunkNormalizer::fit(short_ds, ActionNormalisation::kPooled).at(0).q99());
  EXPECT_NE(short_fit.at(20).q99(), short_fit.at(45).q99());
  EXPECT_EQ(action_normalisation_from_string("per-step"), ActionNormalisation::kPerStep);
  EXPECT_THROW((void)action_normalisation_from_string("per_step"), std::invalid_argument);
}

// Companded, a small move takes more of the normalised range than pooled
// gives it, and a large one less; values round-trip, and an output far past
// the fitted range unnormalises to a bounded move rather than an exponential one.
TEST(ChunkNormalizer, CompandedGivesSmallMovesTheResolution) {
  const auto c = model_preset("tiny");
  const auto ds = long_chunk_dataset(c);
  const auto pooled = ChunkNormalizer::fit(ds, ActionNormalisation::kPooled);
  const auto companded = ChunkNormalizer::fit(ds, ActionNormalisation::kCompanded);
  EXPECT_EQ(companded.how(), ActionNormalisation::kCompanded);
  EXPECT_FALSE(companded.per_step());
  const auto normalised_span = [](const ChunkNormalizer& n, float move) {
    float a[kActionDim] = {}, b[kActionDim] = {};
    a[0] = 0.0f, b[0] = move;
    n.normalize(a, 0);
    n.normalize(b, 0);
    return b[0] - a[0];
  };
  const float small = 0.01f;  // 0.6 degrees
  EXPECT_GT(normalised_span(companded, small), 3 * normalised_span(pooled, small));
  const float big = 0.5f * static_cast<float>(pooled.range(0, 0));
  EXPECT_LT(normalised_span(companded, big) - normalised_span(companded, big - small),
            normalised_span(pooled, big) - normalised_span(pooled, big - small));
  // The range is reported in radians either way, and spans the same data.
  EXPECT_NEAR(companded.range(0, 0), pooled.range(0, 0), 0.05 * pooled.range(0, 0));
  // Within the fitted range (compand is monotonic, so the pooled quantiles bound it too) values round-trip.
  const auto& lo = pooled.at(0).q01();
  const auto& hi = pooled.at(0).q99();
  for (const float t : {0.0f, 0.05f, 0.5f, 0.93f, 1.0f}) {
    float row[kActionDim], want[kActionDim];
    for (int d = 0; d < kActionDim; ++d) want[d] = row[d] = lo[d] + t * (hi[d] - lo[d]);
    companded.normalize(row, 9);
    companded.unnormalize(row, 9);
    for (int d = 0; d < kActionDim; ++d) EXPECT_NEAR(row[d], want[d], 1e-4) << "t " << t << " dim " << d;
  }
  float wild[kActionDim] = {50, -50, 50, -50, 50, -50, 0};
  companded.unnormalize(wild, 0);
  for (int j = 0; j < kNumArmJoints; ++j) {
    EXPECT_TRUE(std::isfinite(wild[j]));
    EXPECT_LT(std::abs(wild[j]), 4 * companded.range(0, j)) << "joint " << j;
  }
  const auto again = ChunkNormalizer::from_json(companded.to_json());
  EXPECT_EQ(again.how(), ActionNormalisation::kCompanded);
  EXPECT_EQ(again.at(0).q99(), companded.at(0).q99());
  auto bad = companded.to_json();
  bad["compand_rad"] = -1.0;
  EXPECT_THROW(ChunkNormalizer::from_json(bad), std::invalid_argument);
  auto both = companded.to_json();  // a hand-edited checkpoint: one normalisation or the other
  both["per_step"] = nlohmann::json::array({companded.at(0).to_json()});
  EXPECT_THROW(ChunkNormalizer::from_json(both), std::invalid_argument);
}

// The steps that end an approach (up to and with a change of the suction
// target) get the weight; padding stays out whatever its target does.
TEST(ApproachWeights, WeighTheWindowBeforeEachSuctionChangeAndKeepPaddingOut) {
  constexpr int K = 12;
  const float suction[K] = {0, 0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 1};
  const float mask[K] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0};
  std::vector<float> chunk(K * kActionDim, 0.25f);
  for (int k = 0; k < K; ++k) chunk[k * kActionDim + kNumArmJoints] = suction[k];
  const auto w = approach_loss_weights(chunk.data(), mask, K, 4.0, 2);
  EXPECT_EQ(w, (std::vector<float>{1, 1, 1, 4, 4, 4, 1, 4, 4, 4, 0, 0}));
  EXPECT_EQ(approach_loss_weights(chunk.data(), mask, K, 1.0, 2),
            (std::vector<float>{1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0}));
  EXPECT_EQ(approach_loss_weights(chunk.data(), mask, K, 3.0, 0)[5], 3.0f);  // the change alone
  EXPECT_THROW(approach_loss_weights(chunk.data(), mask, K, 0.0, 2), std::invalid_argument);
  EXPECT_THROW(approach_loss_weights(chunk.data(), mask, K, 2.0, -1), std::invalid_argument);
  TrainConfig bad = train_preset("smoke");
  bad.approach_weight = 0;
  EXPECT_THROW(validate(bad), std::invalid_argument);
}

// --- training, checkpoints, inference ----------------------------------------

// The fit criteria hold whichever way the chunk targets are scaled: a
// per-step normaliser that unscaled a step by another step's range would
// miss the targets.
class TrainingFit : public ::testing::TestWithParam<ActionNormalisation> {};

// bf16 asked for runs only where the CPU has it natively; the run says what it ran.
TEST(Trainer, Bf16WhereTheCpuHasItAndFp32Elsewhere) {
  const auto out = temp_dir("bf16");
  auto o = smoke_options(out);
  o.config.bf16 = true;
  o.config.steps = 2;
  train_on_episodes(o, {synthetic_episode(11)});
  const auto ran = nlohmann::json::parse(read_text(out / "config.json")).at("train").at("bf16").get<bool>();
  EXPECT_EQ(ran, cpu_has_native_bf16().value_or(true));
  fs::remove_all(out);
}

TEST_P(TrainingFit, LossFallsAndSampledChunksMatchTargets) {
  const auto out = temp_dir("fit-" + to_string(GetParam()));
  std::vector<data::Episode> eps = {synthetic_episode(11), synthetic_episode(12)};
  auto o = smoke_options(out);
  o.config.action_normalisation = GetParam();
  o.config.steps = 500;
  o.config.decay_steps = 500;
  o.config.warmup = 20;
  o.config.batch = 16;
  o.config.checkpoint_every = 500;
  const auto report = train_on_episodes(o, eps);
  EXPECT_EQ(report.final_step, 500);
  EXPECT_LT(report.last_loss, 0.25 * report.first_loss)
      << "first " << report.first_loss << " last " << report.last_loss;

  auto policy = NativePolicy::load(out, {.threads = 1, .seed = 3});
  EXPECT_EQ(policy->info().variant, "full");
  EXPECT_EQ(policy->info().semantics, StateSemantics::kPressure);
  double arm_err = 0, arm_scale = 0;
  int suction_right = 0, n = 0, scored = 0;
  std::string codes;
  for (std::size_t t : {2u, 10u, 16u, 24u}) {
    const auto& ep = eps[0];
    const auto chunk = policy->infer(observation_at(ep, t));
    ASSERT_EQ(chunk.actions.size(), 50u);
    codes += "t=" + std::to_string(t) + ": ";
    for (const auto& a : chunk.actions) codes += static_cast<char>('0' + static_cast<int>(a.suction));
    codes += "\n";
    for (int k = 0; k < 50 && t + k < ep.length(); ++k, ++n) {
      for (int j = 0; j < 6; ++j) {
        arm_err += std::abs(chunk.actions[k].q_target[j] - ep.action_arm[t + k][j]);
        arm_scale += std::abs(ep.action_arm[t + k][j] - ep.qpos[t][j]);
      }
      // The code switches at frame 20; steps within 3 frames of it are not scored.
      if (std::abs(static_cast<int>(t + k) - 20) < 3) continue;
      ++scored;
      suction_right += static_cast<int>(chunk.actions[k].suction) == ep.action_suction[t + k];
    }
  }
  // Tolerance: absolute targets within 30 % of the mean displacement, and
  // 90 % of the suction codes right at least 3 frames from the switch.
  EXPECT_LT(arm_err, 0.3 * arm_scale) << "mean abs err " << arm_err / (6 * n);
  EXPECT_GT(suction_right, 0.9 * scored) << suction_right << " / " << scored << "\n" << codes;
  EXPECT_TRUE(fs::exists(out / "loss.csv"));
  EXPECT_TRUE(fs::exists(out / "loss.png"));
  EXPECT_TRUE(fs::exists(out / "config.json"));
  EXPECT_EQ(nlohmann::json::parse(read_text(out / "config.json")).at("train").at("action_normalisation"),
            to_string(GetParam()));
  EXPECT_EQ(policy->action_normalizer().how(), GetParam());
  fs::remove_all(out);
}

INSTANTIATE_TEST_SUITE_P(Normalisations, TrainingFit,
                         ::testing::Values(ActionNormalisation::kPooled, ActionNormalisation::kPerStep,
                                           ActionNormalisation::kCompanded),
                         [](const auto& param_info) {
                           std::string name = to_string(param_info.param);
                           std::erase(name, '-');
                           return name;
                         });

TEST(Checkpoint, SaveLoadReproducesOutputsExactly) {
  const auto out = temp_dir("saveload");
  auto o = smoke_options(out);
  o.config.steps = 10;
  o.config.variant = "no-fusion";
  (void)train_on_episodes(o, {synthetic_episode(21)});
  auto a = NativePolicy::load(out, {.threads = 1, .seed = 9});
  auto b = NativePolicy::load(out, {.threads = 1, .seed = 9});
  const auto obs = observation_at(synthetic_episode(21), 7);
  const auto ca = a->infer(obs), cb = b->infer(obs);
  for (int k = 0; k < 50; ++k) {
    EXPECT_EQ(ca.actions[k].q_target, cb.actions[k].q_target);
    EXPECT_EQ(ca.actions[k].suction, cb.actions[k].suction);
  }
  a->reset();
  EXPECT_EQ(a->infer(obs).actions[5].q_target, ca.actions[5].q_target);
  // The flow's Euler steps can be overridden at load, without retraining:
  // the same seed then integrates to another chunk.
  auto fine = NativePolicy::load(out, {.threads = 1, .seed = 9, .euler_steps = 40});
  EXPECT_EQ(fine->summary().model.euler_steps, 40);
  EXPECT_EQ(a->summary().model.euler_steps, read_checkpoint_summary(out).model.euler_steps);
  EXPECT_NE(fine->infer(obs).actions[20].q_target, ca.actions[20].q_target);
  EXPECT_THROW(NativePolicy::load(out, {.euler_steps = -1}), std::invalid_argument);
  // The module round trip itself is bit-exact.
  auto loaded = detail::load_checkpoint(out / "checkpoint.pt");
  const auto path2 = out / "copy.pt";
  detail::save_checkpoint(path2, loaded.meta, loaded.model, nullptr, nullptr);
  auto again = detail::load_checkpoint(path2);
  auto p1 = loaded.model->parameters(), p2 = again.model->parameters();
  ASSERT_EQ(p1.size(), p2.size());
  for (std::size_t i = 0; i < p1.size(); ++i) EXPECT_TRUE(torch::equal(p1[i], p2[i]));
  EXPECT_EQ(read_checkpoint_summary(out).variant, "no-fusion");
  fs::remove_all(out);
}

std::vector<std::vector<double>> csv_rows(const fs::path& p) {
  std::vector<std::vector<double>> rows;
  std::istringstream is(read_text(p));
  std::string line;
  std::getline(is, line);  // header
  while (std::getline(is, line)) {
    std::vector<double> row;
    std::istringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) row.push_back(std::stod(cell));
    rows.push_back(row);
  }
  return rows;
}

TEST(Training, ValidationProbesOneDrawOnTrainingAndHeldOutSamples) {
  const auto out = temp_dir("validation");
  auto o = smoke_options(out);
  o.config.steps = 20;
  o.config.checkpoint_every = 10;
  const std::vector<data::Episode> scene{synthetic_episode(91)};
  // The training episode as its own validation set: the same samples under
  // the same draw, so the two probes are one figure.
  const auto r = train_on_episodes(o, scene, scene);
  auto rows = csv_rows(out / "validation.csv");
  ASSERT_EQ(rows.size(), 3u);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i][0], 10.0 * static_cast<double>(i));  // before training, then every checkpoint
    EXPECT_NEAR(rows[i][1], rows[i][2], 1e-6 * rows[i][1]);
  }
  EXPECT_LT(rows[2][1], rows[0][1]);  // training lowers the fit
  EXPECT_NEAR(r.validation_loss, rows[2][2], 1e-7 * rows[2][2]);  // the CSV keeps nine digits
  EXPECT_NEAR(r.validation_training_loss, rows[2][1], 1e-7 * rows[2][1]);
  const auto lowest = std::min({rows[0][2], rows[1][2], rows[2][2]});
  EXPECT_NEAR(r.best_validation_loss, lowest, 1e-7 * lowest);
  EXPECT_EQ(static_cast<double>(r.best_validation_step), rows[r.best_validation_step / 10][0]);
  EXPECT_EQ(rows[r.best_validation_step / 10][2], lowest);
  EXPECT_EQ(nlohmann::json::parse(read_text(out / "config.json")).at("validation_samples"), 20);
  // Another scene held out: its figure is its own, and the checkpoint
  // probed afterwards on that scene's file gives it again.
  (void)train_on_episodes(o, scene, {synthetic_episode(92)});
  rows = csv_rows(out / "validation.csv");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_NE(rows[2][1], rows[2][2]);
  const auto held_out_file = temp_dir("validation-data") / "episode_92.h5";
  data::write_episode(held_out_file, synthetic_episode(92));
  const auto probe = probe_checkpoint_loss(out, {held_out_file});
  EXPECT_NEAR(probe.loss, rows[2][2], 1e-7 * rows[2][2]);
  EXPECT_EQ(probe.samples, 20u);
  EXPECT_EQ(probe.probed, 20u);
  fs::remove_all(held_out_file.parent_path());
  // Without validation episodes there is no probe.
  fs::remove_all(out);
  const auto plain = train_on_episodes(o, scene);
  EXPECT_FALSE(fs::exists(out / "validation.csv"));
  EXPECT_EQ(plain.validation_loss, 0.0);
  fs::remove_all(out);
}

// One training step on one scene, as the smoke options say and again with
// `change` made: both reports, each run's probe before its step (the first
// row of validation.csv) and the changed run's config.json.
struct OneStepRuns {
  TrainReport plain, changed;
  double plain_probe = 0.0, changed_probe = 0.0;
  nlohmann::json changed_config;
};
OneStepRuns one_step_with_and_without(const std::string& name, std::uint64_t scene_seed,
                                      const std::function<void(TrainConfig&)>& change) {
  const auto out = temp_dir(name);
  auto o = smoke_options(out);
  o.config.steps = 1;
  o.config.checkpoint_every = 1;
  const std::vector<data::Episode> scene{synthetic_episode(scene_seed)};
  OneStepRuns runs;
  runs.plain = train_on_episodes(o, scene, scene);
  runs.plain_probe = csv_rows(out / "validation.csv").at(0).at(2);
  fs::remove_all(out);
  change(o.config);
  runs.changed = train_on_episodes(o, scene, scene);
  runs.changed_probe = csv_rows(out / "validation.csv").at(0).at(2);
  runs.changed_config = nlohmann::json::parse(read_text(out / "config.json"));
  fs::remove_all(out);
  return runs;
}

// The weighting changes what the training step minimises and nothing else:
// the same first draw gives another training loss, while the probe before
// training, which keeps the plain mask, is the same figure.
TEST(Training, ApproachWeightGoesIntoTheTrainingLossOnly) {
  const auto runs = one_step_with_and_without("approach", 93, [](TrainConfig& c) { c.approach_weight = 8.0; });
  EXPECT_NE(runs.changed.first_loss, runs.plain.first_loss);
  EXPECT_EQ(runs.changed_probe, runs.plain_probe);
  EXPECT_EQ(runs.changed_config.at("train").at("approach_weight"), 8.0);
}

// The offsets change what the training batches ask, not what validation
// probes; the run records them and how far they move the cup.
TEST(Training, StateOffsetsGoIntoTheTrainingBatchesOnly) {
  const auto runs = one_step_with_and_without("state-offset", 94, [](TrainConfig& c) {
    c.state_offset_rad = 0.03;
    c.state_offset_share = 1.0;
  });
  EXPECT_EQ(runs.plain.state_offset_tip_shift_mm, 0.0);
  EXPECT_NE(runs.changed.first_loss, runs.plain.first_loss);
  EXPECT_EQ(runs.changed_probe, runs.plain_probe);
  // 0.03 rad on each of six joints: some 10-40 mm at the Z1's cup.
  EXPECT_GT(runs.changed.state_offset_tip_shift_mm, 10.0);
  EXPECT_LT(runs.changed.state_offset_tip_shift_mm, 40.0);
  EXPECT_EQ(runs.changed_config.at("train").at("state_offset_rad"), 0.03);
  EXPECT_EQ(runs.changed_config.at("state_offset_tip_shift_mm_median"), runs.changed.state_offset_tip_shift_mm);
  auto c = train_preset("smoke");
  c.state_offset_rad = kMaxStateOffsetRad * 1.5;
  EXPECT_THROW(validate(c), std::invalid_argument);
  c.state_offset_rad = 0.03;
  c.state_offset_share = 0.0;
  EXPECT_THROW(validate(c), std::invalid_argument);
}

// A corpus whose images do not fit is refused with both figures, before
// it is read; one that fits, or a machine that cannot tell, passes.
TEST(Training, ImagesThatDoNotFitInMemoryAreRefusedUpFront) {
  constexpr std::uint64_t kGiB = 1ull << 30;
  EXPECT_NO_THROW(require_memory_for_images(8 * kGiB, 16 * kGiB, 1000));
  EXPECT_NO_THROW(require_memory_for_images(64 * kGiB, std::nullopt, 1000));
  try {
    require_memory_for_images(15 * kGiB, 16 * kGiB, 161351);
    ADD_FAILURE() << "15 GiB of images passed on 16 GiB";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("15.0 GiB (161351 samples)"), std::string::npos) << what;
    EXPECT_NE(what.find("16.0 GiB of memory is available"), std::string::npos) << what;
  }
  EXPECT_TRUE(available_memory_bytes().has_value());  // Linux: /proc/meminfo
  EXPECT_GT(*available_memory_bytes(), 0u);
}

TEST(Checkpoint, KilledRunResumesWithAContinuousLossCurve) {
  const auto eps = std::vector<data::Episode>{synthetic_episode(31)};
  const auto held_out = std::vector<data::Episode>{synthetic_episode(32)};
  const auto full = temp_dir("uninterrupted"), killed = temp_dir("killed");
  auto o = smoke_options(full);
  o.config.steps = 20;
  o.config.checkpoint_every = 5;
  (void)train_on_episodes(o, eps, held_out);
  auto k = smoke_options(killed);
  k.config = o.config;
  k.config.kill_after_step = 13;  // dies after step 13: the checkpoint on disk is step 10
  (void)train_on_episodes(k, eps, held_out);
  EXPECT_EQ(detail::read_checkpoint_meta(killed / "checkpoint.pt").at("step"), 10);
  k.config.kill_after_step = 0;
  k.resume = true;
  // The resumed run does not pretrain again, so it keeps the figures the
  // first run wrote of its encoder (here one planted as a pretraining run's).
  auto first = nlohmann::json::parse(read_text(killed / "config.json"));
  ASSERT_TRUE(first.contains("encoder_pretrain_label_loss"));
  first["encoder_pretrain_label_loss"] = 0.25;
  write_text_atomically(killed / "config.json", first.dump());
  const auto r = train_on_episodes(k, eps, held_out);
  EXPECT_EQ(r.final_step, 20);
  const auto resumed = nlohmann::json::parse(read_text(killed / "config.json"));
  EXPECT_EQ(resumed.at("encoder_pretrain_label_loss"), 0.25);
  EXPECT_EQ(resumed.at("resumed_from_step"), 10);
  EXPECT_EQ(detail::read_checkpoint_meta(killed / "checkpoint.pt").at("step"), 20);
  auto rows = [](const fs::path& p) {
    std::vector<std::pair<int, double>> v;
    std::istringstream is(read_text(p));
    std::string line;
    std::getline(is, line);
    while (std::getline(is, line)) {
      int s;
      double l;
      char c;
      std::istringstream ls(line);
      ls >> s >> c >> l;
      v.emplace_back(s, l);
    }
    return v;
  };
  const auto a = rows(full / "loss.csv"), b = rows(killed / "loss.csv");
  ASSERT_EQ(a.size(), 20u);
  ASSERT_EQ(b.size(), 20u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(b[i].first, static_cast<int>(i));
    EXPECT_NEAR(a[i].second, b[i].second, 1e-6 * std::max(1.0, a[i].second)) << "step " << i;
  }
  // The validation probes too: those before the kill kept, the rest appended.
  const auto va = csv_rows(full / "validation.csv"), vb = csv_rows(killed / "validation.csv");
  ASSERT_EQ(va.size(), 5u);
  ASSERT_EQ(vb.size(), 5u);
  for (std::size_t i = 0; i < va.size(); ++i)
    for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(va[i][c], vb[i][c], 1e-6 * std::max(1.0, va[i][c])) << i;
  fs::remove_all(full);
  fs::remove_all(killed);
}

TEST(Checkpoint, NaNStopsTrainingAndKeepsLastGoodCheckpoint) {
  const auto out = temp_dir("nan");
  auto o = smoke_options(out);
  o.config.steps = 20;
  o.config.checkpoint_every = 5;
  o.config.poison_loss_at_step = 7;
  try {
    (void)train_on_episodes(o, {synthetic_episode(41)});
    FAIL() << "expected TrainingDiverged";
  } catch (const TrainingDiverged& e) {
    EXPECT_NE(std::string(e.what()).find("step 7"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("step 5"), std::string::npos) << e.what();
  }
  EXPECT_EQ(detail::read_checkpoint_meta(out / "checkpoint.pt").at("step"), 5);
  EXPECT_NO_THROW(NativePolicy::load(out));

  // A checkpoint whose weights hold NaN is refused on load.
  auto loaded = detail::load_checkpoint(out / "checkpoint.pt");
  {
    torch::NoGradGuard ng;
    loaded.model->parameters()[3].view(-1)[0] = NAN;
  }
  EXPECT_THROW(detail::save_checkpoint(out / "bad.pt", loaded.meta, loaded.model, nullptr, nullptr),
               TrainingDiverged);
  torch::serialize::OutputArchive archive, model_archive;
  archive.write("meta", c10::IValue(loaded.meta.dump()));
  loaded.model->save(model_archive);
  archive.write("model", model_archive);
  archive.save_to((out / "bad.pt").string());
  try {
    (void)NativePolicy::load(out / "bad.pt");
    FAIL() << "expected CheckpointError";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("NaN"), std::string::npos) << e.what();
  }
  EXPECT_THROW(NativePolicy::load(out / "missing.pt"), CheckpointError);
  fs::remove_all(out);
}

TEST(Training, PretrainedFrozenEncoderTrainsOnCachedTokens) {
  const auto out = temp_dir("pretrained");
  auto o = smoke_options(out);
  o.config.encoder = EncoderMode::kPretrained;
  o.config.steps = 30;
  o.config.head_grid_dropout = 0.3;  // three samples in ten learn without the head camera's grid
  o.config.object_yaw = 1;   // the yaw head is pretrained and read into the object tokens too
  o.config.object_turn = 1;  // and the turns taken from it
  const auto r = train_on_episodes(o, {synthetic_episode(51), synthetic_episode(52)});
  EXPECT_TRUE(read_checkpoint_summary(out).model.object_yaw);
  EXPECT_TRUE(read_checkpoint_summary(out).model.object_turn);
  EXPECT_LT(r.trainable_parameters, r.parameters);
  EXPECT_GT(r.encoder_pretrain_seconds, 0.0);
  EXPECT_LT(r.last_loss, r.first_loss);
  // The same checkpoint serves live observations through the encoder.
  auto policy = NativePolicy::load(out);
  AttentionMap map;
  const auto chunk = policy->infer(observation_at(synthetic_episode(51), 3), &map);
  EXPECT_EQ(chunk.actions.size(), 50u);
  EXPECT_EQ(map.heads, 8);
  EXPECT_EQ(map.tokens, 2 * 16 + 4 + 2);  // 4 x 4 cells per camera, then 4 block, pad and cup tip peaks
  EXPECT_EQ(map.grid, 4);
  // It reads a turn for the held block at every carry frame, against the
  // truth from the privileged state (one block turned 51 % 3 = 0 rad, the pad 0).
  const auto ep = synthetic_episode(51);
  TurnReading reading;
  add_turn_reading(*policy, ep, 2, reading);
  ASSERT_EQ(reading.frames(), phase_frames(ep, TrackedPhase::kCarry, 0, 2).size());
  ASSERT_GT(reading.frames(), 0u);
  for (std::size_t i = 0; i < reading.frames(); ++i) {
    EXPECT_EQ(reading.truth[i], 0.0);
    EXPECT_LE(std::abs(reading.read[i]), M_PI / 4 + 1e-6);
  }
  // Without privileged labels the mode refuses with a clear message.
  auto plain = synthetic_episode(53);
  plain.privileged_state.clear();
  EXPECT_THROW(train_on_episodes(o, {plain}), std::invalid_argument);
  fs::remove_all(out);
}

// Fine-tuning starts from the checkpoint's served weights, with its model,
// tokenizer and normalisers whatever the new config says, and does not
// pretrain its frozen encoder again.
TEST(Training, InitFromStartsWhereTheCheckpointEndedWithItsModel) {
  const auto eps = std::vector<data::Episode>{synthetic_episode(71), synthetic_episode(72)};
  const auto held_out = std::vector<data::Episode>{synthetic_episode(73)};
  const auto first = temp_dir("init-first"), tuned = temp_dir("init-tuned"), fresh = temp_dir("init-fresh");
  auto o = smoke_options(first);
  o.config.encoder = EncoderMode::kPretrained;
  o.config.object_yaw = 1;
  o.config.steps = 10;
  o.config.checkpoint_every = 5;
  (void)train_on_episodes(o, eps, held_out);
  const double first_last_probe = csv_rows(first / "validation.csv").back().at(2);

  auto t = smoke_options(tuned);
  t.config = o.config;
  t.config.object_yaw = 0;             // ignored: the model comes with the checkpoint
  t.config.variant = "no-fusion";      // likewise
  t.config.encoder = EncoderMode::kEndToEnd;
  t.config.steps = 4;
  t.init_from = first / "checkpoint.pt";
  const auto r = train_on_episodes(t, {synthetic_episode(74)}, held_out);
  EXPECT_EQ(r.final_step, 4);
  const auto summary = read_checkpoint_summary(tuned);
  EXPECT_TRUE(summary.model.object_yaw);
  EXPECT_EQ(summary.variant, "full");
  const auto meta = detail::read_checkpoint_meta(tuned / "checkpoint.pt");
  const auto base = detail::read_checkpoint_meta(first / "checkpoint.pt");
  EXPECT_EQ(meta.at("state_norm"), base.at("state_norm"));
  EXPECT_EQ(meta.at("action_norm"), base.at("action_norm"));
  EXPECT_EQ(meta.at("tokenizer"), base.at("tokenizer"));
  const auto config = nlohmann::json::parse(read_text(tuned / "config.json"));
  EXPECT_EQ(config.at("initialised_from"), (first / "checkpoint.pt").string());
  EXPECT_EQ(config.at("initialised_from_step"), 10);
  EXPECT_EQ(config.at("resumed_from_step"), 0);
  // Before its first step it is the first run's last model, on the same probe.
  EXPECT_NEAR(csv_rows(tuned / "validation.csv").front().at(2), first_last_probe, 1e-6 * std::max(1.0, first_last_probe));
  // The encoder is frozen as it came; the rest trained on.
  const auto a = detail::load_checkpoint(first / "checkpoint.pt"), b = detail::load_checkpoint(tuned / "checkpoint.pt");
  const auto enc_a = a.model->encoder->parameters(), enc_b = b.model->encoder->parameters();
  ASSERT_EQ(enc_a.size(), enc_b.size());
  for (std::size_t i = 0; i < enc_a.size(); ++i) EXPECT_TRUE(torch::equal(enc_a[i], enc_b[i])) << i;
  EXPECT_FALSE(torch::equal(a.model->parameters().back(), b.model->parameters().back()));

  // From scratch, the same data starts elsewhere.
  auto f = smoke_options(fresh);
  f.config = t.config;
  f.config.variant = "full";
  (void)train_on_episodes(f, {synthetic_episode(74)}, held_out);
  EXPECT_GT(std::abs(csv_rows(fresh / "validation.csv").front().at(2) - first_last_probe), 1e-4);
  fs::remove_all(first);
  fs::remove_all(tuned);
  fs::remove_all(fresh);
}

// A fine-tune may add the goal slots to the state token: the new inputs
// start at zero, so it begins as the checkpoint's model, and then learns them.
TEST(Training, InitFromCanAddTheGoalSlotsThroughInputsThatStartAtZero) {
  const auto eps = std::vector<data::Episode>{synthetic_episode(81), synthetic_episode(82)};
  const auto held_out = std::vector<data::Episode>{synthetic_episode(83)};
  const auto first = temp_dir("slots-first"), tuned = temp_dir("slots-tuned");
  auto o = smoke_options(first);
  o.config.steps = 6;
  (void)train_on_episodes(o, eps, held_out);
  const double first_last_probe = csv_rows(first / "validation.csv").back().at(2);

  auto t = smoke_options(tuned);
  t.config = o.config;
  t.config.true_goal_slots = true;
  t.config.steps = 4;
  t.init_from = first / "checkpoint.pt";
  (void)train_on_episodes(t, eps, held_out);
  EXPECT_TRUE(read_checkpoint_summary(tuned).model.true_goal_slots);
  const auto config = nlohmann::json::parse(read_text(tuned / "config.json"));
  EXPECT_TRUE(config.at("goal_slots_added_at_init").get<bool>());
  EXPECT_TRUE(config.at("model").at("true_goal_slots").get<bool>());
  EXPECT_NEAR(csv_rows(tuned / "validation.csv").front().at(2), first_last_probe,
              1e-6 * std::max(1.0, first_last_probe));

  const auto a = detail::load_checkpoint(first / "checkpoint.pt"), b = detail::load_checkpoint(tuned / "checkpoint.pt");
  const auto wa = a.model->state_proj->weight, wb = b.model->state_proj->weight;
  ASSERT_EQ(wb.size(1), wa.size(1) + kGoalSlotDim);
  EXPECT_GT(wb.narrow(1, wa.size(1), kGoalSlotDim).abs().max().item<float>(), 0.0f);  // learned from zero

  // The checkpoint it came from still serves without the slots.
  EXPECT_FALSE(read_checkpoint_summary(first).model.true_goal_slots);
  fs::remove_all(first);
  fs::remove_all(tuned);
}

// An episode with a fovea recorded at `zoom`: the head frames turned
// upside down, so that the fovea's pixels differ from the head camera's.
data::Episode with_fovea(data::Episode ep, double zoom) {
  auto fovea = ep.images.at("third_person");
  const std::size_t row = static_cast<std::size_t>(fovea.width) * 3, frame = row * fovea.height;
  for (std::size_t t = 0; t < fovea.size(); ++t)
    for (int y = 0; y < fovea.height / 2; ++y)
      std::swap_ranges(fovea.frames.begin() + static_cast<std::ptrdiff_t>(t * frame + y * row),
                       fovea.frames.begin() + static_cast<std::ptrdiff_t>(t * frame + (y + 1) * row),
                       fovea.frames.begin() + static_cast<std::ptrdiff_t>(t * frame + (fovea.height - 1 - y) * row));
  ep.images[kFoveaCamera] = std::move(fovea);
  ep.meta.fovea_zoom = zoom;
  return ep;
}

TEST(Fovea, IsAThirdImageWithItsOwnGridAndObjectTokens) {
  torch::manual_seed(5);
  auto c = model_preset("small");
  const int without = c.visual_tokens();
  c.fovea_zoom = 4.0;
  EXPECT_EQ(c.cameras(), 3);
  EXPECT_EQ(c.visual_tokens(), without + c.tokens_per_camera() + c.object_tokens + 2);
  detail::PolicyModel model(c, FusionMode::kPressureQuery, 5);
  torch::NoGradGuard ng;
  const auto px = torch::randint(0, 255, {2, c.image_size, c.image_size, 3}).to(torch::kUInt8);
  const auto other = torch::randint(0, 255, px.sizes()).to(torch::kUInt8);
  const auto visual = model->encoder->forward(px, px, px);
  ASSERT_EQ(visual.sizes(), (std::vector<std::int64_t>{2, c.visual_tokens(), c.width}));
  // A new fovea image moves the fovea's grid and object tokens, not the head camera's.
  const auto moved = (model->encoder->forward(px, px, other) - visual).abs().amax({0, 2});
  const int g = c.tokens_per_camera(), n = c.object_tokens + 2;
  EXPECT_LT(moved.narrow(0, 0, 2 * g).max().item<double>(), 1e-5);          // head and wrist grids
  EXPECT_GT(moved.narrow(0, 2 * g, g).min().item<double>(), 1e-4);          // the fovea's grid
  EXPECT_LT(moved.narrow(0, 3 * g, n).max().item<double>(), 1e-5);          // the head's object tokens
  EXPECT_GT(moved.narrow(0, 3 * g + n, n).max().item<double>(), 1e-3);      // the fovea's
  // The stacked form is the same call; a missing fovea is refused.
  EXPECT_LT((model->encoder->forward_stacked(torch::stack({px, px, px}, 1)) - visual).abs().max().item<double>(), 1e-6);
  EXPECT_THROW(model->encoder->forward(px, px), std::invalid_argument);
  nlohmann::json j = c;
  EXPECT_EQ(j.get<ModelConfig>().fovea_zoom, 4.0);
  j.erase("fovea_zoom");
  EXPECT_EQ(j.get<ModelConfig>().fovea_zoom, 0.0);  // checkpoints from before read back without
  c.fovea_zoom = 0.5;
  EXPECT_THROW(validate(c), std::invalid_argument);
}

TEST(Fovea, TargetsAreTheHeadPointsInTheWindowTheJointsPlace) {
  std::vector<float> row = {0.30f, -0.05f, 0.10f, 0.32f, 0.02f, 0.3f, 0.31f, 0.0f, 0.04f, 0.0f};
  const auto labels = torch::tensor(privileged_labels(row)).unsqueeze(0).repeat({2, 1});
  const JointVector a{0.0, 1.0, -1.2, 0.2, 0.0, 0.0}, b{0.3, 1.1, -1.0, 0.1, 0.0, 0.0};
  auto joints = torch::empty({2, kNumArmJoints});
  for (int j = 0; j < kNumArmJoints; ++j) {
    joints[0][j] = a[static_cast<std::size_t>(j)];
    joints[1][j] = b[static_cast<std::size_t>(j)];
  }
  const auto head = detail::head_camera_points(labels);
  const auto fovea = detail::fovea_camera_points(head, joints, 4.0);
  for (int i = 0; i < 2; ++i) {
    const auto window = sim::fovea_window(i == 0 ? a : b, 4.0);
    const auto block = sim::to_window(window, *sim::project(sim::kHeadCameraPose, {0.31, 0.0, 0.04}));
    EXPECT_NEAR(fovea[i][2][0].item<double>(), block[0], 1e-5);
    EXPECT_NEAR(fovea[i][2][1].item<double>(), block[1], 1e-5);
    EXPECT_TRUE(std::isnan(fovea[i][3][0].item<double>()));  // absent stays absent
  }
  // Four times the head image's scale: two points' gap grows four-fold.
  const auto gap = [](const torch::Tensor& p) { return (p[0][1] - p[0][2]).norm().item<double>(); };
  EXPECT_NEAR(gap(fovea), 4.0 * gap(head), 1e-4);
}

TEST(Fovea, TrainsAndServesOnEpisodesRecordedAtItsZoomOnly) {
  const auto out = temp_dir("fovea");
  auto o = smoke_options(out);
  o.config.encoder = EncoderMode::kPretrained;
  o.config.steps = 20;
  o.config.fovea_zoom = 4.0;
  const auto r = train_on_episodes(o, {with_fovea(synthetic_episode(61), 4.0), with_fovea(synthetic_episode(62), 4.0)});
  EXPECT_LT(r.last_loss, r.first_loss);
  auto policy = NativePolicy::load(out);
  EXPECT_EQ(policy->summary().model.fovea_zoom, 4.0);
  AttentionMap map;
  const auto ep = with_fovea(synthetic_episode(61), 4.0);
  const auto chunk = policy->infer(observation_at(ep, 3), &map);
  EXPECT_EQ(chunk.actions.size(), 50u);
  EXPECT_EQ(map.tokens, 3 * 16 + 2 * (4 + 2));
  // An observation without the fovea, or episodes without it or at another zoom, are refused.
  EXPECT_THROW(policy->infer(observation_at(synthetic_episode(61), 3)), std::invalid_argument);
  const auto refused = [&](const data::Episode& e, const std::string& says) {
    try {
      train_on_episodes(o, {e});
      ADD_FAILURE() << "trained on an episode it cannot read";
    } catch (const std::invalid_argument& err) {
      EXPECT_NE(std::string(err.what()).find(says), std::string::npos) << err.what();
    }
  };
  refused(synthetic_episode(63), "has none");
  refused(with_fovea(synthetic_episode(63), 2.0), "zoom 2");
  fs::remove_all(out);
}

TEST(TrueObjects, SitAtTheLabelledObjectsWithTheirYaw) {
  // Cup, pad, one block on the table in view and one far off the table.
  const std::vector<float> row = {0.30f, 0.00f, 0.20f, 0.30f, 0.10f, 0.2f,
                                  0.25f, -0.10f, 0.04f, 0.1f, 10.0f, 10.0f, 0.04f, 0.0f};
  auto labels_row = privileged_labels(row);
  const auto labels = torch::from_blob(labels_row.data(), {1, static_cast<std::int64_t>(labels_row.size())},
                                       torch::kFloat).clone();
  const std::int64_t M = 24;
  const auto t = detail::true_objects_of(labels, 4, M);
  const auto points = detail::head_camera_points(labels);  // rows: tip, pad, blocks by world x
  ASSERT_EQ(t.peaks.xy.sizes(), (std::vector<std::int64_t>{1, 6, 2}));
  EXPECT_EQ(t.peaks.kind[4].item<std::int64_t>(), 1);
  EXPECT_EQ(t.peaks.kind[5].item<std::int64_t>(), 2);
  const std::vector<std::pair<int, int>> placed = {{0, 2}, {4, 1}, {5, 0}};  // peak, point row
  for (const auto& [peak, point] : placed) {
    EXPECT_EQ(t.peaks.heat[0][peak].item<float>(), 1.0f) << peak;
    for (int d = 0; d < 2; ++d)
      EXPECT_FLOAT_EQ(t.peaks.xy[0][peak][d].item<float>(), points[0][point][d].item<float>()) << peak;
    const auto x = points[0][point][0].item<double>(), y = points[0][point][1].item<double>();
    EXPECT_EQ(t.peaks.index[0][peak].item<std::int64_t>(),
              static_cast<std::int64_t>((y + 1) / 2 * M) * M + static_cast<std::int64_t>((x + 1) / 2 * M));
  }
  for (const int absent : {1, 2, 3}) {  // off the table, and no such block
    EXPECT_EQ(t.peaks.heat[0][absent].item<float>(), 0.0f) << absent;
    EXPECT_EQ(t.peaks.xy[0][absent].abs().max().item<float>(), 0.0f) << absent;
  }
  EXPECT_NEAR(t.yaw_under[0][0][detail::kBlockYawMap].item<float>(), std::cos(0.4), 1e-5);
  EXPECT_NEAR(t.yaw_under[0][0][detail::kBlockYawMap + 1].item<float>(), std::sin(0.4), 1e-5);
  EXPECT_NEAR(t.yaw_under[0][4][detail::kPadYawMap].item<float>(), std::cos(0.4), 1e-5);
  EXPECT_NEAR(t.yaw_under[0][4][detail::kPadYawMap + 3].item<float>(), std::sin(0.8), 1e-5);
  EXPECT_EQ(t.yaw_under[0][5].abs().max().item<float>(), 0.0f);  // the cup tip has no yaw
}

TEST(TrueObjects, PlaceTheHeadObjectTokensAndNeedTheLabels) {
  torch::manual_seed(6);
  auto c = model_preset("small");
  c.object_yaw = c.object_turn = true;
  c.true_object_positions = true;
  validate(c);
  detail::PolicyModel model(c, FusionMode::kPressureQuery, 5);
  torch::NoGradGuard ng;
  const auto px = torch::randint(0, 255, {2, c.image_size, c.image_size, 3}).to(torch::kUInt8);
  const std::vector<float> row = {0.30f, 0.00f, 0.20f, 0.30f, 0.10f, 0.2f, 0.25f, -0.10f, 0.04f, 0.1f};
  auto moved_row = row;
  moved_row[6] = 0.35f;  // the block 10 cm further out
  auto a = privileged_labels(row), b = privileged_labels(moved_row);
  const auto dim = static_cast<std::int64_t>(a.size());
  const auto labels = torch::stack({torch::from_blob(a.data(), {dim}), torch::from_blob(a.data(), {dim})}).clone();
  const auto moved = torch::stack({torch::from_blob(a.data(), {dim}), torch::from_blob(b.data(), {dim})}).clone();
  EXPECT_THROW(model->encoder->forward(px, px), std::invalid_argument);
  const auto visual = model->encoder->forward(px, px, {}, nullptr, nullptr, labels);
  const auto other = model->encoder->forward(px, px, {}, nullptr, nullptr, moved);
  const auto change = (other - visual).abs().amax({2});  // (2, L)
  const int grids = 2 * c.tokens_per_camera();
  EXPECT_LT(change.narrow(1, 0, grids).max().item<double>(), 1e-6);  // the images' tokens are the images'
  EXPECT_LT(change[0].max().item<double>(), 1e-6);                     // the unchanged scene
  EXPECT_GT(change[1][grids].item<double>(), 1e-3);                    // the moved block's token
  nlohmann::json j = c;
  EXPECT_TRUE(j.get<ModelConfig>().true_object_positions);
  j.erase("true_object_positions");
  EXPECT_FALSE(j.get<ModelConfig>().true_object_positions);  // checkpoints from before read back without
  auto bad = c;
  bad.fovea_zoom = 4.0;
  EXPECT_THROW(validate(bad), std::invalid_argument);
  bad = c;
  bad.object_tokens = 0, bad.object_yaw = bad.object_turn = false;
  EXPECT_THROW(validate(bad), std::invalid_argument);
}

// A diagnostic checkpoint refuses an observation without ground truth (a real
// arm), saying that it runs in simulation only.
void expect_simulation_only(NativePolicy& policy, robot::Observation obs) {
  obs.ground_truth.clear();
  try {
    policy.infer(obs);
    ADD_FAILURE() << "served without ground truth";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("simulation only"), std::string::npos) << e.what();
  }
}

TEST(TrueObjects, TrainAndServeInSimulationOnly) {
  const auto out = temp_dir("true_objects");
  auto o = smoke_options(out);
  o.config.encoder = EncoderMode::kPretrained;
  o.config.steps = 20;
  o.config.true_object_positions = true;
  const auto r = train_on_episodes(o, {synthetic_episode(64), synthetic_episode(65)});
  EXPECT_LT(r.last_loss, r.first_loss);
  auto policy = NativePolicy::load(out);
  EXPECT_TRUE(policy->summary().model.true_object_positions);
  const auto ep = synthetic_episode(64);
  auto obs = observation_at(ep, 3);
  ASSERT_FALSE(obs.ground_truth.empty());  // recorded episodes carry it, as the simulator does
  EXPECT_EQ(policy->infer(obs).actions.size(), 50u);
  expect_simulation_only(*policy, obs);
  fs::remove_all(out);
}

TEST(TrueObjectOffsets, SayWhereThePadAndBlocksAreFromTheCupTip) {
  std::vector<float> labels(kPrivilegedLabelDim, std::nanf(""));
  labels[0] = 0.3f, labels[1] = 0.0f, labels[2] = 0.1f;  // cup tip
  labels[3] = 0.3f, labels[4] = 0.1f;                     // pad
  labels[9] = 0.4f, labels[10] = -0.1f, labels[11] = 0.04f;  // block 0
  const auto o = true_object_offsets(labels);
  EXPECT_NEAR(o[0], 0.0, 1e-5);
  EXPECT_NEAR(o[1], 1.0, 1e-5);  // 100 mm is 1
  EXPECT_NEAR(o[2], std::atan2(0.1, 0.3), 1e-5);
  EXPECT_NEAR(o[3], (std::hypot(0.3, 0.1) - 0.3) / 0.1, 1e-5);
  EXPECT_EQ(o[4], 1.0f);  // block 0 present
  EXPECT_NEAR(o[5], 1.0, 1e-5);
  EXPECT_NEAR(o[6], -1.0, 1e-5);
  EXPECT_NEAR(o[7], -0.6, 1e-5);
  EXPECT_NEAR(o[8], std::atan2(-0.1, 0.4), 1e-5);
  EXPECT_NEAR(o[9], (std::hypot(0.4, -0.1) - 0.3) / 0.1, 1e-5);
  for (int k = 10; k < kObjectOffsetDim; ++k) EXPECT_EQ(o[static_cast<std::size_t>(k)], 0.0f) << k;  // absent
  // Moving block 0 changes its values only; the turn wraps across +-pi.
  auto moved = labels;
  moved[9] = -0.4f, moved[10] = -0.01f;
  const auto m = true_object_offsets(moved);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(m[static_cast<std::size_t>(k)], o[static_cast<std::size_t>(k)]);
  EXPECT_NEAR(m[8], std::atan2(-0.01, -0.4), 1e-5);
  EXPECT_THROW(true_object_offsets(std::vector<float>(5, 0.0f)), std::invalid_argument);
  labels[3] = std::nanf("");
  EXPECT_THROW(true_object_offsets(labels), std::invalid_argument);
}

TEST(TrueObjectOffsets, WidenTheStateTokenAndNeedTheLabels) {
  auto c = model_preset("tiny");
  c.true_object_offsets = true;
  ASSERT_EQ(c.state_width(), kStateDim + kObjectOffsetDim);
  const auto labels = privileged_labels(synthetic_episode(64).privileged_state.at(0));
  const std::array<float, kStateDim> normalised{};
  const JointVector q{};
  const auto row = state_token_input(normalised, q, c, labels);
  ASSERT_EQ(static_cast<int>(row.size()), c.state_width());
  EXPECT_EQ(row[kStateDim + 1], true_object_offsets(labels)[1]);
  EXPECT_THROW(state_token_input(normalised, q, c, {}), std::invalid_argument);
  nlohmann::json j = c;
  EXPECT_TRUE(j.get<ModelConfig>().true_object_offsets);
  j.erase("true_object_offsets");  // checkpoints from before read back without
  EXPECT_FALSE(j.get<ModelConfig>().true_object_offsets);
}

// A diagnostic that puts the simulator's ground truth in the state token,
// trained for 20 steps with it on (`on` sets it), serves only with ground
// truth, and reads it: moving the pad in the ground truth moves the chunk.
void expect_ground_truth_in_the_state_reaches_the_model(const char* name, const std::function<void(TrainConfig&)>& on,
                                                        bool ModelConfig::*flag) {
  const auto out = temp_dir(name);
  auto o = smoke_options(out);
  o.config.steps = 20;
  on(o.config);
  const auto r = train_on_episodes(o, {synthetic_episode(64), synthetic_episode(65)});
  EXPECT_LT(r.last_loss, r.first_loss);
  NativePolicy::Options deterministic;
  deterministic.noise_scale = 0.0;  // the same chunk for the same observation
  auto policy = NativePolicy::load(out, deterministic);
  EXPECT_TRUE(policy->summary().model.*flag);
  auto obs = observation_at(synthetic_episode(64), 3);
  const auto served = policy->infer(obs);
  ASSERT_EQ(served.actions.size(), 50u);
  EXPECT_EQ(policy->infer(obs).actions[10].q_target, served.actions[10].q_target);
  auto moved = obs;
  moved.ground_truth[3] += 0.05f;
  EXPECT_NE(policy->infer(moved).actions[10].q_target, served.actions[10].q_target);
  expect_simulation_only(*policy, obs);
  fs::remove_all(out);
}

TEST(TrueObjectOffsets, TrainAndServeInSimulationOnly) {
  expect_ground_truth_in_the_state_reaches_the_model(
      "true_offsets", [](TrainConfig& c) { c.true_object_offsets = true; }, &ModelConfig::true_object_offsets);
}

TEST(TrueGoalSlots, SayWhereEachSlotIsFromTheCupTipAndWhichAreFilled) {
  // P4 (four blocks): the pad at (0.3, 0.1), its long side along x.
  const float z0 = static_cast<float>(sim::kPadThicknessM + sim::kBlockEdgeM / 2);
  const float edge = static_cast<float>(sim::kBlockEdgeM);
  std::vector<float> row = {0.34f, 0.1f, 0.2f, 0.3f, 0.1f, 0.0f};  // cup tip, pad x y yaw
  const auto add_block = [&](float x, float y, float z) { row.insert(row.end(), {x, y, z, 0.0f}); };
  add_block(0.263f, 0.1f, z0);                 // in the first slot, 3 mm off its centre
  add_block(0.34f, 0.1f, z0 + 0.008f);         // carried over the second at the expert's 8 mm hover
  add_block(0.2f, -0.2f, 0.04f);               // on the table
  add_block(0.4f, -0.2f, 0.04f);
  const auto g = true_goal_slots(row);
  const auto slot = [&](int s, int k) { return g[static_cast<std::size_t>(5 * s + k)]; };
  for (int s = 0; s < 4; ++s) EXPECT_EQ(slot(s, 0), 1.0f) << s;
  EXPECT_EQ(slot(0, 1), 1.0f);  // filled
  EXPECT_EQ(slot(1, 1), 0.0f);  // hovered over, not filled
  EXPECT_EQ(slot(2, 1), 0.0f);
  EXPECT_NEAR(slot(0, 2), -0.8, 1e-5);  // 80 mm is 0.8: the pad's -x end, 40 mm from its centre
  EXPECT_NEAR(slot(0, 3), 0.0, 1e-5);
  EXPECT_NEAR(slot(0, 4), (z0 - 0.2f) / 0.1f, 1e-5);
  EXPECT_NEAR(slot(1, 2), 0.0, 1e-5);
  // The slot on a block sits on the block actually there, not the nominal slot.
  EXPECT_NEAR(slot(2, 2), -0.77, 1e-5);
  EXPECT_NEAR(slot(2, 4), (z0 + edge - 0.2f) / 0.1f, 1e-5);
  EXPECT_NEAR(slot(3, 2), 0.0, 1e-5);  // nothing fills its support yet: the nominal slot
  // Set down 25 mm off, the first block no longer fills its slot, and the slot
  // on it still sits on it.
  auto off = row;
  off[6] = 0.285f;
  const auto o = true_goal_slots(off);
  EXPECT_EQ(o[1], 0.0f);
  EXPECT_NEAR(o[10 + 2], -0.55, 1e-5);
  // The set-down fills it: the block within 5 mm of the slot's height.
  auto set_down = row;
  set_down[6 + 4 + 2] = z0 + 0.004f;
  EXPECT_EQ(true_goal_slots(set_down)[5 + 1], 1.0f);
  // The recorded yaw, half a turn on: the same pad, the first slot at the other end.
  auto turned = row;
  turned[5] = static_cast<float>(std::numbers::pi);
  EXPECT_NEAR(true_goal_slots(turned)[2], 0.0, 1e-5);
  // P1 (one block): one slot at the pad's centre, the others absent.
  const std::vector<float> p1 = {0.3f, 0.0f, 0.2f, 0.3f, 0.1f, 0.5f, 0.4f, -0.1f, 0.04f, 0.0f};
  const auto one = true_goal_slots(p1);
  EXPECT_NEAR(one[3], 1.0, 1e-5);
  for (int k = 5; k < kGoalSlotDim; ++k) EXPECT_EQ(one[static_cast<std::size_t>(k)], 0.0f) << k;
  EXPECT_THROW(true_goal_slots(std::vector<float>(6 + 4 * 3, 0.0f)), std::invalid_argument);  // three blocks
  auto lost = p1;
  lost[3] = std::nanf("");
  EXPECT_THROW(true_goal_slots(lost), std::invalid_argument);
}

TEST(TrueGoalSlots, WidenTheStateTokenTrainAndServeInSimulationOnly) {
  auto c = model_preset("tiny");
  c.true_goal_slots = true;
  ASSERT_EQ(c.state_width(), kStateDim + kGoalSlotDim);
  const auto ep = synthetic_episode(64);
  const auto slots = true_goal_slots(ep.privileged_state.at(0));
  const std::vector<float> goal(slots.begin(), slots.end());
  const std::array<float, kStateDim> normalised{};
  const auto row = state_token_input(normalised, JointVector{}, c, {}, goal);
  ASSERT_EQ(static_cast<int>(row.size()), c.state_width());
  EXPECT_EQ(row[kStateDim + 3], goal[3]);
  EXPECT_THROW(state_token_input(normalised, JointVector{}, c, {}), std::invalid_argument);
  nlohmann::json j = c;
  EXPECT_TRUE(j.get<ModelConfig>().true_goal_slots);
  j.erase("true_goal_slots");  // checkpoints from before read back without
  EXPECT_FALSE(j.get<ModelConfig>().true_goal_slots);

  expect_ground_truth_in_the_state_reaches_the_model(
      "true_goal_slots", [](TrainConfig& t) { t.true_goal_slots = true; }, &ModelConfig::true_goal_slots);
}

TEST(Training, ReadsHdf5EpisodesFromAFolderAndFiltersByTask) {
  const auto data_dir = temp_dir("data"), out = temp_dir("fromfiles");
  auto p1 = synthetic_episode(71), p2 = synthetic_episode(72);
  p2.meta.task = "P2";
  data::write_episode(data_dir / "episode_0.h5", p1);
  data::write_episode(data_dir / "episode_1.h5", p2);
  // A raw disassembly (reverse direction, eq. 8 not applied) is never trained on.
  auto raw = synthetic_episode(73);
  raw.meta.task = "P2";
  raw.meta.direction = data::Direction::kReverse;
  raw.meta.reversed = false;
  data::write_episode(data_dir / "raw" / "episode_1.h5", raw);
  auto o = smoke_options(out);
  o.data_dir = data_dir;
  o.config.steps = 3;
  o.config.task = "P2";
  const auto r = train(o);
  EXPECT_EQ(r.samples, 20u);  // one 40-frame episode at stride 2
  EXPECT_EQ(read_checkpoint_summary(out).tasks, std::vector<std::string>{"P2"});
  o.config.task = "P4";
  EXPECT_THROW(train(o), std::invalid_argument);
  fs::remove_all(data_dir);
  fs::remove_all(out);
}

// A mixture's second link to one file trains on its samples twice and caches
// the frozen encoder's tokens for its frames once.
TEST(Training, ARepeatedLinkSharesItsFramesCachedTokens) {
  const auto data_dir = temp_dir("linked"), out = temp_dir("linked-out");
  data::write_episode(data_dir / "episode_0.h5", synthetic_episode(71));
  auto o = smoke_options(out);
  o.data_dir = data_dir;
  o.config.encoder = EncoderMode::kPretrained;
  o.config.steps = 2;
  const auto once = train(o);
  ASSERT_GT(once.token_frames, 0u);
  EXPECT_LE(once.token_frames, once.samples);
  fs::remove_all(out);
  fs::create_symlink(data_dir / "episode_0.h5", data_dir / "episode_0_again.h5");
  const auto twice = train(o);
  EXPECT_EQ(twice.samples, 2 * once.samples);
  EXPECT_EQ(twice.token_frames, once.token_frames);
  fs::remove_all(data_dir);
  fs::remove_all(out);
}

TEST(Training, EmaWeightsAreSavedAndServedWhenAsked) {
  const auto out = temp_dir("ema");
  auto o = smoke_options(out);
  o.config.steps = 10;
  o.config.ema_decay = 0.9;
  (void)train_on_episodes(o, {synthetic_episode(81)});
  auto with_ema = NativePolicy::load(out, {.threads = 1, .seed = 2, .use_ema = true});
  auto raw = NativePolicy::load(out, {.threads = 1, .seed = 2, .use_ema = false});
  EXPECT_TRUE(with_ema->summary().ema);
  const auto obs = observation_at(synthetic_episode(81), 5);
  EXPECT_NE(with_ema->infer(obs).actions[0].q_target, raw->infer(obs).actions[0].q_target);
  fs::remove_all(out);
}

TEST(Inference, StaleOrUnknownPressureNeverReadsAsHeld) {
  const auto out = temp_dir("stale");
  auto o = smoke_options(out);
  o.config.steps = 2;
  (void)train_on_episodes(o, {synthetic_episode(61)});
  auto policy = NativePolicy::load(out, {.threads = 1, .seed = 1});
  const auto ep = synthetic_episode(61);
  auto held = observation_at(ep, 30);  // sealed
  auto stale = held;
  stale.contact.age_s = 5.0;
  auto open = held;
  open.contact.regime = ContactRegime::kOpen;
  const auto a = policy->infer(stale);
  policy->reset();
  const auto b = policy->infer(open);
  policy->reset();
  const auto c = policy->infer(held);
  EXPECT_EQ(a.actions[0].q_target, b.actions[0].q_target);  // stale == not held
  EXPECT_NE(a.actions[0].q_target, c.actions[0].q_target);
  fs::remove_all(out);
}

}  // namespace
}  // namespace clap::policy
