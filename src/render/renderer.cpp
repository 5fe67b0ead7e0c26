// One mjvScene + mjrContext per Renderer, drawn into MuJoCo's offscreen
// framebuffer, read back with mjr_readPixels (rows bottom-up, FACTS §7) and
// flipped to the top-first rows every other image in the project uses.
#include "clap/render/renderer.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <stdexcept>

#include "gl_context.h"

namespace clap::render {
namespace {

constexpr int kMaxSide = 8192;
constexpr int kMaxSceneGeoms = 2000;
constexpr int kMultisamples = 4;
constexpr unsigned kGlVendor = 0x1F00, kGlRenderer = 0x1F01, kGlVersion = 0x1F02;

// Reverses the row order of a w x h image of `channels` values of type T.
template <typename T>
void flip_rows(T* pixels, int width, int height, int channels) {
  const std::size_t row = static_cast<std::size_t>(width) * channels;
  std::vector<T> tmp(row);
  for (int top = 0, bottom = height - 1; top < bottom; ++top, --bottom) {
    T* a = pixels + row * top;
    T* b = pixels + row * bottom;
    std::memcpy(tmp.data(), a, row * sizeof(T));
    std::memcpy(a, b, row * sizeof(T));
    std::memcpy(b, tmp.data(), row * sizeof(T));
  }
}

}  // namespace

struct Renderer::Impl {
  const mjModel* model = nullptr;
  RenderOptions options;
  std::unique_ptr<detail::GlContext> gl;
  mjvScene scene;
  mjvOption vis_option;
  mjvCamera camera;
  mjrContext context;
  bool scene_made = false, context_made = false;
  std::map<std::string, int, std::less<>> camera_ids;

  int camera_id(const std::string& name) {
    if (auto it = camera_ids.find(name); it != camera_ids.end()) return it->second;
    const int id = mj_name2id(model, mjOBJ_CAMERA, name.c_str());
    if (id < 0) {
      std::string known;
      for (int i = 0; i < model->ncam; ++i) {
        const char* n = mj_id2name(model, mjOBJ_CAMERA, i);
        known += std::string(known.empty() ? "" : ", ") + (n ? n : "(unnamed)");
      }
      throw std::invalid_argument("renderer: no camera named \"" + name + "\" in the model" +
                                  (known.empty() ? " (it has none)" : " (cameras: " + known + ")"));
    }
    camera_ids.emplace(name, id);
    return id;
  }

  // An off-centre frustum through the window of the near plane: the image
  // spans frustum_bottom..frustum_top vertically and as much horizontally
  // (square images) about frustum_center; image y grows downwards, the
  // frustum's upwards.
  void narrow_frustum(const sim::ImageWindow& w) {
    for (auto& cam : scene.camera) {
      const float half = 0.5f * (cam.frustum_top - cam.frustum_bottom);
      const float middle = 0.5f * (cam.frustum_top + cam.frustum_bottom);
      const auto h = static_cast<float>(w.half_size);
      cam.frustum_center += static_cast<float>(w.centre[0]) * half;
      const float y = middle - static_cast<float>(w.centre[1]) * half;
      cam.frustum_bottom = y - h * half;
      cam.frustum_top = y + h * half;
    }
  }

  void render(const mjData* data, const std::string& camera_name, unsigned char* rgb, float* depth,
              const sim::ImageWindow* window = nullptr) {
    if (data == nullptr) throw std::invalid_argument("renderer: null mjData");
    camera.type = mjCAMERA_FIXED;
    camera.fixedcamid = camera_id(camera_name);
    gl->make_current();
    // mjv_updateScene only reads mjData (it is declared non-const in 2.2.2).
    mjv_updateScene(model, const_cast<mjData*>(data), &vis_option, nullptr, &camera, mjCAT_ALL,
                    &scene);
    if (window) narrow_frustum(*window);
    const mjrRect viewport{0, 0, options.width, options.height};
    mjr_render(viewport, &scene, &context);
    mjr_readPixels(rgb, depth, viewport, &context);
  }

