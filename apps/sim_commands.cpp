// `clap sim ...`: scenes of the tasks of Sec. IV-A, their renders and MJCF,
// and closed-loop runs of the scripted expert judged as in Sec. IV-A/IV-D.
// Built only where clap_tasks has the simulator (CLAP_TASKS_HAVE_SIM).
#if defined(CLAP_TASKS_HAVE_SIM)
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "clap/common/files.h"
#include "clap/render/renderer.h"
#include "clap/sim/scene_mjcf.h"
#include "clap/sim/sim_robot.h"
#include "clap/tasks/scene_json.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/trial.h"
#include "clap/viz/image_io.h"
#include "command_registry.h"

namespace clap::cli {
namespace {
namespace fs = std::filesystem;

// `count` scenes from `seed`: evaluation scenes (between the training grid)
// or training scenes, one derived seed each.
std::vector<tasks::GeneratedScene> scene_set(sim::Task t, sim::Colours col, int count,
                                             std::uint64_t seed, bool eval) {
  if (eval) return tasks::evaluation_scenes(t, col, count, seed);
  std::vector<tasks::GeneratedScene> scenes;
  for (int i = 0; i < count; ++i)
    scenes.push_back(tasks::random_scene(t, col, derive_seed(seed, "train/" + std::to_string(i))));
  return scenes;
}

struct SceneArgs {
  std::string task = "P2";
  std::string colours = "mono";
  std::uint64_t seed = 0;
  std::string scenes_file;  // take the scene from a scenes.json instead
  int index = 0;
  bool built = false;
};

void add_scene_options(CLI::App* cmd, SceneArgs& a) {
  cmd->add_option("--task", a.task, "P1, P2 or P4")->capture_default_str();
  cmd->add_option("--seed", a.seed, "scene seed")->capture_default_str();
  cmd->add_option("--colours", a.colours, "mono or poly")->capture_default_str();
  cmd->add_option("--scenes", a.scenes_file, "take the scene from this scenes.json instead");
  cmd->add_option("--index", a.index, "which scene of --scenes")->capture_default_str();
  cmd->add_flag("--built", a.built, "the finished structure at its goal poses");
}

sim::SceneSpec make_scene(const SceneArgs& a) {
  sim::SceneSpec s;
  if (!a.scenes_file.empty()) {
    std::vector<tasks::GeneratedScene> all;
    try {
      all = tasks::read_scenes_file(a.scenes_file);
    } catch (const std::exception& e) {
      throw CommandError(e.what());
    }
    if (a.index < 0 || a.index >= static_cast<int>(all.size()))
      throw CommandError("--index " + std::to_string(a.index) + " is outside " + a.scenes_file +
                         " (" + std::to_string(all.size()) + " scenes)");
    s = all[static_cast<std::size_t>(a.index)].spec;
  } else {
    sim::Task task;
    sim::Colours colours;
    try {
      task = sim::task_from_string(a.task);
      colours = sim::colours_from_string(a.colours);
    } catch (const std::invalid_argument& e) {
      throw CommandError(e.what());
    }
    s = tasks::random_scene(task, colours, a.seed).spec;
  }
  return a.built ? tasks::built_structure(s) : s;
}

sim::SimConfig no_camera_config(std::uint64_t seed) {
  sim::SimConfig c;
  c.image_width = 0;
  c.image_height = 0;
  c.seed = seed;
  return c;
}

// Both cameras side by side, head on the left.
robot::Image side_by_side(const robot::Image& a, const robot::Image& b) {
  robot::Image out;
  out.width = a.width + b.width;
  out.height = std::max(a.height, b.height);
  out.rgb.assign(static_cast<std::size_t>(out.width) * out.height * 3, 0);
  for (int y = 0; y < out.height; ++y) {
    if (y < a.height)
      std::copy_n(&a.rgb[static_cast<std::size_t>(y) * a.width * 3], a.width * 3,
                  &out.rgb[static_cast<std::size_t>(y) * out.width * 3]);
    if (y < b.height)
      std::copy_n(&b.rgb[static_cast<std::size_t>(y) * b.width * 3], b.width * 3,
                  &out.rgb[(static_cast<std::size_t>(y) * out.width + a.width) * 3]);
  }
  return out;
}

void check_size(int px) {
  if (px < 16 || px > 2048 || px % 2)
    throw CommandError("--size must be an even number of pixels in [16, 2048], got " +
                       std::to_string(px));
}

nlohmann::json verdict_json(const tasks::ExpertTrialOutcome& out, const sim::SceneSpec& s) {
  return {{"success", out.verdict.success},
          {"error_mm", out.verdict.error_mm},
          {"failure_class", tasks::to_string(out.failure)},
          {"sim_seconds", out.record.sim_seconds},
          {"task", sim::to_string(s.task)},
          {"colours", sim::to_string(s.colours)},
          {"seed", s.seed},
          {"grasp_attempts", out.grasp_attempts},
          {"reason", out.verdict.reason}};
}

void write_trace_csv(const fs::path& path, const std::vector<tasks::ExpertTick>& trace) {
  std::string text = "time_s,command,regime,voltage_v,held_block,phase\n";
  char line[160];
  for (const auto& t : trace) {
    std::snprintf(line, sizeof line, "%.4f,%d,%s,%.5f,%d,%s\n", t.time_s,
                  static_cast<int>(t.command), std::string(to_string(t.regime)).c_str(),
                  t.voltage_v, t.held_block, tasks::to_string(t.phase));
    text += line;
  }
  write_text_atomically(path, text);
}

void add_sim_commands(CLI::App& app) {
  auto* sim_cmd = app.add_subcommand("sim", "simulated tasks: scenes, renders, MJCF, expert runs");
  sim_cmd->require_subcommand(1);

  // ---- render ----
  {
    auto args = std::make_shared<SceneArgs>();
    auto out = std::make_shared<std::string>();
    auto size = std::make_shared<int>(224);
    auto* c = sim_cmd->add_subcommand("render", "write both cameras' frames of a scene as PNG");
    add_scene_options(c, *args);
    c->add_option("--out", *out, "output folder")->required();
    c->add_option("--size", *size, "image width = height in pixels")->capture_default_str();
    c->callback([args, out, size] {
      check_size(*size);
      const sim::SceneSpec scene = make_scene(*args);
      sim::SimRobot robot(scene, no_camera_config(scene.seed));
      robot.reset();
      render::Renderer renderer(robot.model(), {*size, *size, false, false});
      fs::create_directories(*out);
      for (const char* cam : {sim::kHeadCamera, sim::kWristCamera}) {
        const fs::path p = fs::path(*out) / (std::string(cam) + ".png");
        viz::write_png(p, renderer.rgb(robot.data(), cam));
        std::printf("%s\n", p.string().c_str());
      }
    });
  }

  // ---- export-mjcf ----
  {
    auto args = std::make_shared<SceneArgs>();
    auto out = std::make_shared<std::string>();
    auto* c = sim_cmd->add_subcommand("export-mjcf", "write the MJCF of a scene");
    add_scene_options(c, *args);
    c->add_option("--out", *out, "scene.xml")->required();
    c->callback([args, out] {
      const sim::SceneSpec scene = make_scene(*args);
      write_text_atomically(*out, sim::scene_mjcf(scene, sim::SimConfig{}));
      std::printf("%s\n", out->c_str());
    });
  }

  // ---- scenes ----
  {
    auto task = std::make_shared<std::string>("P2");
    auto colours = std::make_shared<std::string>("mono");
    auto count = std::make_shared<int>(20);
    auto seed = std::make_shared<std::uint64_t>(0);
    auto eval = std::make_shared<bool>(false);
    auto out = std::make_shared<std::string>();
    auto* c = sim_cmd->add_subcommand(
        "scenes", "seeded scenes as JSON: training (grid) or --eval (between training scenes)");
    c->add_option("--task", *task, "P1, P2 or P4")->capture_default_str();
    c->add_option("--colours", *colours, "mono or poly")->capture_default_str();
    c->add_option("--count", *count, "number of scenes")->capture_default_str();
    c->add_option("--seed", *seed, "root seed")->capture_default_str();
    c->add_flag("--eval", *eval, "evaluation scenes (cell interiors, near-edge, touching)");
    c->add_option("--out", *out, "scenes.json")->required();
    c->callback([=] {
      if (*count < 1 || *count > 100000) throw CommandError("--count must be in [1, 100000]");
      sim::Task t;
      sim::Colours col;
      try {
        t = sim::task_from_string(*task);
        col = sim::colours_from_string(*colours);
      } catch (const std::invalid_argument& e) {
        throw CommandError(e.what());
      }
      const std::vector<tasks::GeneratedScene> scenes = scene_set(t, col, *count, *seed, *eval);
      tasks::write_scenes_file(*out, scenes);
      std::printf("%s: %d %s scenes of %s (%s)\n", out->c_str(), *count,
                  *eval ? "evaluation" : "training", task->c_str(), colours->c_str());
    });
  }

  // ---- run ----
  {
    auto args = std::make_shared<SceneArgs>();
    auto expert = std::make_shared<bool>(false);
    auto disassemble = std::make_shared<bool>(false);
    auto video = std::make_shared<std::string>();
    auto trace = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    auto size = std::make_shared<int>(240);
    auto sim_seed = std::make_shared<std::uint64_t>(0);
    auto* c = sim_cmd->add_subcommand("run", "run the scripted expert closed-loop and judge it");
    add_scene_options(c, *args);
    c->add_flag("--expert", *expert, "drive the arm with the scripted expert (required)");
    c->add_flag("--disassemble", *disassemble,
                "take the built structure apart in reverse order (implies --built)");
    c->add_option("--video", *video, "MP4 of both cameras, side by side");
    c->add_option("--trace", *trace,
                  "pressure-regime trace CSV (default: beside --video as <video>.csv)");
    c->add_option("--size", *size, "video frame height (each camera square)")
        ->capture_default_str();
    c->add_option("--sim-seed", *sim_seed, "seed of seal failures and sensor noise")
        ->capture_default_str();
    c->add_flag("--json", *json, "print the verdict as one JSON object");
    c->callback([=] {
      if (!*expert)
        throw CommandError(
            "sim run drives the scripted expert only: pass --expert (learned policies run "
            "through the evaluation commands)");
      check_size(*size);
      SceneArgs a = *args;
      if (*disassemble) a.built = true;
      const sim::SceneSpec scene = make_scene(a);
      tasks::ExpertTrialOptions opt;
      opt.sim = no_camera_config(*sim_seed);
      opt.expert.mode = *disassemble ? tasks::ExpertMode::kDisassemble : tasks::ExpertMode::kAssemble;
      opt.expert.seed = scene.seed;

      for (const std::string* path : {video.get(), trace.get()})
        if (!path->empty() && fs::path(*path).has_parent_path())
          fs::create_directories(fs::path(*path).parent_path());
      std::unique_ptr<viz::VideoWriter> writer;
      std::unique_ptr<render::Renderer> renderer;
      tasks::ExpertFrameHook hook;
      if (!video->empty()) {
        hook = [&](const sim::SimRobot& robot, const tasks::ExpertTick&) {
          if (!renderer) {
            renderer = std::make_unique<render::Renderer>(
                robot.model(), render::RenderOptions{*size, *size, false, false});
            writer = std::make_unique<viz::VideoWriter>(*video, 2 * *size, *size,
                                                        static_cast<int>(kControlHz));
          }
          writer->write(side_by_side(renderer->rgb(robot.data(), sim::kHeadCamera),
                                     renderer->rgb(robot.data(), sim::kWristCamera)));
        };
      }
      const tasks::ExpertTrialOutcome out = tasks::run_expert_trial(scene, opt, hook);
      if (writer) writer->close();
      std::string trace_path = *trace;
      if (trace_path.empty() && !video->empty())
        trace_path = fs::path(*video).replace_extension(".csv").string();
      if (!trace_path.empty()) write_trace_csv(trace_path, out.trace);
      if (*json) {
        std::printf("%s\n", verdict_json(out, scene).dump().c_str());
      } else {
        std::printf("%s %s seed %llu: %s, error %.2f mm, class %s, %.1f s simulated, %d presses\n",
                    sim::to_string(scene.task), sim::to_string(scene.colours),
                    static_cast<unsigned long long>(scene.seed),
                    out.verdict.success ? "success" : "failure", out.verdict.error_mm,
                    tasks::to_string(out.failure), out.record.sim_seconds, out.grasp_attempts);
        if (opt.expert.mode == tasks::ExpertMode::kAssemble) {
          const auto goals = tasks::goal_poses(scene);
          for (std::size_t i = 0; i < goals.size(); ++i) {
            const Pose& p = out.record.settled[i];
            std::printf("  %s at (%.1f, %.1f, %.1f) mm yaw %.1f deg; goal (%.1f, %.1f, %.1f)\n",
                        scene.blocks[i].name.c_str(), 1e3 * p.position.x, 1e3 * p.position.y,
                        1e3 * p.position.z, tasks::yaw_of(p) * 57.29577951308232,
                        1e3 * goals[i].position.x, 1e3 * goals[i].position.y,
                        1e3 * goals[i].position.z);
          }
          if (!out.verdict.success) std::printf("  reason: %s\n", out.verdict.reason.c_str());
        }
        if (!video->empty()) std::printf("video %s\n", video->c_str());
        if (!trace_path.empty()) std::printf("trace %s\n", trace_path.c_str());
      }
    });
  }

  // ---- expert-eval: success rate of the expert over seeded scenes ----
  {
    auto task = std::make_shared<std::string>("P2");
    auto colours = std::make_shared<std::string>("poly");
    auto count = std::make_shared<int>(20);
    auto seed = std::make_shared<std::uint64_t>(0);
    auto eval = std::make_shared<bool>(false);
    auto disassemble = std::make_shared<bool>(false);
    auto* c = sim_cmd->add_subcommand(
        "expert-eval", "the scripted expert's success over seeded scenes (one JSON line each)");
    c->add_option("--task", *task, "P1, P2 or P4")->capture_default_str();
    c->add_option("--colours", *colours, "mono or poly")->capture_default_str();
    c->add_option("--count", *count, "number of scenes")->capture_default_str();
    c->add_option("--seed", *seed, "root seed")->capture_default_str();
    c->add_flag("--eval", *eval, "evaluation scenes instead of training scenes");
    c->add_flag("--disassemble", *disassemble, "disassemble built structures instead");
    c->callback([=] {
      if (*count < 1) throw CommandError("--count must be >= 1");
      sim::Task t;
      sim::Colours col;
      try {
        t = sim::task_from_string(*task);
        col = sim::colours_from_string(*colours);
      } catch (const std::invalid_argument& e) {
        throw CommandError(e.what());
      }
      const std::vector<tasks::GeneratedScene> scenes = scene_set(t, col, *count, *seed, *eval);
      int ok = 0;
      double error_sum = 0;
      for (const auto& g : scenes) {
        tasks::ExpertTrialOptions opt;
        opt.sim = no_camera_config(g.spec.seed);
        opt.expert.mode =
            *disassemble ? tasks::ExpertMode::kDisassemble : tasks::ExpertMode::kAssemble;
        opt.expert.seed = g.spec.seed;
        const sim::SceneSpec s = *disassemble ? tasks::built_structure(g.spec) : g.spec;
        const auto out = tasks::run_expert_trial(s, opt);
        ok += out.verdict.success;
        if (out.verdict.success) error_sum += out.verdict.error_mm;
        auto j = verdict_json(out, s);
        j["kind"] = tasks::to_string(g.kind);
        std::printf("%s\n", j.dump().c_str());
        std::fflush(stdout);
      }
      std::printf("%s\n", nlohmann::json{{"task", *task},
                                         {"colours", *colours},
                                         {"scenes", *eval ? "evaluation" : "training"},
                                         {"mode", *disassemble ? "disassemble" : "assemble"},
                                         {"trials", *count},
                                         {"successes", ok},
                                         {"success_rate", static_cast<double>(ok) / *count},
                                         {"mean_error_mm", ok ? error_sum / ok : 0.0}}
                              .dump()
                              .c_str());
    });
  }
}

}  // namespace

CLAP_REGISTER_COMMANDS(sim, add_sim_commands);

}  // namespace clap::cli

#endif  // CLAP_TASKS_HAVE_SIM
