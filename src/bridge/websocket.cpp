// RFC 6455 framing over blocking POSIX sockets with SO_RCVTIMEO/SO_SNDTIMEO.
#include "clap/bridge/websocket.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <random>
#include <sstream>

namespace clap::bridge {

namespace {

// --- SHA-1 (FIPS 180-4) and base64 (RFC 4648), for the handshake only. ---
std::array<std::uint8_t, 20> sha1(const std::string& msg) {
  std::uint32_t h[5] = {0x67452301, 0xEFCDAB89, 0x98BADCFE, 0x10325476, 0xC3D2E1F0};
  std::vector<std::uint8_t> m(msg.begin(), msg.end());
  const std::uint64_t bits = static_cast<std::uint64_t>(m.size()) * 8;
  m.push_back(0x80);
  while (m.size() % 64 != 56) m.push_back(0);
  for (int i = 7; i >= 0; --i) m.push_back(static_cast<std::uint8_t>(bits >> (8 * i)));
  auto rol = [](std::uint32_t x, int n) { return (x << n) | (x >> (32 - n)); };
  for (std::size_t off = 0; off < m.size(); off += 64) {
    std::uint32_t w[80];
    for (int i = 0; i < 16; ++i)
      w[i] = (std::uint32_t(m[off + 4 * i]) << 24) | (std::uint32_t(m[off + 4 * i + 1]) << 16) |
             (std::uint32_t(m[off + 4 * i + 2]) << 8) | std::uint32_t(m[off + 4 * i + 3]);
    for (int i = 16; i < 80; ++i) w[i] = rol(w[i - 3] ^ w[i - 8] ^ w[i - 14] ^ w[i - 16], 1);
    std::uint32_t a = h[0], b = h[1], c = h[2], d = h[3], e = h[4];
    for (int i = 0; i < 80; ++i) {
      std::uint32_t f, k;
      if (i < 20) { f = (b & c) | (~b & d); k = 0x5A827999; }
      else if (i < 40) { f = b ^ c ^ d; k = 0x6ED9EBA1; }
      else if (i < 60) { f = (b & c) | (b & d) | (c & d); k = 0x8F1BBCDC; }
      else { f = b ^ c ^ d; k = 0xCA62C1D6; }
      const std::uint32_t t = rol(a, 5) + f + e + k + w[i];
      e = d; d = c; c = rol(b, 30); b = a; a = t;
    }
    h[0] += a; h[1] += b; h[2] += c; h[3] += d; h[4] += e;
  }
  std::array<std::uint8_t, 20> out{};
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 4; ++j) out[4 * i + j] = static_cast<std::uint8_t>(h[i] >> (24 - 8 * j));
  return out;
}

std::string base64(const std::uint8_t* d, std::size_t n) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < n; i += 3) {
    std::uint32_t v = std::uint32_t(d[i]) << 16;
    if (i + 1 < n) v |= std::uint32_t(d[i + 1]) << 8;
    if (i + 2 < n) v |= d[i + 2];
    out += t[(v >> 18) & 63];
    out += t[(v >> 12) & 63];
    out += i + 1 < n ? t[(v >> 6) & 63] : '=';
    out += i + 2 < n ? t[v & 63] : '=';
  }
  return out;
}

// Masking keys and the handshake nonce are protocol nonces, not experimental
// randomness: they must not be predictable, so they come from random_device.
std::mt19937& nonce_rng() {
  thread_local std::mt19937 rng{std::random_device{}()};
  return rng;
}

void set_timeouts(int fd, double timeout_s) {
  timeval tv{static_cast<time_t>(timeout_s), static_cast<suseconds_t>((timeout_s - static_cast<long>(timeout_s)) * 1e6)};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
}

int tcp_connect(const std::string& host, std::uint16_t port, double timeout_s, const std::string& what) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (int rc = ::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &res); rc != 0)
    throw WebSocketError("cannot resolve " + what + ": " + ::gai_strerror(rc));
  int fd = ::socket(res->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    ::freeaddrinfo(res);
    throw WebSocketError("socket for " + what + ": " + std::strerror(errno));
  }
  set_timeouts(fd, timeout_s);
  const int rc = ::connect(fd, res->ai_addr, res->ai_addrlen);
  const int e = errno;
  ::freeaddrinfo(res);
  if (rc != 0) {
    ::close(fd);
    throw WebSocketError("cannot connect to " + what + ": " + std::strerror(e));
  }
  return fd;
}

