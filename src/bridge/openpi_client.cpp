// OpenPiClient: observation -> msgpack-numpy request -> websocket -> reply ->
// ActionChunk. The protocol and the mappings are documented in the header.
#include "clap/bridge/openpi_client.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>

#include "clap/bridge/ndarray.h"
#include "clap/bridge/websocket.h"
#include "clap/policy/config.h"

namespace clap::bridge {

ActionConvention action_convention_from_string(const std::string& s) {
  if (s == "absolute") return ActionConvention::kAbsolute;
  if (s == "delta") return ActionConvention::kDelta;
  throw std::invalid_argument("unknown action convention '" + s + "' (absolute or delta)");
}

void OpenPiConfig::validate() const {
  auto bad = [](const std::string& m) { throw std::invalid_argument("OpenPiConfig: " + m); };
  if (host.empty()) bad("host is empty");
  if (port == 0) bad("port must be set (serve_policy.py listens on 8000)");
  if (!(timeout_s > 0)) bad("timeout_s must be > 0");
  if (!(connect_timeout_s > 0)) bad("connect_timeout_s must be > 0");
  if (image_size < 8 || image_size > 4096) bad("image_size must be in [8, 4096]");
  if (suction_dim < kNumArmJoints) bad("suction_dim must come after the 6 joint columns");
}

std::string OpenPiConfig::address() const { return "ws://" + host + ":" + std::to_string(port) + "/"; }

robot::Image resize_rgb(const robot::Image& in, int size) {
  robot::Image out;
  out.width = out.height = size;
  out.rgb.assign(static_cast<std::size_t>(size) * size * 3, 0);
  if (in.empty() || in.width <= 0 || in.height <= 0) return out;
  if (in.width == size && in.height == size) {
    out.rgb = in.rgb;
    return out;
  }
  // Bilinear with pixel centres aligned (as PIL / cv2 INTER_LINEAR).
  const double sx = static_cast<double>(in.width) / size, sy = static_cast<double>(in.height) / size;
  for (int y = 0; y < size; ++y) {
    const double fy = std::clamp((y + 0.5) * sy - 0.5, 0.0, in.height - 1.0);
    const int y0 = static_cast<int>(fy), y1 = std::min(y0 + 1, in.height - 1);
    const double wy = fy - y0;
    for (int x = 0; x < size; ++x) {
      const double fx = std::clamp((x + 0.5) * sx - 0.5, 0.0, in.width - 1.0);
      const int x0 = static_cast<int>(fx), x1 = std::min(x0 + 1, in.width - 1);
      const double wx = fx - x0;
      for (int c = 0; c < 3; ++c) {
        auto px = [&](int xx, int yy) { return in.rgb[(static_cast<std::size_t>(yy) * in.width + xx) * 3 + c]; };
        const double v = (1 - wy) * ((1 - wx) * px(x0, y0) + wx * px(x1, y0)) + wy * ((1 - wx) * px(x0, y1) + wx * px(x1, y1));
        out.rgb[(static_cast<std::size_t>(y) * size + x) * 3 + c] = static_cast<std::uint8_t>(std::lround(v));
      }
    }
  }
  return out;
}

Value build_request(const robot::Observation& obs, const OpenPiConfig& cfg) {
  const int s = cfg.image_size;
  auto image = [&](const robot::Image& im) { return to_value(make_u8({s, s, 3}, resize_rgb(im, s).rgb)); };
  std::vector<float> state(kNumArmJoints + 1);
  for (int j = 0; j < kNumArmJoints; ++j) state[j] = static_cast<float>(obs.q[j]);
  state[kNumArmJoints] = static_cast<float>(policy::state_suction_field(obs, cfg.semantics));  // eq. (2)
  Map m;
  m.emplace_back(Value(cfg.image_key), image(obs.third_person));
  m.emplace_back(Value(cfg.wrist_image_key), image(obs.wrist));
  m.emplace_back(Value(cfg.state_key), to_value(make_f32({kNumArmJoints + 1}, state)));
  m.emplace_back(Value(cfg.prompt_key), Value(cfg.prompt.empty() ? obs.instruction : cfg.prompt));
  return Value(std::move(m));
}

policy::ActionChunk parse_actions(const Value& reply, const robot::Observation& obs, const OpenPiConfig& cfg) {
  if (!reply.is_map()) throw OpenPiError("openpi reply is a " + std::string(reply.kind()) + ", not a map");
  const Value* actions = reply.find("actions");
  if (!actions) throw OpenPiError("openpi reply has no \"actions\" field");
  NdArray a;
  try {
    a = ndarray_from(*actions);
  } catch (const MsgpackError& e) {
    throw OpenPiError(std::string("openpi \"actions\": ") + e.what());
  }
  if (a.shape.size() != 2 || a.shape[1] <= cfg.suction_dim)
    throw OpenPiError("openpi \"actions\" must be H x D with D > " + std::to_string(cfg.suction_dim) +
                      " (6 joints + suction), got shape of rank " + std::to_string(a.shape.size()) +
                      (a.shape.size() == 2 ? " and D = " + std::to_string(a.shape[1]) : ""));
  const auto v = to_doubles(a);
  const auto h = static_cast<std::size_t>(a.shape[0]), d = static_cast<std::size_t>(a.shape[1]);
  policy::ActionChunk chunk;
  chunk.actions.resize(h);
  for (std::size_t k = 0; k < h; ++k) {
    const double* row = v.data() + k * d;
    auto& act = chunk.actions[k];
    for (int j = 0; j < kNumArmJoints; ++j)
      act.q_target[j] = cfg.convention == ActionConvention::kDelta ? obs.q[j] + row[j] : row[j];
    act.suction = policy::suction_code_from_scalar(row[cfg.suction_dim]);  // eq. (7)
  }
  return chunk;
}

namespace {
nlohmann::json to_json(const Value& v) {
  if (is_ndarray(v)) {
    try {
      NdArray a = ndarray_from(v);
      return {{"ndarray", a.dtype}, {"shape", a.shape}};
    } catch (const MsgpackError&) {
      return "<bad ndarray>";
    }
  }
  if (is_npgeneric(v)) {
    const Value* d = v.find("data");
    return d ? to_json(*d) : nlohmann::json(nullptr);
  }
  if (v.is_nil()) return nullptr;
  if (v.is_bool()) return v.as_bool();
  if (auto* i = std::get_if<std::int64_t>(&v.storage())) return *i;
  if (auto* u = std::get_if<std::uint64_t>(&v.storage())) return *u;
  if (v.is_float()) return v.as_double();
  if (v.is_str()) return v.as_str();
  if (v.is_bin()) return "<" + std::to_string(v.as_bin().size()) + " bytes>";
  if (v.is_array()) {
    auto j = nlohmann::json::array();
    for (const auto& e : v.as_array()) j.push_back(to_json(e));
    return j;
  }
  auto j = nlohmann::json::object();
  for (const auto& [k, e] : v.as_map())
    j[(k.is_str() || k.is_bin()) ? std::string(k.text_or_bytes()) : to_json(k).dump()] = to_json(e);
  return j;
}
}  // namespace

std::string to_json_text(const Value& v, int indent) { return to_json(v).dump(indent); }

OpenPiClient::OpenPiClient(OpenPiConfig cfg) : cfg_(std::move(cfg)) {
  cfg_.validate();
  connect();
}

OpenPiClient::~OpenPiClient() {
  if (ws_) ws_->close();
}

void OpenPiClient::connect() {
  ws_.reset();
  try {
    auto ws = WebSocket::connect(cfg_.host, cfg_.port, "/", cfg_.connect_timeout_s);
    Message first = ws->receive();  // openpi sends its metadata at once
    ws->set_timeout(cfg_.timeout_s);
    if (first.type == Opcode::kText)
      throw OpenPiError("openpi server at " + cfg_.address() + " sent an error instead of metadata:\n" + first.text());
    metadata_ = unpack(first.payload);
    ws_ = std::move(ws);
  } catch (const WebSocketError& e) {
    throw OpenPiError("openpi server at " + cfg_.address() + " unreachable: " + e.what());
  } catch (const MsgpackError& e) {
    throw OpenPiError("openpi server at " + cfg_.address() + " sent unreadable metadata: " + e.what());
  }
}

policy::PolicyInfo OpenPiClient::info() const {
  policy::PolicyInfo i;
  i.name = cfg_.name;
  i.semantics = cfg_.semantics;
  // The server's action horizon when its metadata names one (pi0: 50).
  if (const Value* h = metadata_.find("action_horizon"); h && h->is_int()) i.chunk_size = static_cast<int>(h->as_int());
  return i;
}

Value OpenPiClient::round_trip(const Bytes& request) {
  ws_->send_binary(request);
  Message reply = ws_->receive();
  if (reply.type == Opcode::kText) {
    ws_.reset();  // the server closes after a traceback
    throw OpenPiError("openpi server at " + cfg_.address() + " failed during inference:\n" + reply.text());
  }
  try {
    return unpack(reply.payload);
  } catch (const MsgpackError& e) {
    throw OpenPiError("openpi server at " + cfg_.address() + " sent an unreadable reply: " + e.what());
  }
}

policy::ActionChunk OpenPiClient::infer(const robot::Observation& observation) {
  const Bytes request = pack(build_request(observation, cfg_));
  const auto t0 = std::chrono::steady_clock::now();
  Value reply;
  bool retried = false;
  for (;;) {
    try {
      if (!ws_) {
        connect();
        ++reconnects_;
      }
      reply = round_trip(request);
      break;
    } catch (const WebSocketClosed& e) {
      // The connection dropped (server restarted, idle close): reconnect once.
      ws_.reset();
      if (retried) throw OpenPiError("openpi server at " + cfg_.address() + " closed the connection: " + e.what());
      retried = true;
    } catch (const WebSocketError& e) {
      ws_.reset();
      throw OpenPiError("openpi server at " + cfg_.address() + ": " + e.what());
    }
  }
  policy::ActionChunk chunk = parse_actions(reply, observation, cfg_);
  chunk.inference_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (const Value* t = reply.find("server_timing")) server_timing_ = *t;
  if (const Value* t = reply.find("policy_timing")) policy_timing_ = *t;
  return chunk;
}

bool openpi_healthy(const std::string& host, std::uint16_t port, double timeout_s) {
  try {
    return http_get(host, port, "/healthz", timeout_s).first == 200;
  } catch (const WebSocketError& e) {
    throw OpenPiError(std::string("openpi health check: ") + e.what());
  }
}

}  // namespace clap::bridge
