// Dwell (Sec. III-D, Fig. 5b) and corpus statistics (Sec. IV-A).
#include "clap/data/analysis.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>

#include "clap/data/conversion.h"
#include "clap/data/episode_io.h"

namespace clap::data {

namespace {

constexpr std::uint8_t kSuck = std::uint8_t(SuctionCode::kSuck);
// A privileged_state row (episode.h): cup xyz, pad x y yaw, then per block x, y, z, yaw.
constexpr std::size_t kFirstBlockColumn = 6, kBlockColumns = 4;

double distance(const Vec3& a, const Vec3& b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

// Quantile by linear interpolation between order statistics (numpy's default).
double quantile_sorted(const std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const double pos = q * double(v.size() - 1);
  const std::size_t lo = std::size_t(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - double(lo)) * (v[hi] - v[lo]);
}

}  // namespace

Quartiles quartiles(std::vector<double> values) {
  Quartiles q;
  q.count = values.size();
  if (values.empty()) return q;
  std::sort(values.begin(), values.end());
  q.q25 = quantile_sorted(values, 0.25);
  q.median = quantile_sorted(values, 0.5);
  q.q75 = quantile_sorted(values, 0.75);
  return q;
}

std::vector<Placement> find_placements(const Episode& e, const ForwardKinematics& fk,
                                       const DwellConfig& config) {
  if (config.rate_hz <= 0 || config.radius_m <= 0)
    throw std::invalid_argument("find_placements: rate and radius must be positive");
  const std::size_t T = e.length();
  if (e.suction_command.size() != T || e.contact_regime.size() != T)
    throw std::invalid_argument("find_placements: per-frame fields differ in length");
  std::vector<Placement> out;
  std::vector<Vec3> p;
  for (std::size_t t = 1; t < T; ++t) {
    const bool release = e.suction_command[t - 1] == kSuck && e.suction_command[t] != kSuck;
    // Only a block that was held is placed: a missed grasp's release is no placement.
    if (!release || e.contact_regime[t - 1] != CLAP_REGIME_SEALED) continue;
    if (p.empty()) {
      p.reserve(T);
      for (const JointVector& q : e.qpos) p.push_back(fk(q));
    }
    Placement pl;
    pl.index = int(out.size());
    pl.release_frame = t;
    pl.release_point = p[t - 1];
    // tau_dwell: counted back from release while inside the ball (Sec. III-D).
    std::size_t inside = 0;
    for (std::size_t k = t; k-- > 0;) {
      if (distance(p[k], pl.release_point) > config.radius_m) break;
      ++inside;
    }
    pl.dwell_s = double(inside) / config.rate_hz;
    for (std::size_t k = t; k-- > 0;) pl.distance_before_release_m.push_back(distance(p[k], pl.release_point));
    out.push_back(std::move(pl));
  }
  return out;
}

DwellGroup analyse_dwell(const std::vector<const Episode*>& episodes, const std::string& label,
                         const ForwardKinematics& fk, const DwellConfig& config,
                         const GoalFunction& goals) {
  DwellGroup g;
  g.label = label;
  std::vector<std::vector<double>> by_index;
  std::vector<double> all, shares, goal_errors;
  const std::size_t steps = std::size_t(std::floor(config.window_s / config.curve_step_s)) + 1;
  std::vector<std::vector<double>> curve(steps);
  for (const Episode* e : episodes) {
    if (e->meta.segment != SegmentKind::kFull) continue;
    const auto placements = find_placements(*e, fk, config);
    if (placements.empty()) continue;
    ++g.episodes;
    double dwell_sum = 0;
    for (const Placement& pl : placements) {
      if (by_index.size() <= std::size_t(pl.index)) by_index.resize(std::size_t(pl.index) + 1);
      by_index[std::size_t(pl.index)].push_back(pl.dwell_s);
      all.push_back(pl.dwell_s);
      dwell_sum += pl.dwell_s;
      for (std::size_t s = 0; s < steps; ++s) {
        const std::size_t k = std::size_t(std::lround(double(s) * config.curve_step_s * config.rate_hz));
        if (k < pl.distance_before_release_m.size()) curve[s].push_back(pl.distance_before_release_m[k]);
      }
    }
    shares.push_back(dwell_sum / (double(e->length()) / config.rate_hz));
    if (goals && !e->privileged_state.empty()) {
      // Final block-to-goal distances.
      const std::vector<Vec3> goal = goals(*e);
      const auto& row = e->privileged_state.back();
      for (std::size_t b = 0; b < goal.size() && kFirstBlockColumn + kBlockColumns * b + 2 < row.size(); ++b) {
        const std::size_t c = kFirstBlockColumn + kBlockColumns * b;
        const Vec3 at{row[c], row[c + 1], row[c + 2]};
        goal_errors.push_back(distance(at, goal[b]));
      }
    }
  }
  for (auto& v : by_index) g.dwell_by_index.push_back(quartiles(v));
  g.dwell_all = quartiles(all);
  g.hesitation_share_median = quartiles(shares).median;
  g.goal_error_m = quartiles(goal_errors);
  for (std::size_t s = 0; s < steps; ++s) {
    if (curve[s].empty()) break;
    const Quartiles q = quartiles(curve[s]);
    g.curve_t_s.push_back(double(s) * config.curve_step_s);
    g.curve_median_m.push_back(q.median);
    g.curve_q25_m.push_back(q.q25);
    g.curve_q75_m.push_back(q.q75);
  }
  return g;
}

std::vector<ContactEvent> contact_events(const Episode& e, const ForwardKinematics& fk) {
  std::vector<ContactEvent> out;
  for (std::size_t t = 1; t < e.length(); ++t) {
    const bool was = e.suction_command[t - 1] == kSuck, is = e.suction_command[t] == kSuck;
    if (was == is) continue;
    // Where the tool was when the command changed: the frame before the edge.
    out.push_back({is, t, fk(e.qpos[t - 1])});
  }
  return out;
}

double convex_hull_area(std::vector<std::pair<double, double>> pts) {
  std::sort(pts.begin(), pts.end());
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  if (pts.size() < 3) return 0.0;
  auto cross = [](const auto& o, const auto& a, const auto& b) {
    return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
  };
  std::vector<std::pair<double, double>> hull(2 * pts.size());
  std::size_t k = 0;
  for (const auto& p : pts) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], p) <= 0) --k;
    hull[k++] = p;
  }
  for (std::size_t i = pts.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  hull.resize(k - 1);
  double area = 0;
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const auto& a = hull[i];
    const auto& b = hull[(i + 1) % hull.size()];
    area += a.first * b.second - b.first * a.second;
  }
  return std::abs(area) / 2.0;
}