  // One RGB image, top row first; `depth` (w x h, bottom row first) when given.
  robot::Image image(const mjData* data, const std::string& camera_name, float* depth,
                     const sim::ImageWindow* window) {
    robot::Image out;
    out.width = options.width;
    out.height = options.height;
    out.rgb.resize(static_cast<std::size_t>(out.width) * out.height * 3);
    render(data, camera_name, out.rgb.data(), depth, window);
    flip_rows(out.rgb.data(), out.width, out.height, 3);
    return out;
  }
};

Renderer::Renderer(const mjModel_* model, RenderOptions options) : impl_(std::make_unique<Impl>()) {
  if (model == nullptr) throw std::invalid_argument("renderer: null mjModel");
  if (options.width < 1 || options.height < 1 || options.width > kMaxSide ||
      options.height > kMaxSide) {
    throw std::invalid_argument("renderer: image size " + std::to_string(options.width) + "x" +
                                std::to_string(options.height) + " outside 1..8192");
  }
  Impl& s = *impl_;
  s.model = model;
  s.options = options;
  s.gl = detail::make_headless_context();

  mjv_defaultScene(&s.scene);
  mjv_defaultOption(&s.vis_option);
  mjv_defaultCamera(&s.camera);
  mjr_defaultContext(&s.context);
  mjv_makeScene(model, &s.scene, kMaxSceneGeoms);
  s.scene_made = true;
  s.scene.flags[mjRND_SHADOW] = options.shadows ? 1 : 0;
  if (!options.show_sites) {
    for (int g = 0; g < mjNGROUP; ++g) s.vis_option.sitegroup[g] = 0;
  }

  // mjr_makeContext sizes the offscreen buffer from vis.global.offwidth/offheight
  // and vis.quality.offsamples; adjust them on a temporary copy when needed.
  const int samples = options.multisample ? kMultisamples : 0;
  const bool fits = model->vis.global.offwidth >= options.width &&
                    model->vis.global.offheight >= options.height &&
                    model->vis.quality.offsamples == samples;
  mjModel* adjusted = nullptr;
  if (!fits) {
    adjusted = mj_copyModel(nullptr, model);
    if (adjusted == nullptr) throw std::runtime_error("renderer: mj_copyModel failed");
    adjusted->vis.global.offwidth = std::max(options.width, model->vis.global.offwidth);
    adjusted->vis.global.offheight = std::max(options.height, model->vis.global.offheight);
    adjusted->vis.quality.offsamples = samples;
  }
  mjr_makeContext(adjusted ? adjusted : model, &s.context, mjFONTSCALE_100);
  if (adjusted) mj_deleteModel(adjusted);
  s.context_made = true;
  mjr_setBuffer(mjFB_OFFSCREEN, &s.context);
  if (s.context.currentBuffer != mjFB_OFFSCREEN) {
    mjr_freeContext(&s.context);
    mjv_freeScene(&s.scene);
    throw std::runtime_error("renderer: MuJoCo's offscreen framebuffer is not available");
  }
}

Renderer::~Renderer() {
  if (!impl_) return;
  Impl& s = *impl_;
  if (s.gl) s.gl->make_current();
  if (s.context_made) mjr_freeContext(&s.context);
  if (s.scene_made) mjv_freeScene(&s.scene);
}

robot::Image Renderer::rgb(const mjData_* data, const std::string& camera) {
  return rgbd(data, camera, nullptr);
}

robot::Image Renderer::rgb_window(const mjData_* data, const std::string& camera,
                                  const sim::ImageWindow& window) {
  if (!(window.half_size > 0.0 && window.half_size <= 1.0) || !std::isfinite(window.centre[0]) ||
      !std::isfinite(window.centre[1]))
    throw std::invalid_argument("renderer: a window needs a finite centre and a half size in (0, 1], got " +
                                std::to_string(window.half_size));
  return impl_->image(data, camera, nullptr, &window);
}

robot::Image Renderer::rgbd(const mjData_* data, const std::string& camera, DepthImage* depth) {
  Impl& s = *impl_;
  const int w = s.options.width, h = s.options.height;
  std::vector<float> raw;
  if (depth) raw.resize(static_cast<std::size_t>(w) * h);
  robot::Image image = s.image(data, camera, depth ? raw.data() : nullptr, nullptr);
  if (depth) {
    flip_rows(raw.data(), w, h, 1);
    // The depth buffer holds d = (1/n - 1/z) / (1/n - 1/f) for the clip planes
    // n, f that mjr_render uses (vis.map.znear/zfar scaled by stat.extent);
    // inverted: z = n / (1 - d (1 - n/f)).
    const double extent = s.model->stat.extent;
    const double n = s.model->vis.map.znear * extent;
    const double f = s.model->vis.map.zfar * extent;
    for (float& d : raw) d = static_cast<float>(n / (1.0 - d * (1.0 - n / f)));
    depth->width = w;
    depth->height = h;
    depth->metres = std::move(raw);
  }
  return image;
}

std::string Renderer::backend() const { return impl_->gl->backend(); }

const RenderOptions& Renderer::options() const { return impl_->options; }

GlInfo Renderer::gl_info() const {
  using GetString = const unsigned char* (*)(unsigned);
  impl_->gl->make_current();
  auto get = reinterpret_cast<GetString>(impl_->gl->proc_address("glGetString"));
  auto str = [&](unsigned name) -> std::string {
    const unsigned char* p = get ? get(name) : nullptr;
    return p ? reinterpret_cast<const char*>(p) : "?";
  };
  return {backend(), impl_->gl->platform(), str(kGlVersion), str(kGlRenderer), str(kGlVendor)};
}

}  // namespace clap::render
