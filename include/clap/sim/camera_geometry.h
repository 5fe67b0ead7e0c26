// Where the simulator's fixed third-person camera stands and where a world
// point lands in its image. Header-only and dependency-free: the scene writer
// (scene_mjcf) places the MJCF camera from kHeadCameraPose, and the policy's
// encoder pretraining projects the simulator's labels with project() to
// supervise image positions, so the two cannot disagree.
#pragma once

#include <array>
#include <cmath>
#include <numbers>
#include <optional>

namespace clap::sim {

struct CameraPose {
  std::array<double, 3> position;
  std::array<double, 3> target;  // the camera looks at this point, image up towards world +z
  double fovy_deg;               // vertical field of view; images are square
};

// Third-person D435: beside the arm on its right, ahead of the base and high,
// looking back across the workspace.
inline constexpr CameraPose kHeadCameraPose{{0.62, -0.62, 0.78}, {0.27, 0.0, 0.0}, 58.0};

// The camera frame: right (image +x) and up (image -y) are MuJoCo's xyaxes;
// forward, the viewing direction, is the frame's -z.
struct CameraAxes {
  std::array<double, 3> right, up, forward;
};

inline CameraAxes camera_axes(const CameraPose& pose) {
  using V = std::array<double, 3>;
  const auto norm = [](V a) {
    const double n = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    return V{a[0] / n, a[1] / n, a[2] / n};
  };
  const auto cross = [](V a, V b) {
    return V{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  };
  const V f = norm({pose.target[0] - pose.position[0], pose.target[1] - pose.position[1],
                    pose.target[2] - pose.position[2]});
  const V right = norm(cross(f, {0, 0, 1}));
  return {right, cross(right, f), f};
}

// Image coordinates of world point p: x from -1 (left edge) to +1 (right),
// y from -1 (top edge) to +1 (bottom), as the rendered images are stored
// (row 0 at the top). nullopt for a point at or behind the camera plane.
inline std::optional<std::array<double, 2>> project(const CameraPose& pose, const std::array<double, 3>& p) {
  const auto axes = camera_axes(pose);
  const std::array<double, 3> d{p[0] - pose.position[0], p[1] - pose.position[1], p[2] - pose.position[2]};
  const auto dot = [&](const std::array<double, 3>& a) { return a[0] * d[0] + a[1] * d[1] + a[2] * d[2]; };
  const double depth = dot(axes.forward);
  if (depth <= 1e-6) return std::nullopt;
  const double t = std::tan(pose.fovy_deg * std::numbers::pi / 360.0);
  return std::array<double, 2>{dot(axes.right) / (depth * t), -dot(axes.up) / (depth * t)};
}

}  // namespace clap::sim
