#include "clap/tasks/task_layout.h"

#include <cmath>

#include "geometry.h"

namespace clap::tasks {

std::vector<GoalSlot> goal_slots(sim::Task task) {
  // Block centres: first layer at pad top + half an edge, second on top of it.
  const double z0 = sim::kPadThicknessM + kHalfEdgeM;
  const double z1 = z0 + sim::kBlockEdgeM;
  switch (task) {
    case sim::Task::kP1:
      return {{0, 0, -1, -1, {0.0, 0.0, z0}}};
    case sim::Task::kP2:
      return {{0, 0, -1, -1, {0.0, 0.0, z0}}, {1, 1, 0, -1, {0.0, 0.0, z1}}};
    case sim::Task::kP4:
      // Two stacks side by side along the long (x) side: 160 mm of blocks on
      // 180 mm of pad, clearing each end by 10 mm (Sec. IV-A).
      return {{0, 0, -1, 1, {-kHalfEdgeM, 0.0, z0}},
              {1, 0, -1, 0, {+kHalfEdgeM, 0.0, z0}},
              {2, 1, 0, 3, {-kHalfEdgeM, 0.0, z1}},
              {3, 1, 1, 2, {+kHalfEdgeM, 0.0, z1}}};
  }
  return {};
}

std::array<double, 2> pad_size(sim::Task task) {
  if (task == sim::Task::kP4) return {sim::kPadLongM[0], sim::kPadLongM[1]};
  return {sim::kPadSmallM[0], sim::kPadSmallM[1]};
}

std::string instruction(sim::Task task) {
  switch (task) {
    case sim::Task::kP1: return "put the block on the pad";
    case sim::Task::kP2: return "stack the two blocks on the pad";
    case sim::Task::kP4: return "build two stacks of two blocks side by side on the pad";
  }
  return "";
}

double left_first_pad_yaw(sim::Task task, double x, double y, double yaw) {
  if (task != sim::Task::kP4) return yaw;
  // sin(yaw - azimuth) is the pad's +x axis along the base's left-hand
  // tangent; the first stack sits at -x, so it is on the left when that is <= 0.
  if (std::sin(yaw - std::atan2(y, x)) <= 0.0) return yaw;
  return geom::wrap_pi(yaw + geom::kPi);
}

std::vector<Pose> goal_poses(const sim::SceneSpec& scene) {
  std::vector<Pose> out;
  const double c = std::cos(scene.pad.yaw), s = std::sin(scene.pad.yaw);
  for (const GoalSlot& slot : goal_slots(scene.task)) {
    const auto& o = slot.offset_in_pad;
    out.push_back(pose_from_xyz_yaw(scene.pad.position[0] + c * o[0] - s * o[1],
                                    scene.pad.position[1] + s * o[0] + c * o[1], o[2],
                                    scene.pad.yaw));
  }
  return out;
}

sim::SceneSpec built_structure(const sim::SceneSpec& scene) {
  sim::SceneSpec out = scene;
  const std::vector<Pose> goals = goal_poses(scene);
  for (std::size_t i = 0; i < out.blocks.size() && i < goals.size(); ++i) {
    out.blocks[i].position = {goals[i].position.x, goals[i].position.y, goals[i].position.z};
    out.blocks[i].yaw = scene.pad.yaw;
  }
  return out;
}

ReachableRegion pick_region() { return {}; }

ReachableRegion goal_region(sim::Task task) {
  ReachableRegion r;
  if (task != sim::Task::kP1) r.r_max = 0.40;
  return r;
}

double place_hover_tool_z(sim::Task task) {
  const int layers = task == sim::Task::kP1 ? 1 : 2;
  return sim::kPadThicknessM + (layers - 1) * sim::kBlockEdgeM + kPlaceHoverM + sim::kBlockEdgeM;
}

bool ReachableRegion::contains(double x, double y, double margin) const {
  const double r = std::hypot(x, y);
  if (r < r_min + margin || r > r_max - margin) return false;
  // Azimuth margin measured as arc length at this radius.
  const double az = std::fabs(std::atan2(y, x));
  return az <= azimuth_max - (r > 0 ? margin / r : 0.0);
}

std::array<Vec3, 8> cube_corners(const Pose& pose, double edge) {
  const geom::Mat3 r = geom::quat_to_mat(pose.quat_wxyz);
  const double h = edge / 2;
  std::array<Vec3, 8> out;
  int k = 0;
  for (int sx = -1; sx <= 1; sx += 2)
    for (int sy = -1; sy <= 1; sy += 2)
      for (int sz = -1; sz <= 1; sz += 2)
        out[k++] = geom::add(pose.position, geom::rotate(r, {sx * h, sy * h, sz * h}));
  return out;
}

double tilt_of(const Pose& pose) {
  const geom::Mat3 r = geom::quat_to_mat(pose.quat_wxyz);
  // A cube is upright when ANY body axis is vertical (it may lie on any face).
  const double best = std::fmax(std::fabs(r[6]), std::fmax(std::fabs(r[7]), std::fabs(r[8])));
  return std::acos(std::fmin(1.0, best));
}

double symmetric_yaw_residual(double from, double to, int fold) {
  const double period = 2 * geom::kPi / fold;
  double d = std::fmod(to - from, period);
  if (d <= -period / 2) d += period;
  if (d > period / 2) d -= period;
  return d;
}

Pose pose_from_xyz_yaw(double x, double y, double z, double yaw) {
  Pose p;
  p.position = {x, y, z};
  p.quat_wxyz = geom::yaw_quat(yaw);
  return p;
}

}  // namespace clap::tasks
