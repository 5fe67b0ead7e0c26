// Synthetic episodes for the policy's tests and benchmarks (see synthetic.h).
#include "clap/policy/synthetic.h"

#include <random>

namespace clap::policy {

data::Episode synthetic_episode(std::uint64_t seed, int T, int size, data::SegmentKind segment) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> q0(-0.5, 0.5), vel(-0.01, 0.01);
  data::Episode ep;
  ep.meta.task = "P1";
  ep.meta.instruction = "place the block on the pad";
  ep.meta.seed = seed;
  ep.meta.segment = segment;
  JointVector q{}, v{};
  for (int j = 0; j < kNumArmJoints; ++j) q[j] = q0(rng), v[j] = vel(rng);
  const int t_suck = T / 2;
  auto& head = ep.images["third_person"];
  auto& wrist = ep.images["wrist"];
  head.width = head.height = wrist.width = wrist.height = size;
  for (int t = 0; t < T; ++t) {
    JointVector qt{}, qn{};
    for (int j = 0; j < kNumArmJoints; ++j) qt[j] = q[j] + v[j] * t, qn[j] = q[j] + v[j] * (t + 1);
    ep.time_s.push_back(t / 30.0);
    ep.qpos.push_back(qt);
    ep.action_arm.push_back(qn);
    ep.action_suction.push_back(t >= t_suck ? 2 : 1);
    ep.suction_command.push_back(t >= t_suck + 1 ? 2 : 1);
    const bool sealed = t >= t_suck + 2;
    ep.contact_regime.push_back(sealed ? CLAP_REGIME_SEALED : CLAP_REGIME_OPEN);
    ep.u.push_back(sealed ? 0.0f : 1.0f);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        const bool bar = y < size / 4 && x < (t + 1) * size / T;
        for (int c = 0; c < 3; ++c) {
          head.frames.push_back(bar ? 230 : static_cast<std::uint8_t>(40 + 10 * c));
          wrist.frames.push_back(sealed ? 20 : 200);
        }
      }
    ep.privileged_state.push_back({static_cast<float>(t) / T, 0.1f, 0.2f, 0.3f, 0.0f, 0.0f,
                                   0.4f, 0.5f, 0.04f, static_cast<float>(seed % 3)});
  }
  return ep;
}

}  // namespace clap::policy
