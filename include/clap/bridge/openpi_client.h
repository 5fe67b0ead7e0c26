// bridge::OpenPiClient: policy::Policy against an openpi policy server
// (Physical-Intelligence/openpi, scripts/serve_policy.py) serving pi0 / pi0.5.
//
// Protocol (openpi's websocket_policy_server.py / websocket_client_policy.py):
//   connect ws://host:port/  ->  server sends msgpack'd metadata (a map)
//   per request: client sends one msgpack'd observation map, server answers a
//   map with "actions" (H x D ndarray) and timing fields ("policy_timing",
//   "server_timing"); on an exception the server sends the traceback as a
//   TEXT frame and closes with 1011. `GET /healthz` answers 200 "OK".
// Arrays use openpi-client's msgpack-numpy convention (ndarray.h).
//
// Observation mapping (the LIBERO example's keys, configurable):
//   "observation/image"        uint8 [S, S, 3], third-person camera resized to S = 224
//   "observation/wrist_image"  uint8 [S, S, 3], wrist camera (a missing camera is zeros)
//   "observation/state"        float32 [7] = [q (rad), u_t] (eq. 2, the configured semantics)
//   "prompt"                   the instruction (or the configured prompt)
// Action mapping: each row a = [6 joint values, relaxed suction a~, ...(padding)];
//   absolute: q_target = a[0:6];  delta: q_target = q_t + a[0:6] (every row
//   relative to the observed q_t, openpi's DeltaActions/AbsoluteActions);
//   suction code = 1 + 1[a~ >= 1/2] (eq. 7).
//
// Errors throw OpenPiError: a dead server names the address, a server
// traceback is carried in the message, a malformed reply names the field.
// After a dropped connection the next infer() reconnects once.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "clap/bridge/msgpack.h"
#include "clap/policy/policy.h"

namespace clap::bridge {

class WebSocket;

struct OpenPiError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class ActionConvention { kAbsolute, kDelta };
ActionConvention action_convention_from_string(const std::string& s);  // "absolute" | "delta"; throws

struct OpenPiConfig {
  std::string host = "127.0.0.1";
  std::uint16_t port = 8000;                 // serve_policy.py's default
  double connect_timeout_s = 5.0;            // TCP connect, handshake and metadata
  double timeout_s = 120.0;                  // per reply: a server's first inference JIT-compiles
  int image_size = 224;                      // pi0 / pi0.5 input resolution (FACTS §4)
  policy::StateSemantics semantics = policy::StateSemantics::kPressure;  // u_t of eq. (2)
  ActionConvention convention = ActionConvention::kAbsolute;
  int suction_dim = 6;                       // column of the relaxed suction scalar (the 7th)
  std::string prompt;                        // non-empty: sent instead of the observation's instruction
  std::string image_key = "observation/image";
  std::string wrist_image_key = "observation/wrist_image";
  std::string state_key = "observation/state";
  std::string prompt_key = "prompt";
  std::string name = "pi05-openpi";
  void validate() const;                     // throws std::invalid_argument naming the field
  std::string address() const;               // "ws://host:port/"
};

// The request map for one observation (exposed for tests and tools).
Value build_request(const robot::Observation& obs, const OpenPiConfig& cfg);
// The chunk from a reply map; throws OpenPiError naming a missing or bad field.
policy::ActionChunk parse_actions(const Value& reply, const robot::Observation& obs, const OpenPiConfig& cfg);
// Nearest-neighbour-free bilinear resize to size x size RGB; an empty image gives zeros.
robot::Image resize_rgb(const robot::Image& in, int size);
// A readable JSON rendering of a msgpack value (arrays summarised as dtype + shape).
std::string to_json_text(const Value& v, int indent = 2);

class OpenPiClient final : public policy::Policy {
 public:
  // Connects and reads the metadata; throws OpenPiError naming the address.
  explicit OpenPiClient(OpenPiConfig cfg);
  ~OpenPiClient() override;

  policy::PolicyInfo info() const override;
  policy::ActionChunk infer(const robot::Observation& observation) override;

  const Value& metadata() const { return metadata_; }
  // The last reply's "server_timing" / "policy_timing" maps (nil before any).
  const Value& last_server_timing() const { return server_timing_; }
  const Value& last_policy_timing() const { return policy_timing_; }
  int reconnects() const { return reconnects_; }

 private:
  void connect();
  Value round_trip(const Bytes& request);
  OpenPiConfig cfg_;
  std::unique_ptr<WebSocket> ws_;
  Value metadata_, server_timing_, policy_timing_;
  int reconnects_ = 0;
};

// GET /healthz: true when the server answers 200. Throws OpenPiError naming
// the address when nothing answers.
bool openpi_healthy(const std::string& host, std::uint16_t port, double timeout_s = 5.0);

}  // namespace clap::bridge
