// A minimal RFC 6455 websocket over a blocking TCP socket: the client side
// openpi's policy server needs, and the server side for loopback tests and
// tools. No extensions (openpi serves with compression=None), no TLS.
//
// Client: opening handshake with a random Sec-WebSocket-Key checked against
// Sec-WebSocket-Accept = base64(SHA-1(key + GUID)); frames masked.
// Server: accepts the upgrade, answers `GET /healthz` with 200 "OK\n" the way
// openpi's server does; frames unmasked.
// Both: text/binary messages reassembled from fragments, pings answered with
// pongs, close frames answered and surfaced as WebSocketClosed.
//
// Every blocking call takes the socket's timeout (timeout_s); errors throw
// WebSocketError (I/O, protocol) or WebSocketClosed (peer closed) naming the peer.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace clap::bridge {

struct WebSocketError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct WebSocketClosed : WebSocketError {
  WebSocketClosed(const std::string& what, int code_, std::string reason_)
      : WebSocketError(what), code(code_), reason(std::move(reason_)) {}
  int code;            // 1000 normal, 1011 internal error (openpi on an exception), 1006 abnormal
  std::string reason;
};

enum class Opcode : std::uint8_t { kContinuation = 0, kText = 1, kBinary = 2, kClose = 8, kPing = 9, kPong = 10 };

struct Message {
  Opcode type = Opcode::kBinary;  // kText or kBinary
  std::vector<std::uint8_t> payload;
  std::string text() const { return {payload.begin(), payload.end()}; }
};

// SHA-1 and base64 for the handshake (exposed for tests against RFC 6455's example).
std::string sha1_base64(const std::string& s);
std::string websocket_accept_key(const std::string& client_key);

class WebSocket {
 public:
  // Connects to ws://host:port/path. Throws WebSocketError naming the address
  // ("cannot connect to ws://127.0.0.1:8000/: Connection refused").
  static std::unique_ptr<WebSocket> connect(const std::string& host, std::uint16_t port,
                                            const std::string& path = "/", double timeout_s = 5.0);
  // Server side on an accepted TCP fd (taken over). Returns nullptr after
  // answering a plain HTTP GET /healthz (200) or another non-upgrade request (404).
  static std::unique_ptr<WebSocket> accept(int fd, double timeout_s = 5.0);
  ~WebSocket();
  WebSocket(const WebSocket&) = delete;
  WebSocket& operator=(const WebSocket&) = delete;

  void send_binary(const std::vector<std::uint8_t>& payload);
  void send_text(const std::string& text);
  // Splits a message into frames of at most `fragment` bytes (tests fragmentation).
  void send(Opcode type, const std::vector<std::uint8_t>& payload, std::size_t fragment = 0);
  void send_ping(const std::string& data = {});
  // The next data message (pings answered on the way). Throws WebSocketClosed
  // when the peer closes (after answering its close frame).
  Message receive();
  // Sends a close frame (code, reason) and shuts the socket; idempotent.
  void close(int code = 1000, const std::string& reason = {});
  // Changes the per-call send/receive timeout.
  void set_timeout(double timeout_s);
  // True when bytes are waiting (a frame has started) within timeout_s.
  bool wait_readable(double timeout_s);
  const std::string& peer() const { return peer_; }
  bool open() const { return fd_ >= 0 && !closed_; }

 private:
  WebSocket(int fd, bool client, std::string peer, double timeout_s);
  void write_frame(Opcode op, bool fin, const std::uint8_t* data, std::size_t n);
  void write_all(const std::uint8_t* data, std::size_t n);
  void read_exact(std::uint8_t* data, std::size_t n);
  int fd_ = -1;
  bool client_ = true;
  bool closed_ = false;
  std::string peer_;
};

// A plain HTTP/1.1 GET; returns (status code, body). Throws WebSocketError
// naming the address when the server cannot be reached.
std::pair<int, std::string> http_get(const std::string& host, std::uint16_t port, const std::string& path,
                                     double timeout_s = 5.0);

// A listening TCP socket on host:port (0 = ephemeral); accept_fd() waits up to timeout_s.
class TcpListener {
 public:
  TcpListener(const std::string& host, std::uint16_t port);
  ~TcpListener();
  TcpListener(const TcpListener&) = delete;
  TcpListener& operator=(const TcpListener&) = delete;
  std::uint16_t port() const { return port_; }
  std::optional<int> accept_fd(double timeout_s);  // nullopt on timeout
 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
};

}  // namespace clap::bridge
