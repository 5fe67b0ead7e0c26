// `clap`: one binary, one subcommand per capability. See `clap --help`.
#include <algorithm>
#include <cstdio>
#include <exception>

#include "command_registry.h"

namespace clap::cli {
std::vector<Registration>& registry() {
  static std::vector<Registration> r;
  return r;
}
}  // namespace clap::cli

int main(int argc, char** argv) {
  CLI::App app{"CLAP: closed-loop alignment with pressure for precise suction manipulation"};
  app.set_version_flag("--version", std::string(CLAP_VERSION));
  app.require_subcommand(1);
  auto& regs = clap::cli::registry();
  std::sort(regs.begin(), regs.end(),
            [](const auto& a, const auto& b) { return std::string(a.name) < b.name; });
  for (auto& r : regs) r.add(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const clap::cli::CommandError& e) {
    std::fprintf(stderr, "clap: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "clap: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
