#include "clap/policy/suction_timing.h"

#include <stdexcept>

#include "clap/policy/transforms.h"

namespace clap::policy {

void add_suction_timing(Policy& policy, const data::Episode& episode, int max_lead,
                        SuctionTiming& timing) {
  if (max_lead < 0) throw std::invalid_argument("add_suction_timing: max_lead must be >= 0");
  if (timing.first_suck_step.size() < static_cast<std::size_t>(max_lead) + 1)
    timing.first_suck_step.resize(static_cast<std::size_t>(max_lead) + 1);
  constexpr auto kSuck = static_cast<std::uint8_t>(SuctionCode::kSuck);
  const auto& codes = episode.action_suction;
  for (std::size_t edge = 1; edge < codes.size(); ++edge) {
    if (codes[edge] != kSuck || codes[edge - 1] == kSuck) continue;
    ++timing.edges;
    for (std::size_t lead = 0; lead <= static_cast<std::size_t>(max_lead) && lead <= edge; ++lead) {
      const ActionChunk chunk = policy.infer(observation_from_episode(episode, edge - lead));
      std::size_t k = 0;
      while (k < chunk.actions.size() && chunk.actions[k].suction != SuctionCode::kSuck) ++k;
      timing.first_suck_step[lead].push_back(static_cast<double>(k));
    }
  }
}

}  // namespace clap::policy
