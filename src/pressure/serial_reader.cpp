// SerialReader: POSIX termios in raw mode (no echo, no line discipline, 8N1,
// VMIN = 0 / VTIME = 0 with poll() for waiting), a 5 ms poll timeout so stop
// is prompt, and one host timestamp per read() taken right after it returns.
#include "clap/pressure/serial_reader.h"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace clap::pressure {

unsigned baud_to_termios(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 2000000: return B2000000;
    case 4000000: return B4000000;
    default:
      throw std::invalid_argument("unsupported baud rate " + std::to_string(baud) +
                                  " (use 9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, "
                                  "921600, 1000000, 2000000 or 4000000)");
  }
}

int SerialReader::open_port() const {
  const int fd = ::open(options_.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return -errno;
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    const int e = errno;
    ::close(fd);
    return -e;
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  const auto speed = static_cast<speed_t>(baud_to_termios(options_.baud));
  ::cfsetispeed(&tio, speed);
  ::cfsetospeed(&tio, speed);
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
    const int e = errno;
    ::close(fd);
    return -e;
  }
  return fd;
}

SerialReader::SerialReader(SerialOptions options, SampleFn on_sample, StatusFn on_status, CrcErrorFn on_crc_error)
    : options_(std::move(options)),
      on_sample_(std::move(on_sample)),
      on_status_(std::move(on_status)),
      on_crc_error_(std::move(on_crc_error)) {
  baud_to_termios(options_.baud);  // validate before touching the device
  const int fd = open_port();
  if (fd < 0) {
    throw std::runtime_error("cannot open serial device '" + options_.device + "': " + std::strerror(-fd));
  }
  fd_ = fd;
  decoder_.on_status([this](const clap_status_frame& st) {
    if (on_status_) on_status_(st);
  });
  thread_ = std::thread([this] { run(); });
}

SerialReader::~SerialReader() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  const int fd = fd_.exchange(-1);
  if (fd >= 0) ::close(fd);
}

bool SerialReader::write(const std::vector<std::uint8_t>& bytes) {
  std::lock_guard<std::mutex> lock(mu_);
  const int fd = fd_.load();
  if (fd < 0) return false;
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
    } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      pollfd p{fd, POLLOUT, 0};
      ::poll(&p, 1, 5);
    } else {
      return false;
    }
  }
  return true;
}

DecoderStats SerialReader::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return decoder_.stats();
}

void SerialReader::run() {
  double read_time = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    decoder_.on_sample([this, &read_time](const BoardSample& s) {
      if (on_sample_) on_sample_(TimedSample{s, read_time});
    });
  }
  std::uint8_t buf[512];
  auto next_reopen = SteadyClock::now();
  while (!stop_) {
    int fd = fd_.load();
    if (fd < 0) {
      if (!options_.reopen || SteadyClock::now() < next_reopen) {
        ::usleep(5000);
        continue;
      }
      next_reopen = SteadyClock::now() + std::chrono::milliseconds(100);
      const int nfd = open_port();
      if (nfd < 0) continue;
      std::lock_guard<std::mutex> lock(mu_);
      decoder_.reset_stream();
      fd_ = nfd;
      fd = nfd;
    }
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, 5);
    if (r <= 0) continue;
    bool lost = (p.revents & (POLLERR | POLLNVAL)) != 0;
    if (p.revents & POLLIN) {
      const ssize_t n = ::read(fd, buf, sizeof buf);
      read_time = steady_now_s();
      if (n > 0) {
        std::lock_guard<std::mutex> lock(mu_);
        const std::uint64_t crc_before = decoder_.stats().crc_errors;
        decoder_.feed(buf, static_cast<std::size_t>(n));
        const std::uint64_t crc_new = decoder_.stats().crc_errors - crc_before;
        if (crc_new > 0 && on_crc_error_) on_crc_error_(read_time, crc_new);
      } else if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
        lost = true;
      }
    } else if (p.revents & POLLHUP) {
      lost = true;
    }
    if (lost) {
      std::lock_guard<std::mutex> lock(mu_);
      fd_ = -1;
      ::close(fd);
      ++disconnects_;
      next_reopen = SteadyClock::now() + std::chrono::milliseconds(100);
    }
  }
}

}  // namespace clap::pressure