Extent table_extent(const std::vector<Vec3>& points) {
  Extent x;
  x.events = points.size();
  if (points.empty()) return x;
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  std::vector<std::pair<double, double>> xy;
  for (const Vec3& p : points) {
    x0 = std::min(x0, p.x);
    x1 = std::max(x1, p.x);
    y0 = std::min(y0, p.y);
    y1 = std::max(y1, p.y);
    xy.emplace_back(p.x, p.y);
  }
  x.x_span_m = x1 - x0;
  x.y_span_m = y1 - y0;
  x.box_area_m2 = x.x_span_m * x.y_span_m;
  x.hull_area_m2 = convex_hull_area(std::move(xy));
  return x;
}

namespace {
// The tool's height above the nearest block's top face at a suck edge, and
// the lowest target height from there until sealed (at most 10 frames).
// Empty without privileged state or with no block face under the tool.
std::optional<std::pair<double, double>> grasp_press(const Episode& e, std::size_t frame,
                                                     const ForwardKinematics& fk) {
  constexpr double kHalfEdgeM = 0.04, kOverFaceM = 0.010;
  if (e.privileged_state.size() != e.length()) return std::nullopt;
  const std::vector<float>& row = e.privileged_state[frame];
  const Vec3 tool = fk(e.qpos[frame]);
  std::optional<double> face;
  double nearest = kOverFaceM;
  for (std::size_t c = kFirstBlockColumn; c + kBlockColumns <= row.size(); c += kBlockColumns) {
    const double d = std::hypot(tool.x - row[c], tool.y - row[c + 1]);
    if (d < nearest) nearest = d, face = row[c + 2] + kHalfEdgeM;
  }
  if (!face) return std::nullopt;
  double lowest_target = fk(e.action_arm[frame]).z - *face;
  for (std::size_t t = frame; t < std::min(e.length(), frame + 10); ++t) {
    if (e.contact_regime[t] == CLAP_REGIME_SEALED) break;  // what follows holds, not presses
    lowest_target = std::min(lowest_target, fk(e.action_arm[t]).z - *face);
  }
  return std::make_pair(tool.z - *face, lowest_target);
}
}  // namespace

CorpusStats corpus_stats(const std::vector<std::filesystem::path>& files, const ForwardKinematics& fk,
                         int stride, double rate_hz) {
  if (stride < 1) throw std::invalid_argument("corpus_stats: stride must be >= 1");
  CorpusStats s;
  std::vector<Vec3> all;
  std::map<std::string, std::vector<Vec3>> by_task;
  std::vector<double> travel;
  std::vector<double> grasp_height[2], grasp_target[2];  // [0] forward, [1] reversed
  ReadOptions no_images;
  no_images.images = false;
  for (const auto& path : files) {
    const Episode e = read_episode(path, no_images);
    ++s.trajectories;
    const bool patch = e.meta.segment != SegmentKind::kFull;
    (patch ? s.patches : s.full) += 1;
    s.frames += e.length();
    const std::size_t training = subsampled_length(e.length(), stride);
    s.training_frames += training;
    if (patch) s.patch_training_frames += training;
    const auto events = contact_events(e, fk);
    const ContactEvent* engage = nullptr;
    for (const ContactEvent& ev : events) {
      all.push_back(ev.position);
      by_task[e.meta.task].push_back(ev.position);
      if (ev.engage) {
        engage = &ev;
        const auto press = grasp_press(e, ev.frame, fk);
        if (press) {
          const int reversed = e.meta.reversed ? 1 : 0;
          grasp_height[reversed].push_back(press->first);
          grasp_target[reversed].push_back(press->second);
        }
      } else if (engage && e.contact_regime[ev.frame - 1] == CLAP_REGIME_SEALED) {
        travel.push_back(distance(ev.position, engage->position));  // a held transfer
        engage = nullptr;
      }
    }
  }
  s.minutes = double(s.frames) / rate_hz / 60.0;
  s.patch_frame_share = s.training_frames ? double(s.patch_training_frames) / double(s.training_frames) : 0;
  s.all = table_extent(all);
  for (const auto& [task, pts] : by_task) s.by_task.emplace_back(task, table_extent(pts));
  s.travel_m = quartiles(travel);
  s.grasp_height_forward_m = quartiles(grasp_height[0]);
  s.grasp_target_forward_m = quartiles(grasp_target[0]);
  s.grasp_height_reversed_m = quartiles(grasp_height[1]);
  s.grasp_target_reversed_m = quartiles(grasp_target[1]);
  if (!travel.empty()) {
    s.travel_min_m = *std::min_element(travel.begin(), travel.end());
    s.travel_max_m = *std::max_element(travel.begin(), travel.end());
  }
  return s;
}

}  // namespace clap::data