// Reads an HTTP header block (up to the blank line) byte by byte so nothing
// of the first frame is consumed.
std::string read_http_head(int fd, const std::string& peer) {
  std::string head;
  char c;
  while (head.size() < 16384) {
    ssize_t n = ::recv(fd, &c, 1, 0);
    if (n <= 0) throw WebSocketError("connection to " + peer + " closed during the HTTP handshake");
    head += c;
    if (head.size() >= 4 && head.compare(head.size() - 4, 4, "\r\n\r\n") == 0) return head;
  }
  throw WebSocketError("HTTP header from " + peer + " too long");
}

std::string header_value(const std::string& head, const std::string& name) {
  std::istringstream in(head);
  std::string line;
  while (std::getline(in, line)) {
    auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string k = line.substr(0, colon);
    if (k.size() != name.size() || !std::equal(k.begin(), k.end(), name.begin(), [](char a, char b) {
          return std::tolower(static_cast<unsigned char>(a)) == std::tolower(static_cast<unsigned char>(b));
        }))
      continue;
    std::string v = line.substr(colon + 1);
    while (!v.empty() && (v.front() == ' ' || v.front() == '\t')) v.erase(v.begin());
    while (!v.empty() && (v.back() == '\r' || v.back() == ' ')) v.pop_back();
    return v;
  }
  return {};
}

void send_all(int fd, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return;
    off += static_cast<std::size_t>(n);
  }
}

}  // namespace

std::string sha1_base64(const std::string& s) {
  auto d = sha1(s);
  return base64(d.data(), d.size());
}

std::string websocket_accept_key(const std::string& client_key) {
  return sha1_base64(client_key + "258EAFA5-E914-47DA-95CA-C5AB0DC85B11");
}

WebSocket::WebSocket(int fd, bool client, std::string peer, double timeout_s)
    : fd_(fd), client_(client), peer_(std::move(peer)) {
  set_timeouts(fd_, timeout_s);
}

WebSocket::~WebSocket() {
  if (fd_ >= 0) ::close(fd_);
}

std::unique_ptr<WebSocket> WebSocket::connect(const std::string& host, std::uint16_t port, const std::string& path,
                                              double timeout_s) {
  const std::string url = "ws://" + host + ":" + std::to_string(port) + path;
  int fd = tcp_connect(host, port, timeout_s, url);
  std::unique_ptr<WebSocket> ws(new WebSocket(fd, true, url, timeout_s));
  std::uint8_t nonce[16];
  for (auto& b : nonce) b = static_cast<std::uint8_t>(nonce_rng()());
  const std::string key = base64(nonce, sizeof nonce);
  send_all(fd, "GET " + path + " HTTP/1.1\r\nHost: " + host + ":" + std::to_string(port) +
                   "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: " + key +
                   "\r\nSec-WebSocket-Version: 13\r\n\r\n");
  const std::string head = read_http_head(fd, url);
  if (head.rfind("HTTP/1.1 101", 0) != 0)
    throw WebSocketError(url + " refused the websocket upgrade: " + head.substr(0, head.find("\r\n")));
  if (header_value(head, "Sec-WebSocket-Accept") != websocket_accept_key(key))
    throw WebSocketError(url + " answered with a wrong Sec-WebSocket-Accept");
  return ws;
}

std::unique_ptr<WebSocket> WebSocket::accept(int fd, double timeout_s) {
  std::unique_ptr<WebSocket> ws(new WebSocket(fd, false, "client", timeout_s));
  const std::string head = read_http_head(fd, "client");
  const std::string request_line = head.substr(0, head.find("\r\n"));
  const std::string key = header_value(head, "Sec-WebSocket-Key");
  if (key.empty()) {
    if (request_line.rfind("GET /healthz ", 0) == 0)
      send_all(fd, "HTTP/1.1 200 OK\r\nContent-Type: text/plain\r\nContent-Length: 3\r\nConnection: close\r\n\r\nOK\n");
    else
      send_all(fd, "HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
    return nullptr;
  }
  send_all(fd, "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: " +
                   websocket_accept_key(key) + "\r\n\r\n");
  return ws;
}

void WebSocket::write_all(const std::uint8_t* data, std::size_t n) {
  std::size_t off = 0;
  while (off < n) {
    ssize_t k = ::send(fd_, data + off, n - off, MSG_NOSIGNAL);
    if (k <= 0) {
      if (k < 0 && errno == EINTR) continue;
      throw WebSocketError("send to " + peer_ + " failed: " + (k < 0 ? std::strerror(errno) : "closed"));
    }
    off += static_cast<std::size_t>(k);
  }
}

void WebSocket::read_exact(std::uint8_t* data, std::size_t n) {
  std::size_t off = 0;
  while (off < n) {
    ssize_t k = ::recv(fd_, data + off, n - off, 0);
    if (k == 0) {
      closed_ = true;
      throw WebSocketClosed("connection to " + peer_ + " closed without a close frame", 1006, "");
    }
    if (k < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) throw WebSocketError("timed out waiting for " + peer_);
      throw WebSocketError("receive from " + peer_ + " failed: " + std::strerror(errno));
    }
    off += static_cast<std::size_t>(k);
  }
}

