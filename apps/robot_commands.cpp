// `clap robot ...`: the real-arm backend's tools.
//   clap robot emulate-z1 [--port 8071] [--reply-port 8072] [--tau 0.02] [--seconds S]
//       a loopback z1_ctrl stand-in speaking the z1_sdk UDP protocol (Ctrl-C stops it)
//   clap robot z1-check [--host 127.0.0.1] [--port 8071] [--state-port 8072] [--seconds 1]
//       connects as the SDK does, holds the arm where it is, prints the state rate and joints
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <thread>

#include "clap/robot/z1_emulator.h"
#include "clap/robot/z1_robot.h"
#include "command_registry.h"

namespace {

using clap::cli::CommandError;
using namespace clap::robot;

std::atomic<bool> g_stop{false};
void on_sigint(int) { g_stop = true; }

void emulate(const Z1EmulatorConfig& cfg, double seconds) {
  Z1Emulator emu(cfg);
  try {
    emu.start();
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  std::signal(SIGINT, on_sigint);
  std::printf("z1_ctrl emulator on %s:%u, states to port %u at %.0f Hz (tau %.3f s); Ctrl-C stops\n",
              cfg.bind_host.c_str(), emu.port(), cfg.reply_port, cfg.rate_hz, cfg.tau_s);
  std::fflush(stdout);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds > 0 ? seconds : 1e9);
  while (!g_stop && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  emu.stop();
  std::printf("commands received %llu, states sent %llu\n", static_cast<unsigned long long>(emu.commands_received()),
              static_cast<unsigned long long>(emu.states_sent()));
}

void check(Z1Config cfg, double seconds) {
  if (!(seconds > 0 && seconds <= 60)) throw CommandError("--seconds must be in (0, 60]");
  std::unique_ptr<Z1Robot> arm;
  try {
    arm = std::make_unique<Z1Robot>(std::move(cfg));
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  if (!arm->wait_for_state(1.0))
    throw CommandError("no state from z1_ctrl within 1 s (is z1_ctrl or `clap robot emulate-z1` running?)");
  const auto s0 = arm->stats();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  const auto s1 = arm->stats();
  const auto obs = arm->observe();
  const auto st = arm->last_state();
  std::printf("state rate %.1f Hz (%llu states, %llu commands, %llu I/O overruns), controller state %s\n",
              static_cast<double>(s1.states_received - s0.states_received) / seconds,
              static_cast<unsigned long long>(s1.states_received - s0.states_received),
              static_cast<unsigned long long>(s1.commands_sent - s0.commands_sent),
              static_cast<unsigned long long>(s1.io_overruns), std::string(z1::to_string(s1.reported_state)).c_str());
  std::printf("q (rad):");
  for (double q : obs.q) std::printf(" %.4f", q);
  std::printf("\nend posture: rpy (%.4f, %.4f, %.4f) rad, xyz (%.4f, %.4f, %.4f) m\n", st.cartesian_state.roll,
              st.cartesian_state.pitch, st.cartesian_state.yaw, st.cartesian_state.x, st.cartesian_state.y,
              st.cartesian_state.z);
  if (s1.last_state_age_s > 0.05) throw CommandError("states stopped arriving during the check");
}

}  // namespace

CLAP_REGISTER_COMMANDS(robot, [](CLI::App& app) {
  auto* robot = app.add_subcommand("robot", "the real Unitree Z1 backend (z1_sdk UDP) and its emulator");
  robot->require_subcommand(1);
  {
    auto* c = robot->add_subcommand("emulate-z1", "a loopback z1_ctrl emulator speaking the z1_sdk UDP protocol");
    auto cfg = std::make_shared<Z1EmulatorConfig>();
    auto seconds = std::make_shared<double>(0.0);
    c->add_option("--port", cfg->listen_port, "command port z1_ctrl listens on")->capture_default_str();
    c->add_option("--reply-port", cfg->reply_port, "state port the SDK listens on (0 = reply to sender)")
        ->capture_default_str();
    c->add_option("--tau", cfg->tau_s, "first-order joint lag, s")->capture_default_str()->check(CLI::PositiveNumber);
    c->add_option("--rate", cfg->rate_hz, "state rate, Hz")->capture_default_str()->check(CLI::Range(10.0, 2000.0));
    c->add_option("--seconds", *seconds, "stop after this long (0 = until Ctrl-C)")->capture_default_str();
    c->callback([=] { emulate(*cfg, *seconds); });
  }
  {
    auto* c = robot->add_subcommand("z1-check", "connect to z1_ctrl, hold the arm, print the state rate and joints");
    auto cfg = std::make_shared<Z1Config>();
    auto seconds = std::make_shared<double>(1.0);
    c->add_option("--host", cfg->host, "z1_ctrl's address")->capture_default_str();
    c->add_option("--port", cfg->ctrl_port, "z1_ctrl's command port")->capture_default_str();
    c->add_option("--state-port", cfg->state_port, "our state port (0 = ephemeral)")->capture_default_str();
    c->add_option("--seconds", *seconds, "how long to measure")->capture_default_str();
    c->callback([=] { check(*cfg, *seconds); });
  }
});
