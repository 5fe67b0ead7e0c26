#include "clap/tasks/scene_json.h"

#include <stdexcept>

#include "clap/common/files.h"

namespace clap::tasks {
namespace {

using nlohmann::json;

const json& field(const json& j, const char* name, const std::string& where) {
  if (!j.is_object()) throw std::invalid_argument(where + ": expected a JSON object");
  auto it = j.find(name);
  if (it == j.end()) throw std::invalid_argument(where + ": missing field '" + name + "'");
  return *it;
}

template <typename T, std::size_t N>
std::array<T, N> array_field(const json& j, const char* name, const std::string& where) {
  const json& a = field(j, name, where);
  if (!a.is_array() || a.size() != N)
    throw std::invalid_argument(where + "." + name + ": expected an array of " +
                                std::to_string(N) + " numbers");
  std::array<T, N> out{};
  for (std::size_t i = 0; i < N; ++i) {
    if (!a[i].is_number())
      throw std::invalid_argument(where + "." + name + "[" + std::to_string(i) +
                                  "]: not a number");
    out[i] = a[i].get<T>();
  }
  return out;
}

double number_field(const json& j, const char* name, const std::string& where) {
  const json& v = field(j, name, where);
  if (!v.is_number()) throw std::invalid_argument(where + "." + name + ": not a number");
  return v.get<double>();
}

}  // namespace

json scene_to_json(const sim::SceneSpec& s) {
  json blocks = json::array();
  for (const auto& b : s.blocks)
    blocks.push_back({{"name", b.name}, {"position", b.position}, {"yaw", b.yaw}, {"rgb", b.rgb}});
  return {{"task", sim::to_string(s.task)},
          {"colours", sim::to_string(s.colours)},
          {"seed", s.seed},
          {"instruction", s.instruction},
          {"pad",
           {{"position", s.pad.position},
            {"yaw", s.pad.yaw},
            {"size", s.pad.size},
            {"rgb", s.pad.rgb}}},
          {"blocks", blocks}};
}

sim::SceneSpec scene_from_json(const json& j) {
  const std::string where = "scene";
  sim::SceneSpec s;
  try {
    s.task = sim::task_from_string(field(j, "task", where).get<std::string>());
    s.colours = sim::colours_from_string(field(j, "colours", where).get<std::string>());
  } catch (const json::exception& e) {
    throw std::invalid_argument(where + ": task/colours must be strings (" + e.what() + ")");
  }
  const json& seed = field(j, "seed", where);
  if (!seed.is_number_unsigned() && !(seed.is_number_integer() && seed.get<long long>() >= 0))
    throw std::invalid_argument(where + ".seed: expected a non-negative integer");
  s.seed = seed.get<std::uint64_t>();
  const json& text = field(j, "instruction", where);
  if (!text.is_string()) throw std::invalid_argument(where + ".instruction: expected a string");
  s.instruction = text.get<std::string>();
  const json& pad = field(j, "pad", where);
  s.pad.position = array_field<double, 2>(pad, "position", "scene.pad");
  s.pad.yaw = number_field(pad, "yaw", "scene.pad");
  s.pad.size = array_field<double, 2>(pad, "size", "scene.pad");
  s.pad.rgb = array_field<float, 3>(pad, "rgb", "scene.pad");
  const json& blocks = field(j, "blocks", where);
  if (!blocks.is_array()) throw std::invalid_argument("scene.blocks: expected an array");
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const std::string w = "scene.blocks[" + std::to_string(i) + "]";
    sim::BlockSpec b;
    const json& name = field(blocks[i], "name", w);
    if (!name.is_string()) throw std::invalid_argument(w + ".name: expected a string");
    b.name = name.get<std::string>();
    b.position = array_field<double, 3>(blocks[i], "position", w);
    b.yaw = number_field(blocks[i], "yaw", w);
    b.rgb = array_field<float, 3>(blocks[i], "rgb", w);
    s.blocks.push_back(b);
  }
  if (static_cast<int>(s.blocks.size()) != sim::block_count(s.task))
    throw std::invalid_argument("scene.blocks: task " + std::string(sim::to_string(s.task)) +
                                " needs " + std::to_string(sim::block_count(s.task)) +
                                " blocks, found " + std::to_string(s.blocks.size()));
  return s;
}

json generated_scene_to_json(const GeneratedScene& g) {
  json j = scene_to_json(g.spec);
  j["kind"] = to_string(g.kind);
  j["placed_by_contact"] = g.placed_by_contact;
  return j;
}

GeneratedScene generated_scene_from_json(const json& j) {
  GeneratedScene g;
  g.spec = scene_from_json(j);
  const json& kind = field(j, "kind", "scene");
  if (!kind.is_string()) throw std::invalid_argument("scene.kind: expected a string");
  g.kind = scene_kind_from_string(kind.get<std::string>());
  if (auto it = j.find("placed_by_contact"); it != j.end()) {
    if (!it->is_array()) throw std::invalid_argument("scene.placed_by_contact: expected an array");
    for (const json& v : *it) {
      if (!v.is_number_integer())
        throw std::invalid_argument("scene.placed_by_contact: expected integers");
      g.placed_by_contact.push_back(v.get<int>());
    }
  }
  return g;
}

void write_scenes_file(const std::string& path, const std::vector<GeneratedScene>& scenes) {
  json arr = json::array();
  for (const auto& s : scenes) arr.push_back(generated_scene_to_json(s));
  // 17 significant digits: doubles round-trip exactly.
  write_text_atomically(path, json{{"scenes", arr}}.dump(1) + "\n");
}

std::vector<GeneratedScene> read_scenes_file(const std::string& path) {
  json j;
  try {
    j = json::parse(read_text(path));
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(path + ": not valid JSON (" + e.what() + ")");
  }
  const json& arr = field(j, "scenes", path);
  if (!arr.is_array()) throw std::invalid_argument(path + ": 'scenes' must be an array");
  std::vector<GeneratedScene> out;
  for (const json& s : arr) out.push_back(generated_scene_from_json(s));
  return out;
}

}  // namespace clap::tasks
