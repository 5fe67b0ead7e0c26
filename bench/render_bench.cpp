// Frames per second per camera (items_per_second) at the policy's image
// sizes, shadows and multisampling off (RenderOptions' defaults). The scene
// is a stand-in of the task scene: a table, four cubes, a three-link arm, a
// third-person "head" camera and a "wrist" camera near the cubes.
//
// CLAP_RENDER_BENCH_MJCF=path.xml measures another scene with the same two
// camera names instead (e.g. the simulator's generated MJCF).
//
//   build-*/bench/clap_render_bench --benchmark_min_time=2
#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>

#include "clap/render/renderer.h"

namespace {

constexpr char kSceneXml[] = R"(
<mujoco>
  <visual><global offwidth="224" offheight="224"/><quality offsamples="0"/></visual>
  <worldbody>
    <light pos="0.5 0 2" dir="0 0 -1" directional="true"/>
    <geom type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <geom name="table" type="box" pos="0.5 0 0.35" size="0.4 0.6 0.02" rgba="0.6 0.45 0.3 1"/>
    <body pos="0.45 -0.1 0.4"><freejoint/><geom type="box" size="0.025 0.025 0.025" rgba="0.9 0.1 0.1 1"/></body>
    <body pos="0.55 0.05 0.4"><freejoint/><geom type="box" size="0.025 0.025 0.025" rgba="0.1 0.6 0.1 1"/></body>
    <body pos="0.50 0.15 0.4"><freejoint/><geom type="box" size="0.025 0.025 0.025" rgba="0.1 0.2 0.9 1"/></body>
    <body pos="0.60 -0.2 0.4"><freejoint/><geom type="box" size="0.025 0.025 0.025" rgba="0.9 0.8 0.1 1"/></body>
    <body name="base" pos="0 0 0.37">
      <geom type="cylinder" size="0.06 0.05" rgba="0.2 0.2 0.2 1"/>
      <body name="upper" pos="0 0 0.05">
        <joint type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0.2" size="0.035" rgba="0.3 0.3 0.3 1"/>
        <body name="fore" pos="0.3 0 0.2">
          <joint type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 -0.1" size="0.03" rgba="0.3 0.3 0.3 1"/>
          <body name="flange" pos="0.2 0 -0.1">
            <geom type="cylinder" size="0.02 0.03" rgba="0.1 0.1 0.1 1"/>
            <camera name="wrist" pos="0.03 0 0" xyaxes="0 -1 0 1 0 0" fovy="58"/>
          </body>
        </body>
      </body>
    </body>
    <camera name="head" pos="1.3 0 1.0" xyaxes="0 1 0 -0.5 0 0.85" fovy="42"/>
  </worldbody>
</mujoco>)";

struct Scene {
  mjModel* model = nullptr;
  mjData* data = nullptr;
  Scene() {
    char error[512] = "";
    if (const char* file = std::getenv("CLAP_RENDER_BENCH_MJCF")) {
      model = mj_loadXML(file, nullptr, error, sizeof error);
      if (model == nullptr) throw std::runtime_error(std::string(file) + ": " + error);
      data = mj_makeData(model);
      mj_forward(model, data);
      return;
    }
    auto vfs = std::make_unique<mjVFS>();
    mj_defaultVFS(vfs.get());
    mj_makeEmptyFileVFS(vfs.get(), "scene.xml", sizeof(kSceneXml) - 1);
    std::memcpy(vfs->filedata[0], kSceneXml, sizeof(kSceneXml) - 1);
    model = mj_loadXML("scene.xml", vfs.get(), error, sizeof error);
    mj_deleteVFS(vfs.get());
    if (model == nullptr) throw std::runtime_error(error);
    data = mj_makeData(model);
    mj_forward(model, data);
  }
  ~Scene() {
    mj_deleteData(data);
    mj_deleteModel(model);
  }
};

Scene& scene() {
  static Scene s;
  return s;
}

void render_camera(benchmark::State& state, const char* camera, bool depth) {
  const int side = static_cast<int>(state.range(0));
  clap::render::Renderer renderer(scene().model, {.width = side, .height = side});
  clap::render::DepthImage d;
  for (auto _ : state) {
    clap::robot::Image im = renderer.rgbd(scene().data, camera, depth ? &d : nullptr);
    benchmark::DoNotOptimize(im.rgb.data());
  }
  state.SetItemsProcessed(state.iterations());  // frames
  state.SetLabel(renderer.backend());
}

void BM_HeadRgb(benchmark::State& state) { render_camera(state, "head", false); }
void BM_WristRgb(benchmark::State& state) { render_camera(state, "wrist", false); }
void BM_HeadRgbd(benchmark::State& state) { render_camera(state, "head", true); }

// llvmpipe rasterises on its own threads: frames per wall-clock second count.
BENCHMARK(BM_HeadRgb)->Arg(96)->Arg(128)->Arg(224)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WristRgb)->Arg(96)->Arg(128)->Arg(224)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_HeadRgbd)->Arg(96)->Arg(224)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
