#include "clap/bridge/fake_openpi_server.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cstring>

#include "clap/bridge/ndarray.h"

namespace clap::bridge {

namespace {
std::uint16_t to_half(float f) {
  // Round-to-nearest float -> binary16 for the modest values the rule produces.
  const std::uint32_t x = std::bit_cast<std::uint32_t>(f);
  const std::uint32_t sign = (x >> 16) & 0x8000;
  int exp = static_cast<int>((x >> 23) & 0xFF) - 127 + 15;
  std::uint32_t mant = x & 0x7FFFFF;
  if (exp <= 0) return static_cast<std::uint16_t>(sign);
  std::uint32_t h = sign | (static_cast<std::uint32_t>(exp) << 10) | (mant >> 13);
  if (mant & 0x1000) ++h;
  return static_cast<std::uint16_t>(h);
}

NdArray encode_rows(const std::vector<double>& v, std::int64_t h, std::int64_t d, const std::string& dtype) {
  const DtypeInfo info = parse_dtype(dtype);
  NdArray a{dtype, {h, d}, Bytes(v.size() * info.itemsize)};
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::uint8_t b[8] = {};
    if (info.kind == 'f' && info.itemsize == 8) std::memcpy(b, &v[i], 8);
    else if (info.kind == 'f' && info.itemsize == 4) { float f = static_cast<float>(v[i]); std::memcpy(b, &f, 4); }
    else if (info.kind == 'f' && info.itemsize == 2) { std::uint16_t x = to_half(static_cast<float>(v[i])); std::memcpy(b, &x, 2); }
    else throw std::invalid_argument("test server encodes float dtypes only");
    if (info.big_endian) std::reverse(b, b + info.itemsize);
    std::memcpy(a.data.data() + i * info.itemsize, b, info.itemsize);
  }
  return a;
}
}  // namespace

namespace {
void validate(const FakeServerOptions& o) {
  if (o.horizon < 1) throw std::invalid_argument("fake openpi server: horizon must be >= 1");
  if (o.action_dim < 7) throw std::invalid_argument("fake openpi server: action_dim must be >= 7 (6 joints + suction)");
  const DtypeInfo d = parse_dtype(o.dtype);
  if (d.kind != 'f') throw std::invalid_argument("fake openpi server: dtype must be a float dtype, not " + o.dtype);
}
}  // namespace

FakeOpenPiServer::FakeOpenPiServer(FakeServerOptions o) : listener_(o.host, o.port), opts_(std::move(o)) {
  validate(opts_);
  thread_ = std::thread([this] { serve(); });
}

FakeOpenPiServer::~FakeOpenPiServer() {
  running_ = false;
  thread_.join();
}

void FakeOpenPiServer::set_options(const FakeServerOptions& o) {
  validate(o);
  std::lock_guard lk(mu_);
  opts_ = o;
}

Value FakeOpenPiServer::last_request() const {
  std::lock_guard lk(mu_);
  return last_request_;
}

void FakeOpenPiServer::drop_clients() { drop_ = true; }

void FakeOpenPiServer::serve() {
  while (running_) {
    auto fd = listener_.accept_fd(0.05);
    if (!fd) continue;
    std::unique_ptr<WebSocket> ws;
    try {
      ws = WebSocket::accept(*fd, 5.0);
    } catch (const WebSocketError&) {
      continue;
    }
    if (!ws) continue;  // a /healthz probe, answered
    ++connections_;
    drop_ = false;
    try {
      FakeServerOptions o0;
      {
        std::lock_guard lk(mu_);
        o0 = opts_;
      }
      Map meta;
      meta.emplace_back(Value("server"), Value("clap-fake-openpi"));
      meta.emplace_back(Value("action_horizon"), Value(o0.horizon));
      meta.emplace_back(Value("action_dim"), Value(o0.action_dim));
      meta.emplace_back(Value("norm"), to_value(make_f32({2}, {0.5f, 1.5f})));
      ws->send_binary(pack(Value(std::move(meta))));
      while (running_ && !drop_) {
        if (!ws->wait_readable(0.05)) continue;  // poll running_ / drop_ again
        Message m;
        try {
          m = ws->receive();
        } catch (const WebSocketError&) {
          break;  // closed by the client, or broken
        }
        FakeServerOptions o;
        Map reply;
        try {
          // A request that cannot be served is answered as openpi answers an
          // exception in its policy: traceback text, then close 1011.
          Value obs = unpack(m.payload);
          ++requests_;
          {
            std::lock_guard lk(mu_);
            last_request_ = obs;
            o = opts_;
          }
          if (o.error_mode) throw std::runtime_error("ValueError: test failure");
          const auto state = to_doubles(ndarray_from(obs.at("observation/state")));
          if (state.size() < 6) throw std::runtime_error("observation/state has fewer than 6 values");
          std::vector<double> rows(static_cast<std::size_t>(o.horizon) * o.action_dim, 0.0);
          for (int k = 0; k < o.horizon; ++k) {
            for (int j = 0; j < 6; ++j) rows[k * o.action_dim + j] = state[j] + 0.01 * (k + 1);
            rows[k * o.action_dim + 6] = k < o.horizon / 2 ? 0.8 : 0.2;
          }
          Map timing;
          timing.emplace_back(Value("infer_ms"), Value(1.25));
          reply.emplace_back(Value("actions"), to_value(encode_rows(rows, o.horizon, o.action_dim, o.dtype)));
          reply.emplace_back(Value("policy_timing"), Value(timing));
          reply.emplace_back(Value("server_timing"), Value(std::move(timing)));
        } catch (const std::exception& e) {
          ws->send_text(std::string("Traceback (most recent call last):\n  File \"fake_openpi_server\"\n") + e.what());
          ws->close(1011, "Internal server error. Traceback included in previous frame.");
          break;
        }
        if (o.reply_delay_s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(o.reply_delay_s));
        if (o.ping_first) ws->send_ping("are-you-there");
        ws->send(Opcode::kBinary, pack(Value(std::move(reply))), o.fragment);
      }
    } catch (const std::exception&) {
    }
    ws->close();
  }
}

}  // namespace clap::bridge
