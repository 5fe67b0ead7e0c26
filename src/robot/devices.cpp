// SerialSuctionDriver: the one-byte code protocol assumed in devices.h.
#include "clap/robot/devices.h"

#include "clap/pressure/serial_reader.h"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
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

Image crop_window(const Image& image, const sim::ImageWindow& window, int px) {
  if (image.empty() || image.width < 1 || image.height < 1)
    throw std::invalid_argument("crop_window: empty image");
  if (px < 1) throw std::invalid_argument("crop_window: px must be >= 1, got " + std::to_string(px));
  if (!(window.half_size > 0.0 && window.half_size <= 1.0))
    throw std::invalid_argument("crop_window: half_size must be in (0, 1], got " + std::to_string(window.half_size));
  Image out;
  out.width = out.height = px;
  out.rgb.resize(static_cast<std::size_t>(px) * px * 3);
  const double half_h = 0.5 * image.height;  // pixels per unit of image coordinate
  const auto sample = [&](double x, double y, int c) {  // x, y in pixels (centres at +0.5)
    x = std::clamp(x - 0.5, 0.0, image.width - 1.0);
    y = std::clamp(y - 0.5, 0.0, image.height - 1.0);
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    const int x1 = std::min(x0 + 1, image.width - 1), y1 = std::min(y0 + 1, image.height - 1);
    const double fx = x - x0, fy = y - y0;
    const auto at = [&](int xi, int yi) {
      return static_cast<double>(image.rgb[(static_cast<std::size_t>(yi) * image.width + xi) * 3 + c]);
    };
    return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x1, y0)) + fy * ((1 - fx) * at(x0, y1) + fx * at(x1, y1));
  };
  for (int r = 0; r < px; ++r) {
    const double v = window.centre[1] + window.half_size * ((r + 0.5) / px * 2.0 - 1.0);
    for (int col = 0; col < px; ++col) {
      const double u = window.centre[0] + window.half_size * ((col + 0.5) / px * 2.0 - 1.0);
      for (int c = 0; c < 3; ++c) {
        const double value = sample(0.5 * image.width + u * half_h, half_h + v * half_h, c);
        out.rgb[(static_cast<std::size_t>(r) * px + col) * 3 + c] =
            static_cast<std::uint8_t>(std::clamp(std::lround(value), 0L, 255L));
      }
    }
  }
  return out;
}

}  // namespace clap::robot
