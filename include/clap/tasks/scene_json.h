// JSON (de)serialisation of scenes (nlohmann_json). The format is the
// evaluation set on disk: a round trip is exact for every field.
//   {"task":"P2","colours":"mono","seed":7,"instruction":"...",
//    "pad":{"position":[x,y],"yaw":r,"size":[sx,sy],"rgb":[r,g,b]},
//    "blocks":[{"name":"block0","position":[x,y,z],"yaw":r,"rgb":[r,g,b]},...]}
// Metres and radians, world frame. Parsing errors throw std::invalid_argument
// naming the offending field.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "clap/sim/scene_spec.h"
#include "clap/tasks/scene_random.h"

namespace clap::tasks {

nlohmann::json scene_to_json(const sim::SceneSpec& scene);
sim::SceneSpec scene_from_json(const nlohmann::json& j);

// A generated scene: the scene's fields plus "kind" and "placed_by_contact".
nlohmann::json generated_scene_to_json(const GeneratedScene& scene);
GeneratedScene generated_scene_from_json(const nlohmann::json& j);

// {"scenes":[...]} files.
void write_scenes_file(const std::string& path, const std::vector<GeneratedScene>& scenes);
std::vector<GeneratedScene> read_scenes_file(const std::string& path);

}  // namespace clap::tasks
