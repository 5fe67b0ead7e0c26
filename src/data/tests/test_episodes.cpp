#include "test_episodes.h"

namespace clap::data::testing {

Episode make_episode(std::size_t T, int w, int h, int per_frame, int blocks) {
  Episode e;
  e.meta.task = "P2";
  e.meta.instruction = "stack the blocks on the pad";
  e.meta.direction = Direction::kReverse;
  e.meta.segment = SegmentKind::kPlace;
  e.meta.placement = ContactPlacement::kOffCentre;
  e.meta.seed = 0xDEADBEEFCAFEull;
  e.meta.colours = "poly";
  e.meta.sim = true;
  e.meta.reversed = false;
  e.meta.software_version = "test";
  for (std::size_t t = 0; t < T; ++t) {
    e.time_s.push_back(double(t) / 30.0);
    JointVector q{};
    for (int j = 0; j < kNumArmJoints; ++j) q[j] = double(t) + 0.1 * j;
    e.qpos.push_back(q);
    JointVector a = q;
    for (double& v : a) v += 0.5;
    e.action_arm.push_back(a);
    const bool suck = t >= T / 3 && t < 2 * T / 3;
    e.action_suction.push_back(suck ? 2 : 1);
    e.suction_command.push_back(suck ? 2 : 1);
    e.contact_regime.push_back(suck ? CLAP_REGIME_SEALED : CLAP_REGIME_OPEN);
    e.u.push_back(suck ? 0.f : 1.f);
    std::vector<float> row;
    for (int k = 0; k < 6 + 4 * blocks; ++k) row.push_back(float(t) * 100.f + float(k));
    e.privileged_state.push_back(row);
    for (int k = 0; k < per_frame; ++k) {
      e.pressure.t_us.push_back(std::int64_t(t) * 33333 + k * 3333);
      e.pressure.voltage_v.push_back(suck ? 0.001f * float(k) : 0.3f + 0.001f * float(k));
      e.pressure.regime.push_back(suck ? CLAP_REGIME_SEALED : CLAP_REGIME_OPEN);
    }
  }
  for (const char* cam : {"third_person", "wrist"}) {
    ImageSequence seq;
    seq.width = w;
    seq.height = h;
    const int salt = cam[0] == 'w' ? 7 : 0;
    for (std::size_t t = 0; t < T; ++t)
      for (int i = 0; i < w * h * 3; ++i) seq.frames.push_back(std::uint8_t((t * 31 + i + salt) & 0xFF));
    e.images[cam] = std::move(seq);
  }
  return e;
}

}  // namespace clap::data::testing
