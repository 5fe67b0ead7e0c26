// A bound IPv4 UDP socket (private to clap_robot): bind, send to an address,
// wait for a datagram until an absolute steady-clock deadline.
#pragma once

#include <netinet/in.h>

#include <chrono>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace clap::robot::detail {

class UdpSocket {
 public:
  // Binds host:port (port 0 = an ephemeral port). Throws std::runtime_error
  // naming the address on failure.
  UdpSocket(const std::string& bind_host, std::uint16_t port);
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  std::uint16_t port() const { return port_; }
  bool send_to(const sockaddr_in& to, std::span<const std::uint8_t> bytes);
  // One datagram, or nullopt when the deadline passes first.
  std::optional<std::vector<std::uint8_t>> receive_until(std::chrono::steady_clock::time_point deadline,
                                                         sockaddr_in* from = nullptr);

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
};

// Throws std::invalid_argument for a host that is not a dotted IPv4 address.
sockaddr_in make_address(const std::string& host, std::uint16_t port);

}  // namespace clap::robot::detail
