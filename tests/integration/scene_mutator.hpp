#pragma once
// A deterministic scene mutator for the fault tests: from a scene and a seed, `count` variants of its text,
// each with one change a user or a broken tool might make — a key deleted, a value of the wrong type,
// NaN / infinite / huge / negative / zero / denormal numbers, integers beyond 64 bits, nesting past the
// parser's limit, unknown keys, empty arrays, strings where numbers go — and participant names that are
// numbers, look like indices, are empty or repeat another's.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

namespace drench::test {

struct Mutation {
  std::string what;  // "delete /time/dt", "/coupling/thickness = 1e999"
  std::string text;  // the mutated scene file
};

// Every node's JSON pointer (the root's is "").
inline void node_paths(const nlohmann::json& j, const nlohmann::json::json_pointer& at,
                       std::vector<nlohmann::json::json_pointer>& out) {
  out.push_back(at);
  if (j.is_object())
    for (const auto& [k, v] : j.items()) node_paths(v, at / k, out);
  if (j.is_array())
    for (size_t i = 0; i < j.size(); ++i) node_paths(j[i], at / i, out);
}

// A value JSON cannot hold or nlohmann would rewrite travels as a marker string replaced in the text.
inline const std::vector<std::pair<std::string, std::string>>& raw_values() {
  static const std::vector<std::pair<std::string, std::string>> raw = {
      {"NaN", "NaN"},
      {"1e999", "1e999"},
      {"-1e999", "-1e999"},
      {"a 23-digit integer", "99999999999999999999999"},
      {"-2^63 - 1", "-9223372036854775809"},
      {"70 nested arrays", std::string(70, '[') + std::string(70, ']')},
  };
  return raw;
}

inline std::string scene_text(const nlohmann::json& j) {
  std::string text = j.dump(1);
  const auto& raw = raw_values();
  for (size_t i = 0; i < raw.size(); ++i) {
    const std::string marker = "\"@@raw" + std::to_string(i) + "@@\"";
    for (size_t at; (at = text.find(marker)) != std::string::npos;)
      text.replace(at, marker.size(), raw[i].second);
  }
  return text;
}

// Replaces (or, for kind 0, deletes; for the last kind, adds an unknown key beside) the node at `at`.
inline std::string apply_kind(nlohmann::json& j, const nlohmann::json::json_pointer& at, int kind) {
  using nlohmann::json;
  const std::string where = at.to_string().empty() ? "/" : at.to_string();
  const auto& raw = raw_values();
  const std::vector<std::pair<std::string, json>> values = {{"1e308", 1e308},
                                                            {"-1", -1},
                                                            {"0", 0},
                                                            {"1e-320", 1e-320},
                                                            {"4294967296", 4294967296LL},
                                                            {"\"1.5\"", "1.5"},
                                                            {"{}", json::object()},
                                                            {"[]", json::array()},
                                                            {"null", nullptr},
                                                            {"true", true},
                                                            {"[1e300, 1e300, 1e300]", {1e300, 1e300, 1e300}},
                                                            {"-1e300", -1e300},
                                                            {"\"\"", ""}};
  const int n_values = static_cast<int>(values.size()), n_raw = static_cast<int>(raw.size());
  if (kind == 0) {
    if (at.empty()) return "";
    json& parent = j[at.parent_pointer()];
    if (parent.is_object())
      parent.erase(at.back());
    else
      parent.erase(std::stoul(at.back()));
    return "delete " + where;
  }
  if (kind <= n_values) {
    j[at] = values[kind - 1].second;
    return where + " = " + values[kind - 1].first;
  }
  if (kind <= n_values + n_raw) {
    j[at] = "@@raw" + std::to_string(kind - n_values - 1) + "@@";
    return where + " = " + raw[kind - n_values - 1].first;
  }
  json& obj = j[at].is_object() ? j[at] : j[at.empty() ? at : at.parent_pointer()];
  if (!obj.is_object()) return "";
  obj["no_such_key"] = 1;
  return "unknown key beside " + where;
}
inline int mutation_kinds() {
  return 1 + 13 + static_cast<int>(raw_values().size()) + 1;
}

// `count` mutations of `scene` (seeded: the same list every run), after the fixed participant-name ones.
inline std::vector<Mutation> mutate(const nlohmann::json& scene, uint64_t seed, int count) {
  std::vector<Mutation> out;
  const size_t n_participants = scene.contains("participants") ? scene["participants"].size() : 0;
  for (size_t i = 0; i < n_participants; ++i) {
    const nlohmann::json other = scene["participants"][(i + 1) % n_participants]["name"];
    for (const auto& [what, name] : std::vector<std::pair<std::string, nlohmann::json>>{
             {"7", 7}, {"\"7\"", "7"}, {"\"\"", ""}, {"the next one's", other}}) {
      nlohmann::json j = scene;
      j["participants"][i]["name"] = name;
      out.push_back({"participant " + std::to_string(i) + " named " + what, scene_text(j)});
    }
  }
  std::vector<nlohmann::json::json_pointer> paths;
  node_paths(scene, nlohmann::json::json_pointer(), paths);
  std::mt19937_64 rng(seed);
  while (static_cast<int>(out.size()) < count) {
    nlohmann::json j = scene;
    const auto& at = paths[rng() % paths.size()];
    const std::string what = apply_kind(j, at, static_cast<int>(rng() % mutation_kinds()));
    if (!what.empty()) out.push_back({what, scene_text(j)});
  }
  return out;
}

}  // namespace drench::test
