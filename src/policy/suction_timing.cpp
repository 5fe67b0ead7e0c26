#include "clap/policy/suction_timing.h"

#include <cmath>
#include <stdexcept>

#include "clap/kinematics/z1_kinematics.h"
#include "clap/policy/transforms.h"

namespace clap::policy {

void add_suction_timing(Policy& policy, const data::Episode& episode, int max_lead,
                        SuctionTiming& timing) {
  if (max_lead < 0) throw std::invalid_argument("add_suction_timing: max_lead must be >= 0");
  const auto leads = static_cast<std::size_t>(max_lead) + 1;
  for (auto* per_lead : {&timing.first_suck_step, &timing.landing_lateral_m, &timing.landing_vertical_m})
    if (per_lead->size() < leads) per_lead->resize(leads);
  const auto tip = [](const JointVector& joints) {
    return kinematics::forward_kinematics(joints, kinematics::Frame::kTool).position;
  };
  constexpr auto kSuck = static_cast<std::uint8_t>(SuctionCode::kSuck);
  const auto& codes = episode.action_suction;
  for (std::size_t edge = 1; edge < codes.size(); ++edge) {
    if (codes[edge] != kSuck || codes[edge - 1] == kSuck) continue;
    ++timing.edges;
    const auto pressed = tip(episode.action_arm[edge]);
    for (std::size_t lead = 0; lead <= static_cast<std::size_t>(max_lead) && lead <= edge; ++lead) {
      const ActionChunk chunk = policy.infer(observation_from_episode(episode, edge - lead));
      std::size_t k = 0;
      while (k < chunk.actions.size() && chunk.actions[k].suction != SuctionCode::kSuck) ++k;
      timing.first_suck_step[lead].push_back(static_cast<double>(k));
      if (k == chunk.actions.size()) continue;  // no press planned in this chunk
      const auto aimed = tip(chunk.actions[k].q_target);
      timing.landing_lateral_m[lead].push_back(std::hypot(aimed.x - pressed.x, aimed.y - pressed.y));
      timing.landing_vertical_m[lead].push_back(aimed.z - pressed.z);
    }
  }
}

}  // namespace clap::policy
