// The bridge against a policy server written with the same Python parts as
// openpi's (websockets + msgpack + numpy in openpi-client's convention):
// checks wire compatibility with real Python encoders, not with our own.
// Needs Debian's python3-msgpack, python3-websockets, python3-numpy
// (scripts/setup.sh); skipped with a message naming them when absent.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "clap/bridge/ndarray.h"
#include "clap/bridge/openpi_client.h"

using namespace clap;
using namespace clap::bridge;

namespace {

constexpr const char* kPython = "/usr/bin/python3";

// The reference server as a child process: stdin kept open (closing it stops
// the server), stdout read until "PORT <n>".
class ReferenceServer {
 public:
  ReferenceServer() {
    int in[2], out[2];
    if (::pipe(in) != 0 || ::pipe(out) != 0) return;
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(in[0], 0);
      ::dup2(out[1], 1);
      ::close(in[1]);
      ::close(out[0]);
      ::execl(kPython, kPython, CLAP_OPENPI_REFERENCE_SERVER, static_cast<char*>(nullptr));
      std::_Exit(127);
    }
    ::close(in[0]);
    ::close(out[1]);
    stdin_fd_ = in[1];
    FILE* f = ::fdopen(out[0], "r");
    char line[128] = {};
    if (f && std::fgets(line, sizeof line, f) && std::sscanf(line, "PORT %hu", &port_) == 1) ready_ = true;
    out_ = f;
  }
  ~ReferenceServer() {
    if (stdin_fd_ >= 0) ::close(stdin_fd_);
    if (pid_ > 0) {
      for (int i = 0; i < 100; ++i) {
        if (::waitpid(pid_, nullptr, WNOHANG) == pid_) {
          pid_ = -1;
          break;
        }
        ::usleep(20000);
      }
      if (pid_ > 0) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, nullptr, 0);
      }
    }
    if (out_) std::fclose(out_);
  }
  bool ready() const { return ready_; }
  std::uint16_t port() const { return port_; }

 private:
  pid_t pid_ = -1;
  int stdin_fd_ = -1;
  FILE* out_ = nullptr;
  std::uint16_t port_ = 0;
  bool ready_ = false;
};

bool python_parts_present() {
  return std::system("/usr/bin/python3 -c 'import msgpack, websockets, numpy' >/dev/null 2>&1") == 0;
}

robot::Observation observation(const std::string& prompt) {
  robot::Observation o;
  o.q = {0.3, 0.9, -1.2, 0.1, 0.2, -0.4};
  o.contact.regime = ContactRegime::kLeaking;  // not held => u_t = 1
  o.instruction = prompt;
  o.third_person.width = 320;
  o.third_person.height = 240;
  o.third_person.rgb.assign(320 * 240 * 3, 200);
  return o;
}

}  // namespace

class OpenPiInterop : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!python_parts_present())
      GTEST_SKIP() << "python3-msgpack, python3-websockets and python3-numpy are needed (scripts/setup.sh)";
    server_ = std::make_unique<ReferenceServer>();
    ASSERT_TRUE(server_->ready()) << "the Python reference server did not start";
    cfg_.port = server_->port();
    cfg_.timeout_s = 10.0;
  }
  std::unique_ptr<ReferenceServer> server_;
  OpenPiConfig cfg_;
};

TEST_F(OpenPiInterop, MetadataHealthAndNumpyScalars) {
  EXPECT_TRUE(openpi_healthy("127.0.0.1", server_->port()));
  OpenPiClient client(cfg_);
  EXPECT_EQ(client.metadata().at("server").as_str(), "python-reference");
  EXPECT_EQ(client.info().chunk_size, 50);
  EXPECT_EQ(scalar_from(client.metadata().at("state_dim")), 7.0);  // np.int64 as __npgeneric__
}

TEST_F(OpenPiInterop, ActionsOfEachNumpyDtype) {
  OpenPiClient client(cfg_);
  for (const std::string dtype : {"<f4", "<f8", ">f8", "<f2", ">f4"}) {
    const auto obs = observation("dtype=" + dtype);
    const auto chunk = client.infer(obs);
    ASSERT_EQ(chunk.actions.size(), 50u) << dtype;
    const double tol = dtype == "<f2" ? 4e-3 : 1e-6;
    for (int k : {0, 24, 25, 49}) {
      for (int j = 0; j < kNumArmJoints; ++j)
        EXPECT_NEAR(chunk.actions[k].q_target[j], static_cast<float>(obs.q[j]) + 0.01 * (k + 1), tol) << dtype;
      EXPECT_EQ(chunk.actions[k].suction, k < 25 ? SuctionCode::kSuck : SuctionCode::kRelease) << dtype;  // eq. (7)
    }
    EXPECT_EQ(client.last_policy_timing().at("infer_ms").as_double(), 2.5);
  }
}

TEST_F(OpenPiInterop, PythonTracebackSurfacesThenReconnects) {
  OpenPiClient client(cfg_);
  try {
    client.infer(observation("raise"));
    FAIL() << "no error";
  } catch (const OpenPiError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("RuntimeError: policy raised on purpose"), std::string::npos) << m;
    EXPECT_NE(m.find("Traceback"), std::string::npos) << m;
  }
  EXPECT_EQ(client.infer(observation("dtype=<f4")).actions.size(), 50u);
  EXPECT_EQ(client.reconnects(), 1);
}
