// SerialSuctionDriver: the one-byte code protocol assumed in devices.h.
#include "clap/robot/devices.h"

#include "clap/pressure/serial_reader.h"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace clap::robot {


SerialSuctionDriver::SerialSuctionDriver(const std::string& device, int baud) : device_(device) {
  // The one baud table of the project (the pressure board's reader owns it).
  const auto speed = static_cast<speed_t>(pressure::baud_to_termios(baud));
  fd_ = ::open(device.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
  if (fd_ < 0) throw std::runtime_error("cannot open suction driver " + device + ": " + std::strerror(errno));
  termios tio{};
  if (::tcgetattr(fd_, &tio) != 0) {
    int e = errno;
    ::close(fd_);
    throw std::runtime_error("suction driver " + device + " is not a tty: " + std::strerror(e));
  }
  ::cfmakeraw(&tio);
  ::cfsetispeed(&tio, speed);
  ::cfsetospeed(&tio, speed);
  tio.c_cflag |= CLOCAL | CREAD;
  if (::tcsetattr(fd_, TCSANOW, &tio) != 0) {
    int e = errno;
    ::close(fd_);
    throw std::runtime_error("cannot configure suction driver " + device + ": " + std::strerror(e));
  }
}

SerialSuctionDriver::~SerialSuctionDriver() {
  if (fd_ >= 0) ::close(fd_);
}

bool SerialSuctionDriver::apply(SuctionCode code) {
  const auto byte = static_cast<std::uint8_t>(code);  // eq. (7): 1 release, 2 suck
  return ::write(fd_, &byte, 1) == 1;
}

}  // namespace clap::robot
