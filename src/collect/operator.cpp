// The human-like operator: see operator.h for what it models and why.
#include "clap/collect/operator.h"

#include <algorithm>
#include <cmath>

#include "clap/sim/sim_robot.h"
#include "clap/tasks/task_layout.h"

namespace clap::collect {

using tasks::ExpertPhase;

namespace {

constexpr double kDt = 1.0 / kControlHz;
// A placement correction's stillness over the set-down point before the
// descent: long enough for a carried block to stop swinging.
constexpr int kPlaceSettleTicks = 6;

double min_jerk(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
}
// A horizontal offset is in force (the operator's offsets are horizontal).
bool off_xy(const Vec3& v) { return v.x != 0 || v.y != 0; }
// A segment that lowers the cup (not a horizontal alignment leg).
bool goes_down(const tasks::ExpertSegment& s) { return s.to.z < s.from.z - 0.001; }
Vec3 add(const Vec3& a, const Vec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 sub(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 lerp(const Vec3& a, const Vec3& b, double u) {
  return {a.x + (b.x - a.x) * u, a.y + (b.y - a.y) * u, a.z + (b.z - a.z) * u};
}
double uniform(Rng& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
double normal(Rng& rng, double sd) { return std::normal_distribution<double>(0.0, sd)(rng); }

// Solves the 6x6 system (J^T J + l^2 I) dq = J^T e by Gaussian elimination.
JointVector damped_step(const std::array<std::array<double, kNumArmJoints>, 6>& J,
                        const std::array<double, 6>& e, double lambda) {
  double A[6][7];
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      double s = 0;
      for (int r = 0; r < 6; ++r) s += J[r][i] * J[r][j];
      A[i][j] = s + (i == j ? lambda * lambda : 0.0);
    }
    double b = 0;
    for (int r = 0; r < 6; ++r) b += J[r][i] * e[r];
    A[i][6] = b;
  }
  for (int c = 0; c < 6; ++c) {
    int p = c;
    for (int r = c + 1; r < 6; ++r)
      if (std::fabs(A[r][c]) > std::fabs(A[p][c])) p = r;
    std::swap(A[c], A[p]);
    for (int r = 0; r < 6; ++r) {
      if (r == c || A[c][c] == 0) continue;
      const double f = A[r][c] / A[c][c];
      for (int k = c; k < 7; ++k) A[r][k] -= f * A[c][k];
    }
  }
  JointVector dq{};
  for (int i = 0; i < 6; ++i) dq[i] = A[i][i] != 0 ? A[i][6] / A[i][i] : 0.0;
  return dq;
}

}  // namespace

double off_centre_limit_m(double lip_radius_m) {
  // Past this the lip overhangs the edge and leaks (DESIGN §3).
  return std::max(0.0, tasks::kHalfEdgeM - lip_radius_m);
}

HumanLikeOperator::HumanLikeOperator(const sim::SimRobot& robot, OperatorConfig config)
    : robot_(robot), config_(std::move(config)), rng_(derive_seed(config_.seed, "operator")),
      tool_(robot.config().tool) {}

void HumanLikeOperator::on_segment(tasks::ExpertSegment& s, Rng& /*expert_rng*/) {
  phase_ = s.phase;
  block_ = s.block;
  tick_ = 0;
  keys_.clear();
  start_ = end_ = {};
  switch (s.phase) {
    case ExpertPhase::kApproach: {
      if (s.block != contact_block_) {  // a new block (approaches come in one or two legs)
        contact_block_ = s.block;
        residual_ = {};
        contact_ = {};
        if (config_.contact_offset_m > 0 && s.block >= 0) {
          // The press point, in the block's frame, turned into the world by its yaw.
          const double yaw = tasks::yaw_of(robot_.block_pose(s.block)) + config_.contact_direction_rad;
          contact_ = {config_.contact_offset_m * std::cos(yaw), config_.contact_offset_m * std::sin(yaw), 0};
        }
        miss_ = {};
        retried_ = false;
        if (config_.miss_offset_m > 0 && s.block >= 0) {
          const double a = uniform(rng_, -M_PI, M_PI);
          miss_ = {config_.miss_offset_m * std::cos(a), config_.miss_offset_m * std::sin(a), 0};
        }
        hover_ = {};
        if (config_.hover_offset_m > 0 && s.block >= 0) {
          const double a = uniform(rng_, -M_PI, M_PI);
          hover_ = {config_.hover_offset_m * std::cos(a), config_.hover_offset_m * std::sin(a), 0};
        }
        ++block_index_;
        place_hover_ = {};
        if (config_.place_hover_offset_m > 0 && s.block >= 0 && block_index_ == config_.place_correction_block) {
          const double a = uniform(rng_, -M_PI, M_PI);
          place_hover_ = {config_.place_hover_offset_m * std::cos(a), config_.place_hover_offset_m * std::sin(a), 0};
          place_corrected_block_ = s.block;
        }
        set_down_ = {};
        if (s.block >= 0 && block_index_ >= 0 && block_index_ < int(config_.set_down_offsets.size()))
          set_down_ = config_.set_down_offsets[std::size_t(block_index_)];
      }
      start_ = current_;
      end_ = add(add(contact_, miss_), hover_);
      break;
    }
    case ExpertPhase::kDescend:
      if (off_xy(hover_)) {
        // The approach ended off: the way down moves back over the press point.
        start_ = add(add(contact_, miss_), hover_);
        end_ = add(contact_, miss_);
        const int dwell = int(std::lround(config_.hover_dwell_s / kDt));
        if (dwell > 0) {
          // Rest at the off hover first, then go down and back as above.
          keys_.push_back({0, add(s.from.position(), start_)});
          keys_.push_back({dwell, add(s.from.position(), start_)});
          keys_.push_back({dwell + std::max(1, s.ticks), add(s.to.position(), end_)});
          s.ticks = keys_.back().tick;
        }
        hover_ = {};
        break;
      }
      if (retried_) {
        // The re-press starts from the measured pose (the miss included), so
        // the offset grows from nothing to the contact point: a move back over it.
        start_ = {};
        end_ = contact_;
        break;
      }
      [[fallthrough]];
    case ExpertPhase::kPress:
    case ExpertPhase::kWaitSeal:
      start_ = end_ = add(contact_, miss_);
      break;
    case ExpertPhase::kRetryLift:
      // The expert plans the lift from the measured pose, which already has the
      // offset in it; after it the miss is spent.
      miss_ = {};
      retried_ = true;
      break;
    case ExpertPhase::kTransport:
      // A placement correction: the carry ends off the set-down point; a
      // block set down off its slot, the same without the move back.
      if (off_xy(place_hover_) || off_xy(set_down_)) {
        start_ = current_;
        end_ = add(place_hover_, set_down_);
      }
      break;
    case ExpertPhase::kHover:
      start_ = end_ = add(place_hover_, set_down_);
      break;
    // kLift starts from the tool's measured pose (offset included): nothing to add.
    case ExpertPhase::kPlaceDescend: {
      if (off_xy(place_hover_)) {
        // The expert's horizontal alignment leg keeps the cup off. Before the
        // way down onto the support the block is moved over the set-down point
        // at the hover's height and let settle: the hover is a few millimetres
        // above the support, so a correction made while going down would
        // touch down before it ended and drag the block.
        start_ = end_ = place_hover_;
        if (goes_down(s)) {
          const Vec3 from = s.from.position();
          const Vec3 down = s.to.position();
          const Vec3 over{down.x, down.y, from.z};
          int t = int(std::lround(uniform(rng_, config_.correction_s_min, config_.correction_s_max) / kDt));
          keys_.push_back({0, add(from, place_hover_)});
          keys_.push_back({t, over});
          t += kPlaceSettleTicks;
          keys_.push_back({t, over});
          t += std::max(8, s.ticks);
          keys_.push_back({t, down});
          s.ticks = t;
          place_hover_ = {};
        }
        break;
      }
      if (off_xy(set_down_)) {
        // Set down where it was carried to, off the point, without hunting.
        start_ = end_ = set_down_;
        break;
      }
      // Only the descent onto the support hunts (not the horizontal alignment leg).
      if (!config_.hunt || !goes_down(s)) break;
      // Forward: hunt around the set-down pose P before setting the block down.
      const std::size_t idx = std::min<std::size_t>(std::size_t(placements_), config_.hunt_median_s.size() - 1);
      const double median = config_.hunt_median_s.empty() ? 0.0 : config_.hunt_median_s[idx];
      const double hunt_s = median * std::exp(normal(rng_, config_.hunt_log_sigma));
      hunting_s_.push_back(hunt_s);
      ++placements_;
      residual_ = {normal(rng_, config_.residual_error_m), normal(rng_, config_.residual_error_m), 0};
      const Vec3 from = s.from.position();
      const Vec3 p = add(s.to.position(), residual_);
      auto hover_point = [&](double err) {
        const double a = uniform(rng_, -M_PI, M_PI);
        return Vec3{p.x + err * std::cos(a), p.y + err * std::sin(a),
                    p.z + config_.hunt_height_m * uniform(rng_, 0.3, 1.0)};
      };
      double err = config_.hunt_error_m;
      int t = std::max(1, s.ticks);  // the nominal descent, now to the first hover point
      keys_.push_back({0, from});
      keys_.push_back({t, hover_point(err)});
      const int hunt_ticks = int(std::lround(hunt_s / kDt));
      while (t < std::max(1, s.ticks) + hunt_ticks) {
        t += int(std::lround(uniform(rng_, config_.pause_s_min, config_.pause_s_max) / kDt));
        keys_.push_back({t, keys_.back().offset});  // pause (tremor still acts)
        err *= config_.hunt_shrink;
        t += int(std::lround(uniform(rng_, config_.correction_s_min, config_.correction_s_max) / kDt));
        keys_.push_back({t, hover_point(err)});     // a correction
      }
      t += std::max(8, s.ticks / 2);                // the final, careful set-down
      keys_.push_back({t, p});
      s.ticks = t;
      break;
    }
    case ExpertPhase::kRelease:
      start_ = end_ = add(residual_, set_down_);
      break;
    case ExpertPhase::kRetreat:
      start_ = add(residual_, set_down_);
      break;
    default:
      break;
  }
  ticks_ = std::max(1, s.ticks);
}

Vec3 HumanLikeOperator::offset_at(int tick) const {
  return lerp(start_, end_, min_jerk(double(tick) / double(ticks_)));
}

robot::Action HumanLikeOperator::translate(const robot::Action& action, const Vec3& offset) const {
  if (offset.x == 0 && offset.y == 0 && offset.z == 0) return action;
  // Move the tool by `offset`, keeping its orientation: a few damped
  // least-squares steps on the geometric Jacobian from the expert's solution.
  const kinematics::Transform want0 = kinematics::forward_kinematics(action.q_target, kinematics::Frame::kTool, tool_);
  const Vec3 target = add(want0.position, offset);
  JointVector q = action.q_target;
  for (int it = 0; it < 4; ++it) {
    const kinematics::Transform now = kinematics::forward_kinematics(q, kinematics::Frame::kTool, tool_);
    const Vec3 ep = sub(target, now.position);
    // Orientation error: 0.5 * sum_i (r_i x r_want_i) over the rotation's columns.
    std::array<double, 3> ew{0, 0, 0};
    for (int c = 0; c < 3; ++c) {
      const double a[3] = {now.rotation[0][c], now.rotation[1][c], now.rotation[2][c]};
      const double b[3] = {want0.rotation[0][c], want0.rotation[1][c], want0.rotation[2][c]};
      ew[0] += 0.5 * (a[1] * b[2] - a[2] * b[1]);
      ew[1] += 0.5 * (a[2] * b[0] - a[0] * b[2]);
      ew[2] += 0.5 * (a[0] * b[1] - a[1] * b[0]);
    }
    const std::array<double, 6> e{ep.x, ep.y, ep.z, ew[0], ew[1], ew[2]};
    const JointVector dq = damped_step(kinematics::jacobian(q, kinematics::Frame::kTool, tool_), e, 0.01);
    for (int j = 0; j < kNumArmJoints; ++j) q[j] += dq[j];
  }
  robot::Action out = action;
  out.q_target = kinematics::clamp_to_limits(q);
  return out;
}

void HumanLikeOperator::on_tick(robot::Action& action, ExpertPhase phase, Rng& /*expert_rng*/) {
  const int k = std::min(++tick_, ticks_);
  robot::Action a = action;
  if (phase == phase_) {
    if (!keys_.empty()) {
      // Hunting: the desired tool position from the keyframes, as an offset
      // from where the expert's own (stretched) path puts the tool now.
      std::size_t i = 1;
      while (i + 1 < keys_.size() && keys_[i].tick < k) ++i;
      const Key& a0 = keys_[i - 1];
      const Key& a1 = keys_[i];
      const double u = a1.tick > a0.tick ? double(k - a0.tick) / double(a1.tick - a0.tick) : 1.0;
      const Vec3 want = lerp(a0.offset, a1.offset, min_jerk(u));
      const Vec3 now = kinematics::forward_kinematics(a.q_target, kinematics::Frame::kTool, tool_).position;
      current_ = sub(want, now);
    } else {
      current_ = offset_at(k);
    }
    a = translate(a, current_);
  }
  // Tremor: first-order low-pass of white noise, unit-variance scaled to tremor_rad.
  const double alpha = std::exp(-2.0 * M_PI * config_.tremor_hz * kDt);
  const double gain = std::sqrt(1.0 - alpha * alpha);
  for (int j = 0; j < kNumArmJoints; ++j) {
    tremor_[j] = alpha * tremor_[j] + gain * normal(rng_, config_.tremor_rad);
    a.q_target[j] += tremor_[j];
  }
  a.q_target = kinematics::clamp_to_limits(a.q_target);
  // Latency: the follower executes what the leader read latency_ticks ago.
  fifo_.push_back(a);
  if (int(fifo_.size()) > config_.latency_ticks) {
    action = fifo_.front();
    fifo_.pop_front();
  } else {
    action = fifo_.front();
  }
}

}  // namespace clap::collect
