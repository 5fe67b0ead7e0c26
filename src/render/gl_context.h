// A headless OpenGL context: EGL on Mesa's surfaceless platform, or OSMesa
// (FACTS §7). Internal to clap_render.
#pragma once

#include <memory>
#include <string>

namespace clap::render::detail {

class GlContext {
 public:
  virtual ~GlContext() = default;
  // Makes this context current on the calling thread (cheap when it already is).
  virtual void make_current() = 0;
  virtual std::string backend() const = 0;
  // The EGL platform ("surfaceless", "device 0") or "osmesa".
  virtual std::string platform() const = 0;
  // GL entry point by name, for the few direct GL calls (glGetString).
  virtual void* proc_address(const char* name) const = 0;
};

// Honours CLAP_GL = "egl" | "osmesa"; unset tries EGL, then OSMesa. EGL
// honours CLAP_EGL_PLATFORM = "surfaceless" | "device" and CLAP_EGL_DEVICE = N
// (see gl_context.cpp). Throws
// std::runtime_error with every backend's failure reason when none works.
std::unique_ptr<GlContext> make_headless_context();

}  // namespace clap::render::detail
