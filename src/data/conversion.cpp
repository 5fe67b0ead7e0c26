// Time reversal (eq. 8) and subsampling. See conversion.h for the rules.
#include "clap/data/conversion.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace clap::data {

namespace {

constexpr std::uint8_t kSuck = std::uint8_t(SuctionCode::kSuck);
constexpr std::uint8_t kRelease = std::uint8_t(SuctionCode::kRelease);
constexpr std::uint8_t kSealed = CLAP_REGIME_SEALED;

void check_consistent(const Episode& e, const char* who) {
  const std::size_t T = e.length();
  if (T == 0) throw std::invalid_argument(std::string(who) + ": episode has no frames");
  if (e.time_s.size() != T || e.action_arm.size() != T || e.action_suction.size() != T ||
      e.suction_command.size() != T || e.contact_regime.size() != T || e.u.size() != T ||
      (!e.privileged_state.empty() && e.privileged_state.size() != T)) {
    throw std::invalid_argument(std::string(who) + ": per-frame fields differ in length");
  }
  for (const auto& [cam, seq] : e.images) {
    if (seq.size() != T) throw std::invalid_argument(std::string(who) + ": camera " + cam + " has the wrong frame count");
  }
}

template <typename V>
void reverse_in_place(V& v) {
  std::reverse(v.begin(), v.end());
}

void reverse_frames(ImageSequence& seq) {
  const std::size_t n = std::size_t(seq.width) * seq.height * 3;
  const std::size_t T = seq.size();
  std::vector<std::uint8_t> out(seq.frames.size());
  for (std::size_t t = 0; t < T; ++t)
    std::copy_n(seq.frames.begin() + (T - 1 - t) * n, n, out.begin() + t * n);
  seq.frames = std::move(out);
}

int median(std::vector<int> v) {
  if (v.empty()) return -1;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// [first, last] runs where pred holds.
template <typename P>
std::vector<std::pair<std::size_t, std::size_t>> runs(std::size_t n, P pred) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (std::size_t t = 0; t < n;) {
    if (!pred(t)) {
      ++t;
      continue;
    }
    std::size_t b = t;
    while (b + 1 < n && pred(b + 1)) ++b;
    out.emplace_back(t, b);
    t = b + 1;
  }
  return out;
}

// The seal-timing rule of conversion.h on an already time-reversed episode:
// the regime stays as recorded, the command edges move so that the regime
// lags them by the forward delays.
void rederive_seal_timing(Episode& r, int d_seal, int d_vent) {
  const std::size_t T = r.length();
  const auto sealed_runs = runs(T, [&](std::size_t t) { return r.contact_regime[t] == kSealed; });
  if (sealed_runs.empty()) return;  // nothing held: the command is time-symmetric as recorded
  std::vector<std::uint8_t> command = r.suction_command;
  // Suck runs that overlap a sealed run are replaced by the rule; others stay.
  for (const auto& [s0, s1] : runs(T, [&](std::size_t t) { return command[t] == kSuck; })) {
    bool overlaps = false;
    for (const auto& [a, b] : sealed_runs) overlaps |= !(b < s0 || s1 < a);
    if (overlaps) std::fill(command.begin() + s0, command.begin() + s1 + 1, kRelease);
  }
  for (const auto& [a, b] : sealed_runs) {
    // Suck comes into force d_seal frames before the seal (none before frame 0:
    // a run from frame 0 was sealed before the episode began) ...
    const std::size_t on = a >= std::size_t(d_seal) ? a - std::size_t(d_seal) : 0;
    // ... and release d_vent frames before the line reads unsealed (a run to
    // the last frame is still held at the end).
    const std::size_t off = b + 1 >= T ? T - 1 : (b >= std::size_t(d_vent) ? b - std::size_t(d_vent) : 0);
    if (off + 1 > on) std::fill(command.begin() + on, command.begin() + off + 1, kSuck);
  }
  r.suction_command = command;
  for (std::size_t t = 0; t < T; ++t) r.action_suction[t] = t + 1 < T ? command[t + 1] : command[t];
}

}  // namespace

