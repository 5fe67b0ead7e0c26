// `clap data ...`: conversion (eq. 8), subsampling, manifests, verification
// and the analyses of Sec. III-D / IV-A over a folder of episode files.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "clap/common/files.h"
#include "clap/common/progress.h"
#include "clap/data/analysis.h"
#include "clap/data/conversion.h"
#include "clap/data/episode_io.h"
#include "clap/data/figures.h"
#include "clap/data/manifest.h"
#include "clap/data/mixture.h"
#include "clap/kinematics/z1_kinematics.h"
#include "clap/sim/scene_spec.h"
#include "clap/tasks/task_layout.h"
#include "clap/viz/image_io.h"
#include "command_registry.h"

namespace clap::cli {
namespace {
namespace fs = std::filesystem;
using namespace clap::data;

// The paper's figures, printed beside ours (Sec. III-D, IV-A).
constexpr double kPaperDwellForwardFirstS = 14.6;
constexpr double kPaperDwellForwardSecondS = 26.4;
constexpr double kPaperDwellReverseS = 0.5;
constexpr double kPaperPatchShare = 0.083;
constexpr double kPaperMinutes = 196;
constexpr int kPaperTrajectories = 567;
constexpr int kPaperTrainingFrames = 146774;
constexpr double kPaperSpanXmm = 360, kPaperSpanYmm = 755, kPaperAreaCm2 = 2374;
constexpr double kPaperTravelMedianMm = 270;

Vec3 tool_position(const JointVector& q) {
  return kinematics::forward_kinematics(q, kinematics::Frame::kTool).position;
}

std::vector<fs::path> episode_files(const fs::path& dir) {
  if (!fs::exists(dir)) throw CommandError(dir.string() + " does not exist");
  if (fs::is_regular_file(dir)) return {dir};
  auto files = list_episode_files(dir);
  if (files.empty()) throw CommandError(dir.string() + " holds no episode files (*.hdf5)");
  return files;
}

// Goal centres of the blocks from the pad pose in the last privileged row
// (cup xyz, pad x, y, yaw, then blocks): tasks::goal_slots in the pad frame.
std::vector<Vec3> goal_centres(const Episode& e) {
  std::vector<Vec3> out;
  if (e.privileged_state.empty() || e.privileged_state.back().size() < 6) return out;
  sim::Task task;
  try {
    task = sim::task_from_string(e.meta.task);
  } catch (const std::exception&) {
    return out;
  }
  const auto& row = e.privileged_state.back();
  const double px = row[3], py = row[4], yaw = row[5];
  const double c = std::cos(yaw), s = std::sin(yaw);
  for (const tasks::GoalSlot& slot : tasks::goal_slots(task)) {
    const auto& o = slot.offset_in_pad;
    out.push_back({px + c * o[0] - s * o[1], py + s * o[0] + c * o[1], o[2]});
  }
  return out;
}

// Converts one file; `out` is a file path.
void convert_file(const fs::path& in, const fs::path& out, const ReversalConfig& cfg, int stride) {
  Episode e = read_episode(in);
  if (e.meta.reversed) {
    throw CommandError(in.string() + " is already reversed (attribute reversed = 1)");
  }
  if (e.meta.direction != Direction::kReverse) {
    throw CommandError(in.string() + " was recorded forward; only disassemblies (direction reverse) are reversed");
  }
  e = reverse_episode(e, cfg);
  if (stride > 1) e = subsample_episode(e, stride);
  write_episode(out, e);
}

void add_reverse(CLI::App& data) {
  auto* cmd = data.add_subcommand("reverse", "Time-reverse recorded disassemblies into training episodes (eq. 8)");
  static fs::path in, out;
  static bool plain = false;
  static int stride = 1;
  cmd->add_option("IN", in, "episode file or folder of episodes")->required();
  cmd->add_option("OUT", out, "output file or folder")->required();
  cmd->add_flag("--plain", plain, "plain eq. (8): no re-derived seal timing");
  cmd->add_option("--stride", stride, "also subsample to every N-th frame")->check(CLI::PositiveNumber);
  cmd->callback([] {
    ReversalConfig cfg;
    cfg.rederive_seal_timing = !plain;
    if (fs::is_regular_file(in)) {
      convert_file(in, fs::is_directory(out) ? out / in.filename() : out, cfg, stride);
      std::printf("reversed %s -> %s\n", in.c_str(), out.c_str());
      return;
    }
    const auto files = episode_files(in);
    fs::create_directories(out);
    if (fs::equivalent(in, out)) throw CommandError("OUT must differ from IN");
    Progress progress("reverse", std::int64_t(files.size()));
    std::size_t done = 0, skipped = 0;
    for (const auto& f : files) {
      const EpisodeMeta m = read_episode_meta(f);
      if (m.reversed || m.direction != Direction::kReverse) {
        // Already a training episode, or recorded forward (a pick patch): copied as it is.
        ++skipped;
        fs::copy_file(f, out / f.filename(), fs::copy_options::overwrite_existing);
      } else {
        convert_file(f, out / f.filename(), cfg, stride);
      }
      progress.update(std::int64_t(++done));
    }
    progress.finish();
    write_manifest(out, build_manifest(out));
    std::printf("reversed %zu episodes into %s (%zu forward or already reversed, copied as they are); manifest written\n",
                files.size() - skipped, out.c_str(), skipped);
  });
}

void add_subsample(CLI::App& data) {
  auto* cmd = data.add_subcommand("subsample", "Keep every N-th frame (training frames)");
  static fs::path in, out;
  static int stride = 2;
  cmd->add_option("IN", in, "episode file or folder")->required();
  cmd->add_option("OUT", out, "output folder")->required();
  cmd->add_option("--stride", stride, "keep every N-th frame")->check(CLI::PositiveNumber);
  cmd->callback([] {
    const auto files = episode_files(in);
    fs::create_directories(out);
    for (const auto& f : files) write_episode(out / f.filename(), subsample_episode(read_episode(f), stride));
    write_manifest(out, build_manifest(out));
    std::printf("subsampled %zu episodes (stride %d) into %s\n", files.size(), stride, out.c_str());
  });
}

void add_manifest(CLI::App& data) {
  auto* cmd = data.add_subcommand("manifest", "Write DIR/manifest.json (episodes, frames, sha256)");
  static fs::path dir;
  cmd->add_option("DIR", dir, "dataset folder")->required()->check(CLI::ExistingDirectory);
  cmd->callback([] {
    const Manifest m = build_manifest(dir);
    write_manifest(dir, m);
    std::printf("%zu episodes listed in %s\n", m.episodes.size(), (dir / "manifest.json").c_str());
  });
}

// SOURCE is a folder, or FOLDER:N to link each of its episodes N times.
MixSource parse_mix_source(const std::string& spec, std::size_t index) {
  MixSource s;
  s.prefix = "s" + std::to_string(index) + "_";
  const auto colon = spec.rfind(':');
  const std::string count = colon == std::string::npos ? "" : spec.substr(colon + 1);
  if (!count.empty() && std::all_of(count.begin(), count.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    s.dir = spec.substr(0, colon);
    s.links = std::stoi(count);
    if (s.links < 1) throw CommandError("'" + spec + "': the links after ':' must be >= 1");
  } else {
    s.dir = spec;
  }
  s.numbered = s.links > 1;
  return s;
}

void add_mix(CLI::App& data) {
  auto* cmd = data.add_subcommand(
      "mix", "Make a training folder of links to several corpora, each weighed by its number of links");
  static fs::path out;
  static std::vector<std::string> specs, exclude;
  cmd->add_option("SOURCE", specs,
                  "corpus folders (searched recursively, raw/ left out); FOLDER:N links each episode N times")
      ->required();
  cmd->add_option("--out", out, "the training folder; emptied first, and only if it holds nothing but links")
      ->required();
  cmd->add_option("--exclude", exclude, "leave out episodes whose path in their source matches this glob (repeatable)")
      ->allow_extra_args(false);
  cmd->callback([] {
    std::vector<MixSource> sources;
    for (const std::string& spec : specs) sources.push_back(parse_mix_source(spec, sources.size()));
    std::vector<MixCount> counts;
    try {
      counts = link_mixture(sources, exclude, out);
    } catch (const std::exception& e) {
      throw CommandError(e.what());
    }
    int links = 0;
    for (std::size_t i = 0; i < counts.size(); ++i) {
      const MixCount& c = counts[i];
      std::printf("%-48s %5d episodes x %d = %5d links%s\n", c.dir.c_str(), c.episodes, sources[i].links, c.links,
                  c.excluded > 0 ? (" (" + std::to_string(c.excluded) + " excluded)").c_str() : "");
      links += c.links;
    }
    std::printf("%d links in %s (what went in: %s)\n", links, out.c_str(), (out / "mixture.json").c_str());
    for (const MixCount& c : counts)
      if (c.episodes == 0) throw CommandError(c.dir.string() + " gave no episodes; is the folder right?");
  });
}

void add_verify(CLI::App& data) {
  auto* cmd = data.add_subcommand("verify", "Check every episode loads and matches manifest.json");
  static fs::path dir;
  cmd->add_option("DIR", dir, "dataset folder")->required()->check(CLI::ExistingDirectory);
  cmd->callback([] {
    const VerifyReport r = verify_dataset(dir);
    for (const auto& p : r.problems) std::printf("PROBLEM %s\n", p.c_str());
    if (!r.ok()) {
      throw CommandError(std::to_string(r.problems.size()) + " problem(s) in " + dir.string());
    }
    std::printf("ok: %zu episodes load and match the manifest\n", r.checked);
  });
}

nlohmann::json quartiles_json(const Quartiles& q) {
  return {{"q25", q.q25}, {"median", q.median}, {"q75", q.q75}, {"count", q.count}};
}

void add_dwell(CLI::App& data) {
  auto* cmd = data.add_subcommand(
      "dwell", "tau_dwell per placement, forward vs reverse, and Fig. 5b (Sec. III-D)");
  static std::vector<fs::path> dirs;
  static fs::path png, json_out;
  static double radius_mm = 20.0;
  static std::string task;
  cmd->add_option("DIR", dirs, "folders (or files) of full-task episodes")->required();
  cmd->add_option("--task", task, "only this task (P1, P2, P4); the paper's figures are P2");
  cmd->add_option("--out", png, "Fig. 5b as PNG");
  cmd->add_option("--json", json_out, "figures as JSON");
  cmd->add_option("--radius-mm", radius_mm, "ball radius around the release point")->check(CLI::PositiveNumber);
  cmd->callback([] {
    std::vector<Episode> episodes;
    ReadOptions no_images;
    no_images.images = false;
    for (const auto& d : dirs)
      for (const auto& f : episode_files(d)) episodes.push_back(read_episode(f, no_images));
    std::vector<const Episode*> fwd, rev;
    std::size_t ignored = 0;
    for (const Episode& e : episodes) {
      if (e.meta.segment != SegmentKind::kFull || (!task.empty() && e.meta.task != task)) continue;
      if (e.meta.direction == Direction::kForward && !e.meta.reversed) fwd.push_back(&e);
      else if (e.meta.direction == Direction::kReverse && e.meta.reversed) rev.push_back(&e);
      else ++ignored;  // a raw disassembly: its releases are drops, not placements
    }
    DwellConfig cfg;
    cfg.radius_m = radius_mm / 1000.0;
    const DwellGroup gf = analyse_dwell(fwd, "forward", tool_position, cfg, goal_centres);
    const DwellGroup gr = analyse_dwell(rev, "reverse", tool_position, cfg, goal_centres);
    if (gf.episodes + gr.episodes == 0) throw CommandError("no full-task episode with a placement");
    if (ignored) std::printf("(%zu unconverted disassemblies ignored: run `clap data reverse` first)\n", ignored);
    std::printf("tau_dwell inside %.0f mm of the release point, median [IQR] s\n", radius_mm);
    std::printf("%-9s %8s %22s %22s %10s %14s\n", "", "episodes", "first block", "second block",
                "share", "goal err mm");
    for (const DwellGroup* g : {&gf, &gr}) {
      auto cell = [&](std::size_t i) {
        if (i >= g->dwell_by_index.size()) return std::string("-");
        const Quartiles& q = g->dwell_by_index[i];
        char b[64];
        std::snprintf(b, sizeof b, "%.2f [%.2f,%.2f] n=%zu", q.median, q.q25, q.q75, q.count);
        return std::string(b);
      };
      std::printf("%-9s %8zu %22s %22s %9.1f%% %8.1f (n=%zu)\n", g->label.c_str(), g->episodes,
                  cell(0).c_str(), cell(1).c_str(), 100 * g->hesitation_share_median,
                  1000 * g->goal_error_m.median, g->goal_error_m.count);
    }
    std::printf("paper (100 + 100 episodes, P2): forward %.1f s / %.1f s, reverse %.1f s; forward ~40%% hesitating\n",
                kPaperDwellForwardFirstS, kPaperDwellForwardSecondS, kPaperDwellReverseS);
    if (!png.empty()) {
#if CLAP_DATA_HAVE_FIGURES
      save_dwell_figure(png, gf, gr, cfg.radius_m);
      std::printf("Fig. 5b -> %s\n", png.c_str());
#else
      throw CommandError("this build has no plotting (clap_viz without plot.cpp)");
#endif
    }
    if (!json_out.empty()) {
      nlohmann::json j;
      for (const DwellGroup* g : {&gf, &gr}) {
        nlohmann::json jg;
        jg["episodes"] = g->episodes;
        jg["dwell_all_s"] = quartiles_json(g->dwell_all);
        for (const auto& q : g->dwell_by_index) jg["dwell_by_placement_s"].push_back(quartiles_json(q));
        jg["hesitation_share_median"] = g->hesitation_share_median;
        jg["goal_error_m"] = quartiles_json(g->goal_error_m);
        jg["curve"] = {{"t_before_release_s", g->curve_t_s}, {"median_m", g->curve_median_m},
                       {"q25_m", g->curve_q25_m}, {"q75_m", g->curve_q75_m}};
        j[g->label] = jg;
      }
      j["paper"] = {{"forward_first_s", kPaperDwellForwardFirstS},
                    {"forward_second_s", kPaperDwellForwardSecondS},
                    {"reverse_s", kPaperDwellReverseS}};
      write_text_atomically(json_out, j.dump(2) + "\n");
    }
  });
}

void print_extent(const char* label, const Extent& x) {
  std::printf("  %-5s %5zu events  span %4.0f x %4.0f mm  hull %6.0f cm^2  box %6.0f cm^2\n", label,
              x.events, 1000 * x.x_span_m, 1000 * x.y_span_m, 1e4 * x.hull_area_m2, 1e4 * x.box_area_m2);
}

std::string format_mm(double m) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%+.1f", 1000.0 * m);
  return buf;
}

void add_stats(CLI::App& data) {
  auto* cmd = data.add_subcommand("stats", "Corpus statistics of Sec. IV-A (frames, patches, coverage, travel)");
  static std::vector<fs::path> dirs;
  static int stride = 2;
  static fs::path json_out;
  cmd->add_option("DIR", dirs, "dataset folders or files")->required();
  cmd->add_option("--stride", stride, "temporal subsampling to training frames")->check(CLI::PositiveNumber);
  cmd->add_option("--json", json_out, "figures as JSON");
  cmd->callback([] {
    std::vector<fs::path> files;
    for (const auto& d : dirs) {
      const auto f = episode_files(d);
      files.insert(files.end(), f.begin(), f.end());
    }
    const CorpusStats s = corpus_stats(files, tool_position, stride);
    std::printf("trajectories %zu (%zu full, %zu phase patches)   paper %d (375 + 192)\n", s.trajectories,
                s.full, s.patches, kPaperTrajectories);
    std::printf("recorded     %.1f min, %zu frames at 30 Hz      paper %.0f min\n", s.minutes, s.frames,
                kPaperMinutes);
    std::printf("training     %zu frames (stride %d)             paper %d\n", s.training_frames, stride,
                kPaperTrainingFrames);
    std::printf("patch share  %.1f %% of training frames          paper %.1f %%\n", 100 * s.patch_frame_share,
                100 * kPaperPatchShare);
    std::printf("contact events (suction on/off edges) at the tool by FK; area = convex hull of (x, y):\n");
    print_extent("all", s.all);
    for (const auto& [task, x] : s.by_task) print_extent(task.c_str(), x);
    std::printf("  paper: %.0f x %.0f mm, %.0f cm^2 over 1942 events\n", kPaperSpanXmm, kPaperSpanYmm, kPaperAreaCm2);
    std::printf("travel pick-up -> set-down (3-D, tool): median %.0f mm, %.0f..%.0f mm (n=%zu)   paper %.0f mm, 97..683\n",
                1000 * s.travel_m.median, 1000 * s.travel_min_m, 1000 * s.travel_max_m, s.travel_m.count,
                kPaperTravelMedianMm);
    auto mm = [](const Quartiles& q) {
      return std::to_string(q.count) + " grasps, " + format_mm(q.q25) + " / " + format_mm(q.median) +
             " / " + format_mm(q.q75) + " mm";
    };
    std::printf("grasp press, tool above the face at the suck edge (q25 / median / q75):\n");
    std::printf("  forward   measured %s   targets down to %s\n", mm(s.grasp_height_forward_m).c_str(),
                mm(s.grasp_target_forward_m).c_str());
    std::printf("  reversed  measured %s   targets down to %s\n", mm(s.grasp_height_reversed_m).c_str(),
                mm(s.grasp_target_reversed_m).c_str());
    if (!json_out.empty()) {
      auto ext = [](const Extent& x) {
        return nlohmann::json{{"events", x.events}, {"x_span_m", x.x_span_m}, {"y_span_m", x.y_span_m},
                              {"hull_area_m2", x.hull_area_m2}, {"box_area_m2", x.box_area_m2}};
      };
      nlohmann::json j{{"trajectories", s.trajectories}, {"full", s.full}, {"patches", s.patches},
                       {"minutes", s.minutes}, {"frames", s.frames}, {"stride", stride},
                       {"training_frames", s.training_frames}, {"patch_frame_share", s.patch_frame_share},
                       {"contact_extent", ext(s.all)}, {"travel_m", quartiles_json(s.travel_m)},
                       {"travel_min_m", s.travel_min_m}, {"travel_max_m", s.travel_max_m},
                       {"grasp_height_forward_m", quartiles_json(s.grasp_height_forward_m)},
                       {"grasp_target_forward_m", quartiles_json(s.grasp_target_forward_m)},
                       {"grasp_height_reversed_m", quartiles_json(s.grasp_height_reversed_m)},
                       {"grasp_target_reversed_m", quartiles_json(s.grasp_target_reversed_m)}};
      for (const auto& [task, x] : s.by_task) j["by_task"][task] = ext(x);
      write_text_atomically(json_out, j.dump(2) + "\n");
    }
  });
}

// A contact sheet: `rows` frames spread over the episode, one row each, every
// camera side by side (head, wrist, then the rest by name), each shown at
// `scale` times its pixels so a 96 px frame can be read by eye.
void add_frames(CLI::App& data) {
  auto* cmd = data.add_subcommand("frames", "Write a PNG contact sheet of an episode's camera frames");
  static fs::path episode, out;
  static int rows = 6, scale = 2;
  cmd->add_option("EPISODE", episode, "episode file (.hdf5)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", out, "PNG to write")->required();
  cmd->add_option("--rows", rows, "frames shown, evenly spaced")->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--scale", scale, "pixel replication")->check(CLI::Range(1, 8))->capture_default_str();
  cmd->callback([] {
    const Episode e = read_episode(episode);
    std::vector<std::string> cameras;
    for (const char* first : {"third_person", "wrist"})
      if (e.images.count(first)) cameras.emplace_back(first);
    for (const auto& [name, seq] : e.images)
      if (std::find(cameras.begin(), cameras.end(), name) == cameras.end()) cameras.push_back(name);
    if (cameras.empty() || e.length() == 0) throw CommandError(episode.string() + " has no camera frames");
    int cell = 0;
    for (const auto& c : cameras) cell = std::max({cell, e.images.at(c).width, e.images.at(c).height});
    cell *= scale;
    const int gap = 4;
    robot::Image sheet;
    sheet.width = static_cast<int>(cameras.size()) * (cell + gap) - gap;
    sheet.height = rows * (cell + gap) - gap;
    sheet.rgb.assign(static_cast<std::size_t>(sheet.width) * sheet.height * 3, 255);
    const std::size_t T = e.length();
    for (int r = 0; r < rows; ++r) {
      const std::size_t t = rows == 1 ? 0 : static_cast<std::size_t>(r) * (T - 1) / static_cast<std::size_t>(rows - 1);
      for (std::size_t c = 0; c < cameras.size(); ++c) {
        const ImageSequence& seq = e.images.at(cameras[c]);
        if (t >= seq.size()) continue;
        const std::uint8_t* frame = seq.frames.data() + t * static_cast<std::size_t>(seq.width) * seq.height * 3;
        for (int y = 0; y < seq.height * scale; ++y)
          for (int x = 0; x < seq.width * scale; ++x) {
            const std::uint8_t* src = frame + (static_cast<std::size_t>(y / scale) * seq.width + x / scale) * 3;
            std::uint8_t* dst = &sheet.rgb[(static_cast<std::size_t>(r * (cell + gap) + y) * sheet.width +
                                            static_cast<int>(c) * (cell + gap) + x) * 3];
            std::copy_n(src, 3, dst);
          }
      }
    }
    viz::write_png(out, sheet);
    std::string names;
    for (const auto& c : cameras) names += (names.empty() ? "" : ", ") + c;
    std::printf("%s: %d frames of %zu, cameras %s\n", out.c_str(), rows, T, names.c_str());
  });
}

}  // namespace
}  // namespace clap::cli

CLAP_REGISTER_COMMANDS(data, [](CLI::App& app) {
  auto* data = app.add_subcommand("data", "Episodes and datasets: reverse, subsample, manifest, verify, mix, dwell, stats");
  data->require_subcommand(1);
  clap::cli::add_reverse(*data);
  clap::cli::add_subsample(*data);
  clap::cli::add_manifest(*data);
  clap::cli::add_verify(*data);
  clap::cli::add_mix(*data);
  clap::cli::add_dwell(*data);
  clap::cli::add_stats(*data);
  clap::cli::add_frames(*data);
});
