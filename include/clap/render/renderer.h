// Headless rendering of a MuJoCo scene from its named cameras (the two D435s).
// EGL on surfaceless Mesa first, OSMesa as the fallback (FACTS §7).
// One Renderer owns one GL context and one mjrContext for one mjModel; it is
// not thread-safe and must be used from the thread that created it. Several
// Renderers may live in one thread: each call makes its own context current.
//
// Backend choice: the environment variable CLAP_GL = "egl" | "osmesa" forces
// one backend (and fails if it cannot be made); unset, EGL is tried first and
// OSMesa second. EGL uses Mesa's surfaceless platform, else the device
// platform (EGL_EXT_platform_device, e.g. NVIDIA); CLAP_EGL_PLATFORM =
// "surfaceless" | "device" forces one and CLAP_EGL_DEVICE = N picks the
// device (default 0). MuJoCo binds its GL entry points once per process, so
// the first Renderer's backend holds for the whole process: a later
// Renderer asking for the other one throws.
//
// Offscreen buffer: MuJoCo sizes its offscreen framebuffer from the model's
// <visual><global offwidth offheight/> (defaults 640 x 480) and its
// multisampling from offsamples. When the model's values already fit the
// requested size (and offsamples is 0 with multisampling off), the model is
// used as it is; otherwise a temporary copy with adjusted values is given to
// mjr_makeContext only (it is deleted right after). Scene generators that
// want to avoid that copy write e.g.
//   <visual><global offwidth="224" offheight="224"/><quality offsamples="0"/></visual>
// Rendering itself always reads the caller's model, so geom colours or poses
// changed in it between calls are seen. Textures and meshes are uploaded once,
// at construction.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "clap/robot/robot.h"
#include "clap/sim/camera_geometry.h"

struct mjModel_;
struct mjData_;

namespace clap::render {

struct RenderOptions {
  int width = 96;             // pixels, 1..8192
  int height = 96;
  bool shadows = false;       // shadows cost most (FACTS §7)
  bool multisample = false;   // 4x MSAA on the offscreen buffer when true
  bool show_sites = false;    // sites are markers for code, not things a camera sees
};

struct DepthImage {
  int width = 0, height = 0;
  std::vector<float> metres;  // top row first, distance along the camera axis
};

// What GL context a Renderer runs on, for diagnostics (`clap render-info`).
struct GlInfo {
  std::string backend;   // "egl" or "osmesa"
  std::string platform;  // EGL's platform, "surfaceless" or "device N"; "osmesa"
  std::string version;   // GL_VERSION
  std::string renderer;  // GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string vendor;    // GL_VENDOR
};

class Renderer final {
 public:
  // Throws std::runtime_error if no headless GL context can be made, and
  // std::invalid_argument on a null model or a size outside 1..8192.
  Renderer(const mjModel_* model, RenderOptions options);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // RGB from the named camera, top row first. Throws std::invalid_argument on
  // an unknown camera (the message lists the model's cameras). `data` must
  // belong to the model given at construction; it is only read.
  robot::Image rgb(const mjData_* data, const std::string& camera);
  // RGB and depth in one pass. Depth is metric: the depth buffer linearised
  // with the model's clip planes znear/zfar (times stat.extent). Pixels that
  // see nothing read zfar.
  robot::Image rgbd(const mjData_* data, const std::string& camera, DepthImage* depth);
  // RGB of a window of the named camera's image (sim/camera_geometry.h's
  // coordinates), drawn at the full options' size: what a crop of a frame
  // rendered at (1 / half_size) times the size would show, at the cost of a
  // small one. The window may reach past the image's edges (a virtual
  // camera has pixels there). Throws std::invalid_argument on a half_size
  // outside (0, 1] or a non-finite centre.
  robot::Image rgb_window(const mjData_* data, const std::string& camera, const sim::ImageWindow& window);
  // Which backend made the context: "egl" or "osmesa".
  std::string backend() const;
  GlInfo gl_info() const;
  const RenderOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace clap::render
