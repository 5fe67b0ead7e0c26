// What a corpus of demonstrations looks like (Sec. III-D, IV-A): the dwell
// at each placement, forward against reverse (tau_dwell, Fig. 5b), and the
// corpus statistics (minutes, training frames, phase-patch share, contact
// events and the table they cover, travel between pick-up and set-down).
//
// End-effector positions come from a forward-kinematics callable over qpos
// (the `clap data` commands pass clap_kinematics' tool FK), so these
// analyses run on real recordings as well as simulated ones. Positions are
// metres in the arm's base frame; times seconds at the episode's 30 Hz.
#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "clap/common/types.h"
#include "clap/data/episode.h"

namespace clap::data {

using ForwardKinematics = std::function<Vec3(const JointVector& q)>;

struct DwellConfig {
  double radius_m = 0.020;   // the ball around the release point (Sec. III-D)
  double rate_hz = kControlHz;
  double window_s = 40.0;    // Fig. 5b: how far back before release the curve runs
  double curve_step_s = 0.1; // Fig. 5b: sample spacing of the curve
};

// One placement: a release of a held block (suction_command suck -> release
// while the regime before it was sealed), in episode order.
struct Placement {
  int index = 0;                 // 0 = first block placed in the episode, 1 = second, ...
  std::size_t release_frame = 0; // first frame with "release" in force
  Vec3 release_point;            // end-effector at the frame before release_frame
  // tau_dwell: frames counted back from release while the end-effector stays
  // inside the ball, over the rate (Sec. III-D).
  double dwell_s = 0.0;
  // Fig. 5b: distance from the release point k frames before release, k = 0.. (to frame 0).
  std::vector<double> distance_before_release_m;
};

std::vector<Placement> find_placements(const Episode& episode, const ForwardKinematics& fk,
                                       const DwellConfig& config = {});

struct Quartiles {
  double q25 = 0, median = 0, q75 = 0;
  std::size_t count = 0;
};
// Linear-interpolated quartiles; count 0 and zeros for an empty sample.
Quartiles quartiles(std::vector<double> values);

// Dwell over a set of full episodes of one direction (forward or reversed).
struct DwellGroup {
  std::string label;                       // "forward" or "reverse"
  std::size_t episodes = 0;
  std::vector<Quartiles> dwell_by_index;   // tau_dwell by placement index (first block, ...)
  Quartiles dwell_all;
  double hesitation_share_median = 0;      // median over episodes of (sum tau_dwell / duration)
  // Fig. 5b: distance from the release pose vs time before release (all placements).
  std::vector<double> curve_t_s;           // 0, step, 2 step, ... (time before release)
  std::vector<double> curve_median_m, curve_q25_m, curve_q75_m;
  Quartiles goal_error_m;                  // final block-to-goal distance, when a goal fn is given
};

// Goal positions (block centres, world) of every block for an episode's task,
// from the privileged row of its last frame; empty when unknown.
using GoalFunction = std::function<std::vector<Vec3>(const Episode& episode)>;

// Groups full-task episodes (SegmentKind::kFull) by meta.direction.
// Skips episodes without a placement.
DwellGroup analyse_dwell(const std::vector<const Episode*>& episodes, const std::string& label,
                         const ForwardKinematics& fk, const DwellConfig& config = {},
                         const GoalFunction& goals = {});

// A contact event: a suction edge (suck on / off) and where the tool was.
struct ContactEvent {
  bool engage = false;   // true: suck came into force; false: release
  std::size_t frame = 0;
  Vec3 position;
};
std::vector<ContactEvent> contact_events(const Episode& episode, const ForwardKinematics& fk);

struct Extent {
  double x_span_m = 0, y_span_m = 0;   // max - min of the event positions
  double hull_area_m2 = 0;             // convex hull of the (x, y) positions
  double box_area_m2 = 0;              // x_span * y_span
  std::size_t events = 0;
};
Extent table_extent(const std::vector<Vec3>& points);
// Area of the convex hull of points on the table (x, y), m^2 (Andrew's monotone chain).
double convex_hull_area(std::vector<std::pair<double, double>> xy);

struct CorpusStats {
  std::size_t trajectories = 0, full = 0, patches = 0;
  double minutes = 0;                  // recorded frames / rate / 60
  std::size_t frames = 0;              // recorded frames
  std::size_t training_frames = 0;     // after subsampling with `stride`
  std::size_t patch_training_frames = 0;
  double patch_frame_share = 0;        // patch_training_frames / training_frames (paper 8.3 %)
  Extent all;                          // every contact event
  std::vector<std::pair<std::string, Extent>> by_task;
  Quartiles travel_m;                  // |tool(release) - tool(engage)| per held transfer, 3-D
  double travel_min_m = 0, travel_max_m = 0;
  // How deep the grasps press (simulation episodes: privileged block poses).
  // Per suck edge within 10 mm (xy) of a block's top face: the tool's height
  // above that face at the edge (FK of qpos), and the lowest the arm targets
  // (FK of action_arm) asked for from the edge until the seal or 10 frames.
  // The simulated cup seals only when pressed (sim/sim_config.h): a grasp
  // whose targets never go below the face cannot teach a press. Reversed
  // episodes' targets are the next measured joints (eq. 8), forward ones the
  // expert's commands, so the two are reported apart.
  Quartiles grasp_height_reversed_m, grasp_target_reversed_m;
  Quartiles grasp_height_forward_m, grasp_target_forward_m;
};

// Streams over files (only the fields the statistics need are read).
CorpusStats corpus_stats(const std::vector<std::filesystem::path>& files,
                         const ForwardKinematics& fk, int stride, double rate_hz = kControlHz);

}  // namespace clap::data
