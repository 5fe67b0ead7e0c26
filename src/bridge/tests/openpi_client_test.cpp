// OpenPiClient against the C++ fake openpi server on loopback: metadata, the request
// layout (keys, dtypes, shapes, eq. 2's u_t), actions of several dtypes back to
// absolute / delta joint targets and eq. 7 codes, traceback errors, reconnects,
// and a dead server named by its address.
#include <gtest/gtest.h>

#include "clap/bridge/ndarray.h"
#include "clap/bridge/openpi_client.h"
#include "clap/bridge/fake_openpi_server.h"

using namespace clap;
using namespace clap::bridge;

namespace {

robot::Observation sample_observation() {
  robot::Observation o;
  o.q = {0.1, 1.0, -1.0, 0.2, -0.3, 0.4};
  o.contact.regime = ContactRegime::kSealed;  // h_t = 1 => u_t = 0 under pressure semantics
  o.suction_command = SuctionCode::kRelease;  // u_t = 1 under command semantics
  o.instruction = "stack the blocks";
  o.third_person.width = 64;
  o.third_person.height = 48;
  o.third_person.rgb.assign(64 * 48 * 3, 200);
  return o;  // no wrist image: sent as zeros
}

OpenPiConfig config_for(const FakeOpenPiServer& s) {
  OpenPiConfig c;
  c.port = s.port();
  c.timeout_s = 5.0;
  return c;
}

}  // namespace

TEST(OpenPiClient, MetadataAndRequestLayout) {
  FakeOpenPiServer server({});
  OpenPiClient client(config_for(server));
  EXPECT_EQ(client.metadata().at("server").as_str(), "clap-fake-openpi");
  EXPECT_EQ(client.info().chunk_size, 50);
  EXPECT_EQ(to_doubles(ndarray_from(client.metadata().at("norm"))), (std::vector<double>{0.5, 1.5}));
  auto obs = sample_observation();
  client.infer(obs);
  const Value req = server.last_request();
  const NdArray img = ndarray_from(req.at("observation/image"));
  EXPECT_EQ(img.dtype, "|u1");
  EXPECT_EQ(img.shape, (std::vector<std::int64_t>{224, 224, 3}));
  EXPECT_EQ(img.data[224 * 224 * 3 / 2], 200);  // resized, uniform image stays uniform
  const NdArray wrist = ndarray_from(req.at("observation/wrist_image"));
  EXPECT_EQ(wrist.data[1000], 0);
  const NdArray state = ndarray_from(req.at("observation/state"));
  EXPECT_EQ(state.dtype, "<f4");
  const auto s = to_doubles(state);
  ASSERT_EQ(s.size(), 7u);
  EXPECT_FLOAT_EQ(s[0], 0.1f);
  EXPECT_EQ(s[6], 0.0);  // eq. (2): sealed => u_t = 1 - h_t = 0
  EXPECT_EQ(req.at("prompt").as_str(), "stack the blocks");
}

TEST(OpenPiClient, CommandSemanticsAndPromptOverride) {
  FakeOpenPiServer server({});
  auto cfg = config_for(server);
  cfg.semantics = policy::StateSemantics::kCommand;
  cfg.prompt = "pick";
  OpenPiClient client(cfg);
  client.infer(sample_observation());
  const auto s = to_doubles(ndarray_from(server.last_request().at("observation/state")));
  EXPECT_EQ(s[6], 1.0);  // release command => u_t = 1
  EXPECT_EQ(server.last_request().at("prompt").as_str(), "pick");
}

TEST(OpenPiClient, ActionsOfEachDtypeBecomeAbsoluteTargetsAndCodes) {
  for (const std::string dtype : {"<f4", "<f8", ">f8", "<f2"}) {
    FakeServerOptions o;
    o.dtype = dtype;
    FakeOpenPiServer server(o);
    OpenPiClient client(config_for(server));
    const auto obs = sample_observation();
    const auto chunk = client.infer(obs);
    ASSERT_EQ(chunk.actions.size(), 50u) << dtype;
    const double tol = dtype == "<f2" ? 2e-3 : 1e-6;
    for (int k : {0, 24, 25, 49}) {
      for (int j = 0; j < kNumArmJoints; ++j)
        EXPECT_NEAR(chunk.actions[k].q_target[j], static_cast<float>(obs.q[j]) + 0.01 * (k + 1), tol) << dtype;
      // eq. (7): 0.8 >= 1/2 => suck (2); 0.2 => release (1)
      EXPECT_EQ(chunk.actions[k].suction, k < 25 ? SuctionCode::kSuck : SuctionCode::kRelease) << dtype;
    }
    EXPECT_GT(chunk.inference_ms, 0.0);
    EXPECT_EQ(client.last_server_timing().at("infer_ms").as_double(), 1.25);
  }
}