void WebSocket::write_frame(Opcode op, bool fin, const std::uint8_t* data, std::size_t n) {
  if (fd_ < 0) throw WebSocketError("websocket to " + peer_ + " is closed");
  std::vector<std::uint8_t> f;
  f.reserve(n + 14);
  f.push_back(static_cast<std::uint8_t>((fin ? 0x80 : 0) | static_cast<std::uint8_t>(op)));
  const std::uint8_t mask_bit = client_ ? 0x80 : 0;  // clients must mask (RFC 6455 5.3)
  if (n < 126) {
    f.push_back(static_cast<std::uint8_t>(mask_bit | n));
  } else if (n <= 0xFFFF) {
    f.push_back(mask_bit | 126);
    f.push_back(static_cast<std::uint8_t>(n >> 8));
    f.push_back(static_cast<std::uint8_t>(n));
  } else {
    f.push_back(mask_bit | 127);
    for (int i = 7; i >= 0; --i) f.push_back(static_cast<std::uint8_t>(static_cast<std::uint64_t>(n) >> (8 * i)));
  }
  if (client_) {
    std::uint8_t key[4];
    const std::uint32_t r = nonce_rng()();
    std::memcpy(key, &r, 4);
    f.insert(f.end(), key, key + 4);
    for (std::size_t i = 0; i < n; ++i) f.push_back(data[i] ^ key[i & 3]);
  } else {
    f.insert(f.end(), data, data + n);
  }
  write_all(f.data(), f.size());
}

void WebSocket::send(Opcode type, const std::vector<std::uint8_t>& payload, std::size_t fragment) {
  if (fragment == 0 || payload.size() <= fragment) {
    write_frame(type, true, payload.data(), payload.size());
    return;
  }
  for (std::size_t off = 0; off < payload.size(); off += fragment) {
    const std::size_t n = std::min(fragment, payload.size() - off);
    write_frame(off == 0 ? type : Opcode::kContinuation, off + n == payload.size(), payload.data() + off, n);
  }
}

void WebSocket::send_binary(const std::vector<std::uint8_t>& payload) { send(Opcode::kBinary, payload); }
void WebSocket::send_text(const std::string& text) { send(Opcode::kText, {text.begin(), text.end()}); }
void WebSocket::send_ping(const std::string& data) {
  write_frame(Opcode::kPing, true, reinterpret_cast<const std::uint8_t*>(data.data()), data.size());
}

