// The MJCF text of a scene: the Z1 built from kinematics::kZ1Joints, the suction
// end-effector, the table, the pad, the blocks of a SceneSpec and the two cameras.
//
// Names other code relies on (all stable):
//   bodies   "link01".."link06", "flange" (the cup body), "block<i>" (free bodies)
//   geoms    "cup" (cylinder along flange x), "pad", "block<i>", "table"
//   sites    "tool" (lip centre, axes = link06 axes), "link06_site" (link06 origin)
//   joints   "joint1".."joint6", "block<i>_free"
//   actuators "act1".."act6" (position servos, ctrlrange = joint limits)
//   equality "suction<i>": weld flange -> block<i> (compliant: orientation), and
//            "suction<i>_lip": connect at the lip centre (stiff: position); inactive at load
//   cameras  "head" (third-person), "wrist" (on the flange, looking along the cup axis)
#pragma once

#include <string>

#include "clap/sim/scene_spec.h"
#include "clap/sim/sim_config.h"

namespace clap::sim {

inline constexpr const char* kHeadCamera = "head";
inline constexpr const char* kWristCamera = "wrist";
inline constexpr const char* kToolSite = "tool";
inline constexpr const char* kCupBody = "flange";
inline constexpr const char* kCupGeom = "cup";

// Throws std::invalid_argument if the spec or the config is inconsistent (block count
// for the task, non-finite poses, config.validate()).
std::string scene_mjcf(const SceneSpec& spec, const SimConfig& config);

// Checks a SceneSpec (block count matches the task, finite numbers, blocks above the
// table). Throws std::invalid_argument naming the problem.
void validate_scene(const SceneSpec& spec);

}  // namespace clap::sim
