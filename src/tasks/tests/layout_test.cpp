// Scenes: goal layouts, randomisation, evaluation scenes between training
// scenes, JSON round trips.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>

#include "clap/tasks/scene_json.h"
#include "clap/tasks/scene_random.h"
#include "clap/tasks/task_layout.h"

namespace clap::tasks {
namespace {

using sim::Colours;
using sim::Task;

constexpr Task kTasks[] = {Task::kP1, Task::kP2, Task::kP4};

TEST(TaskLayout, P4SlotsFillTheLongPadWithTenMillimetresEachEnd) {
  const auto slots = goal_slots(Task::kP4);
  ASSERT_EQ(slots.size(), 4u);
  const auto size = pad_size(Task::kP4);
  // Outer faces of the two stacks sit 10 mm inside the long pad's ends (Sec. IV-A).
  EXPECT_NEAR(size[0] / 2 - (slots[1].offset_in_pad[0] + kHalfEdgeM), 0.010, 1e-12);
  EXPECT_NEAR(size[1] / 2 - kHalfEdgeM, 0.010, 1e-12);
  // Second layer rests exactly on the first.
  EXPECT_NEAR(slots[2].offset_in_pad[2] - slots[0].offset_in_pad[2], sim::kBlockEdgeM, 1e-12);
  EXPECT_EQ(slots[2].support, 0);
  EXPECT_EQ(slots[3].support, 1);
}

TEST(TaskLayout, GoalPosesFollowThePadYaw) {
  sim::SceneSpec s = random_scene(Task::kP4, Colours::kMono, 3).spec;
  s.pad.position = {0.3, 0.1};
  s.pad.yaw = M_PI / 2;  // long axis along world y
  const auto g = goal_poses(s);
  EXPECT_NEAR(g[0].position.x, 0.3, 1e-12);
  EXPECT_NEAR(g[0].position.y, 0.1 - kHalfEdgeM, 1e-12);
  EXPECT_NEAR(g[1].position.y, 0.1 + kHalfEdgeM, 1e-12);
  EXPECT_NEAR(yaw_of(g[3]), M_PI / 2, 1e-12);
}

TEST(TaskLayout, InstructionIsTheSameForBothColourSettingsAndNamesNoColour) {
  for (Task t : kTasks) {
    const auto mono = random_scene(t, Colours::kMono, 1).spec;
    const auto poly = random_scene(t, Colours::kPoly, 1).spec;
    EXPECT_EQ(mono.instruction, poly.instruction);
    for (const char* colour : {"red", "blue", "green", "yellow", "orange", "purple", "colour"})
      EXPECT_EQ(mono.instruction.find(colour), std::string::npos) << mono.instruction;
  }
}

TEST(TaskLayout, SymmetricYawResidualStaysWithinHalfThePeriod) {
  EXPECT_NEAR(symmetric_yaw_residual(0.0, M_PI / 2 + 0.1, 4), 0.1, 1e-12);
  EXPECT_NEAR(symmetric_yaw_residual(0.0, M_PI - 0.2, 2), -0.2, 1e-12);
  EXPECT_NEAR(symmetric_yaw_residual(0.3, -M_PI + 0.3, 2), 0.0, 1e-12);
  for (int i = 0; i < 100; ++i) {
    const double r = symmetric_yaw_residual(0.1 * i, -0.37 * i, 4);
    EXPECT_LE(std::fabs(r), M_PI / 4 + 1e-12);
  }
}

TEST(Randomise, ScenesNeverOverlapAndStayInTheRegion) {
  const RandomiseOptions opt;
  for (Task t : kTasks)
    for (std::uint64_t seed = 0; seed < 40; ++seed) {
      const auto g = random_scene(t, Colours::kPoly, seed, opt);
      const auto& s = g.spec;
      ASSERT_EQ(static_cast<int>(s.blocks.size()), sim::block_count(t));
      EXPECT_FALSE(objects_overlap(s)) << "task " << sim::to_string(t) << " seed " << seed;
      for (int a = -1; a < static_cast<int>(s.blocks.size()); ++a)
        for (int b = a + 1; b < static_cast<int>(s.blocks.size()); ++b)
          EXPECT_GE(footprint_gap(s, a, b), opt.clearance_m - 1e-12);
      for (const auto& b : s.blocks) {
        EXPECT_TRUE(opt.grid.region.contains(b.position[0], b.position[1]));
        EXPECT_NEAR(b.position[2], kHalfEdgeM, 1e-12);  // resting on the table
      }
      for (const Pose& p : goal_poses(s))
        EXPECT_TRUE(goal_region(t).contains(p.position.x, p.position.y));
    }
}

TEST(Randomise, SameSeedSameSceneOtherSeedOtherScene) {
  const auto a = random_scene(Task::kP2, Colours::kMono, 11).spec;
  const auto b = random_scene(Task::kP2, Colours::kMono, 11).spec;
  const auto c = random_scene(Task::kP2, Colours::kMono, 12).spec;
  EXPECT_EQ(scene_to_json(a), scene_to_json(b));
  EXPECT_NE(scene_to_json(a), scene_to_json(c));
}

TEST(Randomise, YawCoversTheFullCircle) {
  double lo = 10, hi = -10;
  for (std::uint64_t seed = 0; seed < 60; ++seed) {
    const auto s = random_scene(Task::kP1, Colours::kMono, seed).spec;
    lo = std::min({lo, s.pad.yaw, s.blocks[0].yaw});
    hi = std::max({hi, s.pad.yaw, s.blocks[0].yaw});
  }
  EXPECT_LT(lo, -2.5);
  EXPECT_GT(hi, 2.5);
}

// Azimuth about the base of a world point, radians.
double azimuth(const Pose& p) { return std::atan2(p.position.y, p.position.x); }

TEST(TaskLayout, LeftFirstPadYawTurnsOnlyP4sPadAndOnlyByHalfATurn) {
  for (double yaw = -3.1; yaw < 3.15; yaw += 0.1) {
    const double x = 0.33, y = -0.12;
    EXPECT_EQ(left_first_pad_yaw(Task::kP1, x, y, yaw), yaw);
    EXPECT_EQ(left_first_pad_yaw(Task::kP2, x, y, yaw), yaw);
    const double turned = left_first_pad_yaw(Task::kP4, x, y, yaw);
    // The same box: equal yaws modulo a half turn.
    EXPECT_NEAR(symmetric_yaw_residual(turned, yaw, 2), 0.0, 1e-12) << yaw;
    EXPECT_LE(std::sin(turned - std::atan2(y, x)), 1e-12) << yaw;
    EXPECT_EQ(left_first_pad_yaw(Task::kP4, x, y, turned), turned) << "the rule is idempotent";
  }
}

TEST(Randomise, P4sFirstStackIsOnTheRobotsLeftOfEveryDrawnPad) {
  // Training, evaluation and touching scenes alike: block0's slot at a larger
  // azimuth than block1's, so the side the demonstrations fill first is the
  // one a camera can tell (the pad itself looks the same either way round).
  std::vector<sim::SceneSpec> scenes;
  for (std::uint64_t seed = 0; seed < 40; ++seed) scenes.push_back(random_scene(Task::kP4, Colours::kMono, seed).spec);
  for (const auto& generated : evaluation_scenes(Task::kP4, Colours::kPoly, 40, 3)) scenes.push_back(generated.spec);
  for (const auto& s : scenes) {
    const auto goals = goal_poses(s);
    EXPECT_GT(azimuth(goals[0]), azimuth(goals[1])) << "seed " << s.seed;
    EXPECT_GT(azimuth(goals[2]), azimuth(goals[3])) << "seed " << s.seed;
  }
}

TEST(Randomise, PolyColoursAreDistinctMonoColoursEqual) {
  const auto poly = random_scene(Task::kP4, Colours::kPoly, 5).spec;
  const auto mono = random_scene(Task::kP4, Colours::kMono, 5).spec;
  std::set<std::array<float, 3>> p, m;
  for (const auto& b : poly.blocks) p.insert(b.rgb);
  for (const auto& b : mono.blocks) m.insert(b.rgb);
  EXPECT_EQ(p.size(), 4u);
  EXPECT_EQ(m.size(), 1u);
}

TEST(Randomise, TrainingScenesSitNearGridNodes) {
  const RandomiseOptions opt;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const auto s = random_scene(Task::kP2, Colours::kMono, seed, opt).spec;
    for (const auto& b : s.blocks) {
      const auto f = opt.grid.cell_fraction(b.position[0], b.position[1]);
      EXPECT_LE(std::fabs(f[0]), opt.grid.jitter_fraction + 1e-9);
      EXPECT_LE(std::fabs(f[1]), opt.grid.jitter_fraction + 1e-9);
    }
  }
}

TEST(EvaluationScenes, SitInsideTrainingCellsAwayFromEveryTrainingPosition) {
  const RandomiseOptions opt;
  for (Task t : kTasks) {
    const auto scenes = evaluation_scenes(t, Colours::kMono, 20, 99, opt);
    ASSERT_EQ(scenes.size(), 20u);
    int edge = 0, touching = 0;
    for (const auto& g : scenes) {
      EXPECT_FALSE(objects_overlap(g.spec, 1e-6));
      edge += g.kind == SceneKind::kNearEdge;
      touching += g.kind == SceneKind::kTouching;
      auto check = [&](double x, double y, double yaw) {
        const auto f = opt.grid.cell_fraction(x, y);
        // Training positions lie within the jitter of a node; these lie
        // beyond it in both axes, i.e. between training positions.
        EXPECT_GE(std::fabs(f[0]), 0.35 - 1e-9);
        EXPECT_GE(std::fabs(f[1]), 0.35 - 1e-9);
        EXPECT_GE(std::fabs(opt.grid.yaw_cell_fraction(yaw)), 0.35 - 1e-9);
      };
      auto by_contact = [&](int i) {
        return std::find(g.placed_by_contact.begin(), g.placed_by_contact.end(), i) !=
               g.placed_by_contact.end();
      };
      if (!by_contact(-1)) check(g.spec.pad.position[0], g.spec.pad.position[1], g.spec.pad.yaw);
      for (int i = 0; i < static_cast<int>(g.spec.blocks.size()); ++i)
        if (!by_contact(i))
          check(g.spec.blocks[i].position[0], g.spec.blocks[i].position[1], g.spec.blocks[i].yaw);
      if (g.kind == SceneKind::kTouching) {
        ASSERT_EQ(g.placed_by_contact.size(), 1u);
        double best = 1e9;
        const int m = g.placed_by_contact[0];
        for (int o = -1; o < static_cast<int>(g.spec.blocks.size()); ++o)
          if (o != m) best = std::min(best, std::fabs(footprint_gap(g.spec, m, o)));
        EXPECT_LT(best, 1e-9) << "a touching scene's block touches something";
      }
    }
    EXPECT_EQ(edge, 5);
    EXPECT_EQ(touching, 5);
  }
}

TEST(EvaluationScenes, ReproducibleFromTheSeed) {
  const auto a = evaluation_scenes(Task::kP4, Colours::kPoly, 6, 7);
  const auto b = evaluation_scenes(Task::kP4, Colours::kPoly, 6, 7);
  for (std::size_t i = 0; i < a.size(); ++i)
    EXPECT_EQ(generated_scene_to_json(a[i]), generated_scene_to_json(b[i]));
}

TEST(SceneJson, RoundTripIsExact) {
  const auto scenes = evaluation_scenes(Task::kP4, Colours::kPoly, 8, 1234);
  const auto path = std::filesystem::temp_directory_path() / "clap_tasks_scenes_test.json";
  write_scenes_file(path.string(), scenes);
  const auto back = read_scenes_file(path.string());
  std::filesystem::remove(path);
  ASSERT_EQ(back.size(), scenes.size());
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const auto& x = scenes[i].spec;
    const auto& y = back[i].spec;
    EXPECT_EQ(x.seed, y.seed);
    EXPECT_EQ(x.instruction, y.instruction);
    EXPECT_EQ(x.pad.yaw, y.pad.yaw);  // bit-exact doubles
    EXPECT_EQ(x.pad.position, y.pad.position);
    ASSERT_EQ(x.blocks.size(), y.blocks.size());
    for (std::size_t k = 0; k < x.blocks.size(); ++k) {
      EXPECT_EQ(x.blocks[k].position, y.blocks[k].position);
      EXPECT_EQ(x.blocks[k].yaw, y.blocks[k].yaw);
      EXPECT_EQ(x.blocks[k].rgb, y.blocks[k].rgb);
    }
    EXPECT_EQ(scenes[i].kind, back[i].kind);
    EXPECT_EQ(scenes[i].placed_by_contact, back[i].placed_by_contact);
  }
}

TEST(SceneJson, BadInputNamesTheProblem) {
  auto j = scene_to_json(random_scene(Task::kP2, Colours::kMono, 1).spec);
  auto missing = j;
  missing["pad"].erase("yaw");
  try {
    scene_from_json(missing);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("yaw"), std::string::npos) << e.what();
  }
  auto wrong_count = j;
  wrong_count["blocks"].erase(1);
  EXPECT_THROW(scene_from_json(wrong_count), std::invalid_argument);
  auto bad_task = j;
  bad_task["task"] = "P3";
  EXPECT_THROW(scene_from_json(bad_task), std::invalid_argument);
}

TEST(BuiltStructure, PutsEveryBlockOnItsGoal) {
  const auto s = built_structure(random_scene(Task::kP4, Colours::kPoly, 8).spec);
  const auto g = goal_poses(s);
  for (std::size_t i = 0; i < s.blocks.size(); ++i) {
    EXPECT_NEAR(s.blocks[i].position[0], g[i].position.x, 1e-12);
    EXPECT_NEAR(s.blocks[i].position[2], g[i].position.z, 1e-12);
  }
}

}  // namespace
}  // namespace clap::tasks