Message WebSocket::receive() {
  if (closed_ || fd_ < 0) throw WebSocketClosed("websocket to " + peer_ + " is closed", 1006, "");
  Message msg;
  bool in_message = false;
  for (;;) {
    std::uint8_t h[2];
    read_exact(h, 2);
    const bool fin = h[0] & 0x80;
    if (h[0] & 0x70) throw WebSocketError("frame from " + peer_ + " sets reserved bits (no extension negotiated)");
    const auto op = static_cast<Opcode>(h[0] & 0x0F);
    const bool masked = h[1] & 0x80;
    std::uint64_t n = h[1] & 0x7F;
    if (n == 126) {
      std::uint8_t e[2];
      read_exact(e, 2);
      n = (std::uint64_t(e[0]) << 8) | e[1];
    } else if (n == 127) {
      std::uint8_t e[8];
      read_exact(e, 8);
      n = 0;
      for (auto b : e) n = (n << 8) | b;
    }
    if (n > (std::uint64_t(1) << 31)) throw WebSocketError("frame from " + peer_ + " too large");
    std::uint8_t key[4] = {};
    if (masked) read_exact(key, 4);
    std::vector<std::uint8_t> payload(static_cast<std::size_t>(n));
    if (n) read_exact(payload.data(), payload.size());
    if (masked)
      for (std::size_t i = 0; i < payload.size(); ++i) payload[i] ^= key[i & 3];
    switch (op) {
      case Opcode::kPing:
        write_frame(Opcode::kPong, true, payload.data(), payload.size());
        continue;
      case Opcode::kPong:
        continue;
      case Opcode::kClose: {
        int code = 1005;
        std::string reason;
        if (payload.size() >= 2) {
          code = (payload[0] << 8) | payload[1];
          reason.assign(payload.begin() + 2, payload.end());
        }
        if (!closed_) {
          try {
            write_frame(Opcode::kClose, true, payload.data(), std::min<std::size_t>(payload.size(), 2));
          } catch (const WebSocketError&) {
          }
        }
        closed_ = true;
        throw WebSocketClosed(peer_ + " closed the connection (code " + std::to_string(code) +
                                  (reason.empty() ? "" : ": " + reason) + ")",
                              code, reason);
      }
      case Opcode::kText:
      case Opcode::kBinary:
        if (in_message) throw WebSocketError("new message from " + peer_ + " inside a fragmented one");
        msg.type = op;
        msg.payload = std::move(payload);
        in_message = true;
        break;
      case Opcode::kContinuation:
        if (!in_message) throw WebSocketError("continuation frame from " + peer_ + " without a message");
        msg.payload.insert(msg.payload.end(), payload.begin(), payload.end());
        break;
      default:
        throw WebSocketError("unknown opcode " + std::to_string(static_cast<int>(op)) + " from " + peer_);
    }
    if (fin) return msg;
  }
}

void WebSocket::close(int code, const std::string& reason) {
  if (fd_ < 0) return;
  if (!closed_) {
    std::vector<std::uint8_t> p{static_cast<std::uint8_t>(code >> 8), static_cast<std::uint8_t>(code)};
    p.insert(p.end(), reason.begin(), reason.end());
    try {
      write_frame(Opcode::kClose, true, p.data(), p.size());
    } catch (const WebSocketError&) {
    }
    closed_ = true;
  }
  ::shutdown(fd_, SHUT_RDWR);
  ::close(fd_);
  fd_ = -1;
}

void WebSocket::set_timeout(double timeout_s) {
  if (fd_ >= 0) set_timeouts(fd_, timeout_s);
}

bool WebSocket::wait_readable(double timeout_s) {
  if (fd_ < 0) return false;
  pollfd p{fd_, POLLIN, 0};
  return ::poll(&p, 1, static_cast<int>(timeout_s * 1000)) > 0;
}

std::pair<int, std::string> http_get(const std::string& host, std::uint16_t port, const std::string& path,
                                     double timeout_s) {
  const std::string url = "http://" + host + ":" + std::to_string(port) + path;
  int fd = tcp_connect(host, port, timeout_s, url);
  send_all(fd, "GET " + path + " HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n");
  std::string resp;
  char buf[4096];
  for (;;) {
    ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    resp.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  int status = 0;
  if (resp.rfind("HTTP/1.", 0) == 0 && resp.size() > 12) status = std::atoi(resp.c_str() + 9);
  if (status == 0) throw WebSocketError("no HTTP answer from " + url);
  const auto body = resp.find("\r\n\r\n");
  return {status, body == std::string::npos ? std::string() : resp.substr(body + 4)};
}

TcpListener::TcpListener(const std::string& host, std::uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) throw WebSocketError("not an IPv4 address: " + host);
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  int one = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd_, 8) != 0) {
    const int e = errno;
    ::close(fd_);
    throw WebSocketError("cannot listen on " + host + ":" + std::to_string(port) + ": " + std::strerror(e));
  }
  socklen_t len = sizeof a;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

TcpListener::~TcpListener() {
  if (fd_ >= 0) ::close(fd_);
}

std::optional<int> TcpListener::accept_fd(double timeout_s) {
  pollfd p{fd_, POLLIN, 0};
  if (::poll(&p, 1, static_cast<int>(timeout_s * 1000)) <= 0) return std::nullopt;
  int c = ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
  if (c < 0) return std::nullopt;
  return c;
}

}  // namespace clap::bridge