TEST(OpenPiClient, DeltaConventionAddsTheObservedJoints) {
  FakeServerOptions o;
  o.fragment = 512;     // the reply arrives in many frames
  o.ping_first = true;  // and after a ping
  FakeOpenPiServer server(o);
  auto cfg = config_for(server);
  cfg.convention = ActionConvention::kDelta;
  OpenPiClient client(cfg);
  const auto obs = sample_observation();
  const auto chunk = client.infer(obs);
  // Server rows are state + 0.01 (k+1); as deltas they add to q once more.
  EXPECT_NEAR(chunk.actions[0].q_target[1], obs.q[1] + (static_cast<float>(obs.q[1]) + 0.01), 1e-6);
}

TEST(OpenPiClient, TracebackBecomesAClearErrorThenReconnects) {
  FakeOpenPiServer server({});
  OpenPiClient client(config_for(server));
  FakeServerOptions bad;
  bad.error_mode = true;
  server.set_options(bad);
  try {
    client.infer(sample_observation());
    FAIL();
  } catch (const OpenPiError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("ValueError: test failure"), std::string::npos) << m;
    EXPECT_NE(m.find("ws://127.0.0.1:" + std::to_string(server.port())), std::string::npos) << m;
  }
  server.set_options({});
  const auto chunk = client.infer(sample_observation());
  EXPECT_EQ(chunk.actions.size(), 50u);
  EXPECT_EQ(client.reconnects(), 1);
  EXPECT_EQ(server.connections(), 2);
}

TEST(OpenPiClient, RequestWithoutStateIsAnsweredWithATraceback) {
  FakeOpenPiServer server({});
  auto cfg = config_for(server);
  cfg.state_key = "observation/joints";  // the server looks for observation/state
  OpenPiClient client(cfg);
  try {
    client.infer(sample_observation());
    FAIL();
  } catch (const OpenPiError& e) {
    EXPECT_NE(std::string(e.what()).find("missing key 'observation/state'"), std::string::npos) << e.what();
  }
  FakeServerOptions bad;
  bad.dtype = "<i4";
  EXPECT_THROW(server.set_options(bad), std::invalid_argument);
}

TEST(OpenPiClient, StuckServerTimesOutNamingTheAddress) {
  FakeServerOptions slow;
  slow.reply_delay_s = 0.5;
  FakeOpenPiServer server(slow);
  auto cfg = config_for(server);
  cfg.timeout_s = 0.1;
  OpenPiClient client(cfg);
  try {
    client.infer(sample_observation());
    FAIL();
  } catch (const OpenPiError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("timed out"), std::string::npos) << m;
    EXPECT_NE(m.find("ws://127.0.0.1:" + std::to_string(server.port())), std::string::npos) << m;
  }
}

TEST(OpenPiClient, DroppedConnectionIsReconnectedOnce) {
  FakeOpenPiServer server({});
  OpenPiClient client(config_for(server));
  client.infer(sample_observation());
  server.drop_clients();
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  EXPECT_EQ(client.infer(sample_observation()).actions.size(), 50u);
  EXPECT_EQ(server.connections(), 2);
}

TEST(OpenPiClient, DeadServerNamesTheAddress) {
  OpenPiConfig cfg;
  cfg.port = 1;
  cfg.connect_timeout_s = 1.0;
  try {
    OpenPiClient client(cfg);
    FAIL();
  } catch (const OpenPiError& e) {
    EXPECT_NE(std::string(e.what()).find("ws://127.0.0.1:1/"), std::string::npos) << e.what();
  }
  EXPECT_THROW(openpi_healthy("127.0.0.1", 1, 1.0), OpenPiError);
}

TEST(OpenPiClient, HealthCheckAndMalformedReplies) {
  FakeOpenPiServer server({});
  EXPECT_TRUE(openpi_healthy("127.0.0.1", server.port()));
  const auto obs = sample_observation();
  OpenPiConfig cfg;
  EXPECT_THROW(parse_actions(Value(1), obs, cfg), OpenPiError);
  Map no_actions;
  no_actions.emplace_back(Value("x"), Value(1));
  EXPECT_THROW(parse_actions(Value(no_actions), obs, cfg), OpenPiError);
  Map narrow;
  narrow.emplace_back(Value("actions"), to_value(make_f32({2, 3}, std::vector<float>(6, 0.f))));
  try {
    parse_actions(Value(narrow), obs, cfg);
    FAIL();
  } catch (const OpenPiError& e) {
    EXPECT_NE(std::string(e.what()).find("H x D"), std::string::npos);
  }
}

TEST(OpenPiClient, ResizeIsBilinear) {
  robot::Image in;
  in.width = 2;
  in.height = 1;
  in.rgb = {0, 0, 0, 200, 100, 50};
  const auto out = resize_rgb(in, 4);
  EXPECT_EQ(out.rgb[0], 0);                      // left edge clamps to the first pixel
  EXPECT_EQ(out.rgb[(1 * 4 + 1) * 3], 50);       // x = 1: 0.25 of the way => 50
  EXPECT_EQ(out.rgb[(0 * 4 + 3) * 3 + 1], 100);  // right edge = the last pixel
}
