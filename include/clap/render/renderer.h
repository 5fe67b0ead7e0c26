// Headless rendering of a MuJoCo scene from its named cameras (the two D435s).
// EGL on surfaceless Mesa first, OSMesa as the fallback (FACTS §7).
// One Renderer owns one GL context and one mjrContext for one mjModel; it is
// not thread-safe and must be used from the thread that created it.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "clap/robot/robot.h"

struct mjModel_;
struct mjData_;

namespace clap::render {

struct RenderOptions {
  int width = 96;
  int height = 96;
  bool shadows = false;       // shadows cost most (FACTS §7)
  bool multisample = false;
};

struct DepthImage {
  int width = 0, height = 0;
  std::vector<float> metres;  // top row first, distance along the camera axis
};

class Renderer final {
 public:
  // Throws std::runtime_error if no headless GL context can be made.
  Renderer(const mjModel_* model, RenderOptions options);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // RGB from the named camera, top row first. Throws on an unknown camera.
  robot::Image rgb(const mjData_* data, const std::string& camera);
  // RGB and depth in one pass.
  robot::Image rgbd(const mjData_* data, const std::string& camera, DepthImage* depth);
  // Which backend made the context: "egl" or "osmesa".
  std::string backend() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace clap::render
