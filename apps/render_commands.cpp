// `clap render-info`: which headless GL backend the renderer gets on this
// machine (FACTS §7), and optionally a snapshot of a scene's camera as PNG,
// to check a generated MJCF's cameras by eye.
#include <mujoco/mujoco.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>

#include "clap/render/renderer.h"
#include "clap/viz/image_io.h"
#include "command_registry.h"

namespace clap::cli {
namespace {

// Used when no --model is given: one lit box in front of a camera.
constexpr char kProbeXml[] = R"(
<mujoco>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom type="plane" size="1 1 0.1" rgba="0.5 0.5 0.5 1"/>
    <geom type="box" pos="0 0 0.1" size="0.1 0.1 0.1" rgba="0.9 0.2 0.2 1"/>
    <camera name="probe" pos="0 -0.8 0.6" xyaxes="1 0 0 0 0.6 0.8"/>
  </worldbody>
</mujoco>)";

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};

std::unique_ptr<mjModel, ModelDeleter> load_model(const std::string& path) {
  char error[1024] = "";
  mjModel* m = nullptr;
  if (path.empty()) {
    auto vfs = std::make_unique<mjVFS>();
    mj_defaultVFS(vfs.get());
    mj_makeEmptyFileVFS(vfs.get(), "probe.xml", sizeof(kProbeXml) - 1);
    std::memcpy(vfs->filedata[0], kProbeXml, sizeof(kProbeXml) - 1);
    m = mj_loadXML("probe.xml", vfs.get(), error, sizeof error);
    mj_deleteVFS(vfs.get());
  } else {
    if (!std::filesystem::exists(path)) throw CommandError("no model file " + path);
    m = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
  }
  if (m == nullptr) throw CommandError("cannot load " + (path.empty() ? "probe scene" : path) + ": " + error);
  return std::unique_ptr<mjModel, ModelDeleter>(m);
}

struct Options {
  std::string backend, model, camera, png;
  int width = 224, height = 224;
};

void run(const Options& o) {
  if (!o.backend.empty()) setenv("CLAP_GL", o.backend.c_str(), 1);
  auto model = load_model(o.model);
  if (model->ncam == 0) throw CommandError("the model has no camera");
  std::unique_ptr<mjData, DataDeleter> data(mj_makeData(model.get()));
  mj_forward(model.get(), data.get());
  render::Renderer renderer(model.get(), {.width = o.width, .height = o.height});
  const render::GlInfo info = renderer.gl_info();
  std::printf("backend:     %s (%s)\n", info.backend.c_str(), info.platform.c_str());
  std::printf("GL version:  %s\n", info.version.c_str());
  std::printf("GL renderer: %s\n", info.renderer.c_str());
  std::printf("GL vendor:   %s\n", info.vendor.c_str());
  std::printf("MuJoCo:      %s\n", mj_versionString());
  std::printf("cameras:    ");
  for (int i = 0; i < model->ncam; ++i) {
    const char* name = mj_id2name(model.get(), mjOBJ_CAMERA, i);
    std::printf(" %s", name ? name : "(unnamed)");
  }
  std::printf("\noffscreen:   %dx%d, %d samples (model's <visual>)\n",
              model->vis.global.offwidth, model->vis.global.offheight,
              model->vis.quality.offsamples);
  if (o.png.empty()) return;
  std::string camera = o.camera;
  if (camera.empty()) {
    const char* first = mj_id2name(model.get(), mjOBJ_CAMERA, 0);
    if (first == nullptr) throw CommandError("the model's first camera has no name: pass --camera");
    camera = first;
  }
  try {
    viz::write_png(o.png, renderer.rgb(data.get(), camera));
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  std::printf("wrote %s (%s, %dx%d)\n", o.png.c_str(), camera.c_str(), o.width, o.height);
}

}  // namespace

CLAP_REGISTER_COMMANDS(render, [](CLI::App& app) {
  auto opts = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "render-info", "Print the headless GL backend, version and renderer; optionally snapshot a camera");
  cmd->add_option("--backend", opts->backend, "Force a backend (sets CLAP_GL)")
      ->check(CLI::IsMember({"egl", "osmesa"}));
  cmd->add_option("--model", opts->model, "MJCF file (default: a built-in probe scene)");
  cmd->add_option("--camera", opts->camera, "Camera to snapshot (default: the model's first)");
  cmd->add_option("--width", opts->width, "Snapshot width, px")->check(CLI::Range(1, 8192));
  cmd->add_option("--height", opts->height, "Snapshot height, px")->check(CLI::Range(1, 8192));
  cmd->add_option("--png", opts->png, "Write a snapshot of the camera to this PNG");
  cmd->callback([opts] { run(*opts); });
});

}  // namespace clap::cli