SealTiming measure_seal_timing(const Episode& e) {
  const std::size_t T = std::min(e.suction_command.size(), e.contact_regime.size());
  std::vector<int> seal, vent;
  for (std::size_t t = 1; t < T; ++t) {
    const bool onset = e.suction_command[t] == kSuck && e.suction_command[t - 1] != kSuck;
    const bool offset = e.suction_command[t] != kSuck && e.suction_command[t - 1] == kSuck;
    if (onset) {  // frames from "suck in force" to the first sealed frame, while suck lasts
      for (std::size_t k = t; k < T && e.suction_command[k] == kSuck; ++k) {
        if (e.contact_regime[k] == kSealed) {
          seal.push_back(int(k - t));
          break;
        }
      }
    }
    if (offset && e.contact_regime[t - 1] == kSealed) {  // a held block let go
      for (std::size_t k = t; k < T && e.suction_command[k] != kSuck; ++k) {
        if (e.contact_regime[k] != kSealed) {
          vent.push_back(int(k - t));
          break;
        }
      }
    }
  }
  return {median(seal), median(vent)};
}

Episode reverse_episode(const Episode& e, const ReversalConfig& config) {
  check_consistent(e, "reverse_episode");
  const std::size_t T = e.length();
  Episode r = e;
  r.meta.reversed = !e.meta.reversed;
  // eq. (8): q~_t = q_{T-t}; every per-frame observation goes with it.
  reverse_in_place(r.qpos);
  reverse_in_place(r.suction_command);
  reverse_in_place(r.contact_regime);
  reverse_in_place(r.u);
  reverse_in_place(r.privileged_state);
  for (auto& [cam, seq] : r.images) reverse_frames(seq);
  // a_arm_t = q~_{t+1}; the last frame holds its pose.
  for (std::size_t t = 0; t < T; ++t) r.action_arm[t] = r.qpos[std::min(t + 1, T - 1)];
  // Suction codes as recorded: the code executed at t is the one in force at t+1.
  for (std::size_t t = 0; t < T; ++t)
    r.action_suction[t] = t + 1 < T ? r.suction_command[t + 1] : r.suction_command[t];
  // Times run forward on the same clock: x' = t_first + t_last - x.
  const double t_first = e.time_s.front(), t_last = e.time_s.back();
  for (std::size_t t = 0; t < T; ++t) r.time_s[t] = t_first + t_last - e.time_s[T - 1 - t];
  const std::int64_t mirror_us = std::llround((t_first + t_last) * 1e6);
  reverse_in_place(r.pressure.t_us);
  reverse_in_place(r.pressure.voltage_v);
  reverse_in_place(r.pressure.regime);
  for (auto& t : r.pressure.t_us) t = mirror_us - t;

  if (config.rederive_seal_timing) {
    const SealTiming measured = measure_seal_timing(e);
    const int d_seal = measured.seal_delay_frames >= 0 ? measured.seal_delay_frames
                                                        : config.default_seal_delay_frames;
    const int d_vent = measured.vent_delay_frames >= 0 ? measured.vent_delay_frames
                                                        : config.default_vent_delay_frames;
    rederive_seal_timing(r, std::max(0, d_seal), std::max(0, d_vent));
  }
  return r;
}

Episode subsample_episode(const Episode& e, int stride) {
  if (stride < 1) throw std::invalid_argument("subsample_episode: stride must be >= 1, got " + std::to_string(stride));
  check_consistent(e, "subsample_episode");
  if (stride == 1) return e;
  const std::size_t T = e.length();
  const std::size_t S = std::size_t(stride);
  const std::size_t N = subsampled_length(T, stride);
  Episode s;
  s.meta = e.meta;
  s.pressure = e.pressure;
  for (std::size_t i = 0; i < N; ++i) {
    const std::size_t t = i * S;
    const std::size_t next = std::min((i + 1) * S, T - 1);  // the next kept frame (or the last)
    s.time_s.push_back(e.time_s[t]);
    s.qpos.push_back(e.qpos[t]);
    s.action_arm.push_back(i + 1 < N ? e.qpos[next] : e.qpos[t]);
    // The code in force at the next kept frame: executed by the last action before it.
    s.action_suction.push_back(i + 1 < N ? e.action_suction[next - 1] : e.action_suction[t]);
    s.suction_command.push_back(e.suction_command[t]);
    s.contact_regime.push_back(e.contact_regime[t]);
    s.u.push_back(e.u[t]);
    if (!e.privileged_state.empty()) s.privileged_state.push_back(e.privileged_state[t]);
  }
  for (const auto& [cam, seq] : e.images) {
    ImageSequence out;
    out.width = seq.width;
    out.height = seq.height;
    const std::size_t n = std::size_t(seq.width) * seq.height * 3;
    out.frames.reserve(N * n);
    for (std::size_t i = 0; i < N; ++i)
      out.frames.insert(out.frames.end(), seq.frames.begin() + i * S * n,
                        seq.frames.begin() + (i * S + 1) * n);
    s.images[cam] = std::move(out);
  }
  return s;
}

}  // namespace clap::data
