// A stand-in for openpi's serve_policy.py, in C++ over the same websocket +
// msgpack-numpy protocol (the fake that stands in for a GPU running pi0.5, as
// the Z1 emulator stands in for the arm): metadata first, then one reply per
// request, one client at a time; GET /healthz answers 200. Its "policy" is a
// fixed rule so tests can check the arithmetic:
//   actions[k][j] = state[j] + 0.01 * (k + 1)      for the 6 joints
//   actions[k][6] = 0.8 for k < H/2 else 0.2       (relaxed suction)
//   actions[k][j] = 0 for the padding columns j > 6
// encoded with the configured dtype. In error mode it answers like openpi on
// an exception: the traceback as a text frame, then close 1011.
#pragma once

#include <atomic>
#include <mutex>
#include <string>
#include <thread>

#include "clap/bridge/msgpack.h"
#include "clap/bridge/websocket.h"

namespace clap::bridge {

struct FakeServerOptions {
  std::string host = "127.0.0.1";
  std::uint16_t port = 0;      // 0 = ephemeral
  int horizon = 50;
  int action_dim = 32;          // pi0 pads to 32
  std::string dtype = "<f4";
  bool error_mode = false;
  std::size_t fragment = 0;     // > 0: replies split into frames of this size
  bool ping_first = false;      // ping before every reply
  double reply_delay_s = 0.0;   // > 0: wait this long before replying (a slow or stuck policy)
};

class FakeOpenPiServer {
 public:
  // Starts serving at once; throws WebSocketError when the port cannot be bound.
  explicit FakeOpenPiServer(FakeServerOptions o);
  ~FakeOpenPiServer();
  std::uint16_t port() const { return listener_.port(); }
  void set_options(const FakeServerOptions& o);
  Value last_request() const;
  int connections() const { return connections_; }
  int requests() const { return requests_; }
  void drop_clients();  // closes the current connection (the client must reconnect)

 private:
  void serve();
  TcpListener listener_;
  mutable std::mutex mu_;
  FakeServerOptions opts_;
  Value last_request_;
  std::atomic<bool> running_{true};
  std::atomic<bool> drop_{false};
  std::atomic<int> connections_{0};
  std::atomic<int> requests_{0};
  std::thread thread_;
};

}  // namespace clap::bridge
