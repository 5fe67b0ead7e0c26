// `clap bridge ...`: the openpi pi0 / pi0.5 policy-server bridge.
//   clap bridge openpi-check [--host 127.0.0.1] [--port 8000] [--timeout 5]
//       GET /healthz, then connect and print the server's metadata as JSON
//   clap bridge serve-fake [--host 127.0.0.1] [--port 8000] [--dtype <f4] [--horizon 50] [--seconds S]
//       a fake openpi policy server (fixed action rule, fake_openpi_server.h) for tests without a GPU
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <thread>

#include "clap/bridge/fake_openpi_server.h"

#include "clap/bridge/openpi_client.h"
#include "command_registry.h"

namespace {
using clap::cli::CommandError;
using namespace clap::bridge;

void openpi_check(const OpenPiConfig& cfg) {
  try {
    const bool healthy = openpi_healthy(cfg.host, cfg.port, cfg.connect_timeout_s);
    std::printf("health (GET /healthz on %s:%u): %s\n", cfg.host.c_str(), cfg.port, healthy ? "OK" : "not OK");
    OpenPiClient client(cfg);
    std::printf("metadata from %s:\n%s\n", cfg.address().c_str(), to_json_text(client.metadata()).c_str());
    if (!healthy) throw CommandError("openpi server at " + cfg.address() + " is not healthy");
  } catch (const OpenPiError& e) {
    throw CommandError(e.what());
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
}
std::atomic<bool> g_stop{false};
void on_sigint(int) { g_stop = true; }

void serve_fake(const FakeServerOptions& o, double seconds) {
  std::unique_ptr<FakeOpenPiServer> server;
  try {
    server = std::make_unique<FakeOpenPiServer>(o);
  } catch (const std::exception& e) {
    throw CommandError(e.what());
  }
  std::signal(SIGINT, on_sigint);
  std::printf("fake openpi server on ws://%s:%u/ (actions %d x %d, %s); Ctrl-C stops\n", o.host.c_str(), server->port(),
              o.horizon, o.action_dim, o.dtype.c_str());
  std::fflush(stdout);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds > 0 ? seconds : 1e9);
  while (!g_stop && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::printf("connections %d, requests %d\n", server->connections(), server->requests());
}
}  // namespace

CLAP_REGISTER_COMMANDS(bridge, [](CLI::App& app) {
  auto* bridge = app.add_subcommand("bridge", "the openpi pi0 / pi0.5 policy-server bridge");
  bridge->require_subcommand(1);
  auto* c = bridge->add_subcommand("openpi-check", "health and metadata of an openpi policy server");
  auto cfg = std::make_shared<OpenPiConfig>();
  c->add_option("--host", cfg->host, "server address")->capture_default_str();
  c->add_option("--port", cfg->port, "server port (serve_policy.py: 8000)")->capture_default_str();
  c->add_option("--timeout", cfg->connect_timeout_s, "connect / handshake / metadata timeout, s")->capture_default_str();
  c->callback([=] { openpi_check(*cfg); });

  auto* f = bridge->add_subcommand("serve-fake", "a fake openpi policy server (fixed action rule) on this machine");
  auto opts = std::make_shared<FakeServerOptions>();
  opts->port = 8000;
  auto seconds = std::make_shared<double>(0.0);
  f->add_option("--host", opts->host, "address to listen on")->capture_default_str();
  f->add_option("--port", opts->port, "port (0 = ephemeral)")->capture_default_str();
  f->add_option("--dtype", opts->dtype, "numpy dtype of the actions (<f4, <f8, >f8, <f2)")->capture_default_str();
  f->add_option("--horizon", opts->horizon, "actions per reply (H)")->capture_default_str();
  f->add_option("--action-dim", opts->action_dim, "action width (D, pi0 pads to 32)")->capture_default_str();
  f->add_option("--seconds", *seconds, "stop after this long (0 = until Ctrl-C)")->capture_default_str();
  f->callback([=] { serve_fake(*opts, *seconds); });
});
