// Where the simulator's cameras stand and where a world point lands in their
// images. Header-only and dependency-free: the scene writer (scene_mjcf)
// places the MJCF cameras from kHeadCameraPose and kWristCameraMount, and the
// policy's encoder pretraining projects the simulator's labels with project()
// to supervise image positions, so the two cannot disagree.
#pragma once

#include <algorithm>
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

// A camera placed in the world: where it is, how it is turned, its field of view.
struct CameraFrame {
  std::array<double, 3> position;
  CameraAxes axes;
  double fovy_deg;
};

inline CameraFrame camera_frame(const CameraPose& pose) {
  return {pose.position, camera_axes(pose), pose.fovy_deg};
}

// The wrist D435 on the flange body, beside the cup, looking along the cup
// axis (the flange's +x) with image up along the flange's +z. In the flange
// frame: its position, and its right and up axes (MuJoCo's xyaxes).
struct CameraMount {
  std::array<double, 3> position, right, up;
  double fovy_deg;
};
inline constexpr CameraMount kWristCameraMount{{0.01, 0.0, 0.055}, {0, -1, 0}, {0, 0, 1}, 58.0};

// The wrist camera in the world, from the flange's pose (position, and its
// rotation, row-major: world = rotation * flange), which the joints give
// through forward kinematics.
inline CameraFrame wrist_camera_frame(const std::array<double, 3>& flange_position,
                                      const std::array<std::array<double, 3>, 3>& flange_rotation,
                                      const CameraMount& mount = kWristCameraMount) {
  using V = std::array<double, 3>;
  const auto turn = [&](const V& v) {
    V w{};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) w[r] += flange_rotation[r][c] * v[c];
    return w;
  };
  const V p = turn(mount.position), right = turn(mount.right), up = turn(mount.up);
  // forward = -(right x up), the camera's -z.
  const V forward{-(right[1] * up[2] - right[2] * up[1]), -(right[2] * up[0] - right[0] * up[2]),
                  -(right[0] * up[1] - right[1] * up[0])};
  return {{flange_position[0] + p[0], flange_position[1] + p[1], flange_position[2] + p[2]},
          {right, up, forward},
          mount.fovy_deg};
}

// Image coordinates of world point p: x from -1 (left edge) to +1 (right),
// y from -1 (top edge) to +1 (bottom), as the rendered images are stored
// (row 0 at the top). nullopt for a point at or behind the camera plane.
inline std::optional<std::array<double, 2>> project(const CameraFrame& camera, const std::array<double, 3>& p) {
  const auto& axes = camera.axes;
  const std::array<double, 3> d{p[0] - camera.position[0], p[1] - camera.position[1], p[2] - camera.position[2]};
  const auto dot = [&](const std::array<double, 3>& a) { return a[0] * d[0] + a[1] * d[1] + a[2] * d[2]; };
  const double depth = dot(axes.forward);
  if (depth <= 1e-6) return std::nullopt;
  const double t = std::tan(camera.fovy_deg * std::numbers::pi / 360.0);
  return std::array<double, 2>{dot(axes.right) / (depth * t), -dot(axes.up) / (depth * t)};
}
inline std::optional<std::array<double, 2>> project(const CameraPose& pose, const std::array<double, 3>& p) {
  return project(camera_frame(pose), p);
}

// The world point at height z that lands on image point uv (project's
// inverse on a horizontal plane): nullopt where the ray through uv does not
// meet the plane in front of the camera.
inline std::optional<std::array<double, 3>> unproject_to_height(const CameraFrame& camera,
                                                                const std::array<double, 2>& uv, double z) {
  const auto& a = camera.axes;
  const double t = std::tan(camera.fovy_deg * std::numbers::pi / 360.0);
  std::array<double, 3> ray{};
  for (int i = 0; i < 3; ++i) ray[i] = a.forward[i] + uv[0] * t * a.right[i] - uv[1] * t * a.up[i];
  if (std::abs(ray[2]) < 1e-9) return std::nullopt;
  const double s = (z - camera.position[2]) / ray[2];
  if (s <= 0) return std::nullopt;
  return std::array<double, 3>{camera.position[0] + s * ray[0], camera.position[1] + s * ray[1], z};
}

// A square window of a camera's image, in the image coordinates project()
// returns: its centre and its half-side (1 = the whole image). Rendering the
// window at n pixels shows it at (1 / half_size) times the camera's pixel
// density at n pixels: a digital zoom, as a crop of a full-resolution frame.
struct ImageWindow {
  std::array<double, 2> centre{0.0, 0.0};
  double half_size = 1.0;
};

// The fovea's zoom (sim/fovea.h): 0 means none; otherwise from 1 (the whole
// image) to kMaxFoveaZoom. One rule for every configuration that takes one.
inline constexpr double kMaxFoveaZoom = 16.0;
inline bool is_valid_fovea_zoom(double zoom) { return zoom == 0.0 || (zoom >= 1.0 && zoom <= kMaxFoveaZoom); }

// Image point uv of the camera in the window's coordinates ([-1, 1] inside).
inline std::array<double, 2> to_window(const ImageWindow& window, const std::array<double, 2>& uv) {
  return {(uv[0] - window.centre[0]) / window.half_size, (uv[1] - window.centre[1]) / window.half_size};
}

// The window of 1 / zoom of the image's side around where world point p
// lands, moved inside the image where it would cross an edge (a real camera
// has no pixels beyond its frame). The image centre when p does not project.
inline ImageWindow window_around(const CameraFrame& camera, const std::array<double, 3>& p, double zoom) {
  ImageWindow w;
  w.half_size = 1.0 / zoom;
  const auto uv = project(camera, p);
  if (!uv) return w;
  const double limit = 1.0 - w.half_size;
  for (int i = 0; i < 2; ++i) w.centre[i] = std::clamp((*uv)[i], -limit, limit);
  return w;
}

}  // namespace clap::sim
