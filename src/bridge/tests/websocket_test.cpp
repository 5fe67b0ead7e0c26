// The websocket layer on loopback: the RFC 6455 handshake example, masked
// client frames and unmasked server frames, fragmentation, ping/pong, close
// codes, /healthz, and a refused connection that names the address.
#include <gtest/gtest.h>

#include <thread>

#include "clap/bridge/websocket.h"

using namespace clap::bridge;

TEST(WebSocket, AcceptKeyMatchesRfc6455Example) {
  EXPECT_EQ(websocket_accept_key("dGhlIHNhbXBsZSBub25jZQ=="), "s3pPLMBiTxaQ9kYGzzhZRbK+xOo=");
  EXPECT_EQ(sha1_base64("abc"), "qZk+NkcGgWq6PiVxeFDCbJzQ2J0=");  // FIPS 180 example, base64
}

TEST(WebSocket, EchoWithFragmentsPingsAndClose) {
  TcpListener listener("127.0.0.1", 0);
  std::thread server([&] {
    auto fd = listener.accept_fd(5.0);
    ASSERT_TRUE(fd);
    auto ws = WebSocket::accept(*fd, 5.0);
    ASSERT_TRUE(ws);
    for (int i = 0; i < 2; ++i) {
      Message m = ws->receive();
      ws->send_ping("p");
      ws->send(m.type, m.payload, 7);  // echo in 7-byte fragments
    }
    ws->close(1011, "bye");
  });
  auto c = WebSocket::connect("127.0.0.1", listener.port(), "/", 5.0);
  std::vector<std::uint8_t> big(70000);
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = static_cast<std::uint8_t>(i * 31);
  c->send(Opcode::kBinary, big, 1000);
  Message m = c->receive();
  EXPECT_EQ(m.type, Opcode::kBinary);
  EXPECT_EQ(m.payload, big);
  c->send_text("hello");
  m = c->receive();
  EXPECT_EQ(m.type, Opcode::kText);
  EXPECT_EQ(m.text(), "hello");
  try {
    c->receive();
    FAIL();
  } catch (const WebSocketClosed& e) {
    EXPECT_EQ(e.code, 1011);
    EXPECT_EQ(e.reason, "bye");
  }
  server.join();
}

TEST(WebSocket, HealthzAndRefusedConnection) {
  TcpListener listener("127.0.0.1", 0);
  std::thread server([&] {
    auto fd = listener.accept_fd(5.0);
    ASSERT_TRUE(fd);
    EXPECT_EQ(WebSocket::accept(*fd, 5.0), nullptr);
  });
  auto [status, body] = http_get("127.0.0.1", listener.port(), "/healthz");
  server.join();
  EXPECT_EQ(status, 200);
  EXPECT_EQ(body, "OK\n");
  try {
    // Port 1 on loopback: nothing listens there.
    WebSocket::connect("127.0.0.1", 1, "/", 1.0);
    FAIL();
  } catch (const WebSocketError& e) {
    EXPECT_NE(std::string(e.what()).find("ws://127.0.0.1:1/"), std::string::npos) << e.what();
  }
}
