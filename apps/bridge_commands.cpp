// `clap bridge ...`: the openpi pi0 / pi0.5 policy-server bridge.
//   clap bridge openpi-check [--host 127.0.0.1] [--port 8000] [--timeout 5]
//       GET /healthz, then connect and print the server's metadata as JSON
#include <cstdio>

#include "clap/bridge/openpi_client.h"
#include "command_registry.h"

namespace {
using clap::cli::CommandError;
using namespace clap::bridge;

void openpi_check(const OpenPiConfig& cfg) {
  try {
    const bool healthy = openpi_healthy(cfg.host, cfg.port, cfg.timeout_s);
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
}  // namespace

CLAP_REGISTER_COMMANDS(bridge, [](CLI::App& app) {
  auto* bridge = app.add_subcommand("bridge", "the openpi pi0 / pi0.5 policy-server bridge");
  bridge->require_subcommand(1);
  auto* c = bridge->add_subcommand("openpi-check", "health and metadata of an openpi policy server");
  auto cfg = std::make_shared<OpenPiConfig>();
  c->add_option("--host", cfg->host, "server address")->capture_default_str();
  c->add_option("--port", cfg->port, "server port (serve_policy.py: 8000)")->capture_default_str();
  c->add_option("--timeout", cfg->timeout_s, "connect / reply timeout, s")->capture_default_str();
  c->callback([=] { openpi_check(*cfg); });
});
