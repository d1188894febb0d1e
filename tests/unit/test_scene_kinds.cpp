// The solver kinds of scene/solver_kind.hpp: each reads its own keys into its own spec, refuses the keys of
// another kind, and a "solver" that names no kind is refused listing the kinds.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "drench/scene/solver_kind.hpp"

namespace drench::scene {
namespace {

nlohmann::json three_kinds() {
  return nlohmann::json::parse(R"({
    "time": { "dt": 0.001, "end": 0.01 },
    "participants": [
      { "name": "water", "solver": "sph", "spacing": 0.01,
        "blocks": [ { "min": [-0.05, 0.01, -0.05], "max": [0.05, 0.05, 0.05] } ] },
      { "name": "cloth", "solver": "cloth", "pinned": [0, 3], "substeps": 2,
        "mesh": { "grid": { "size": [0.3, 0.3], "cells": [4, 4] } } },
      { "name": "wall", "solver": "mesh", "motion": { "velocity": [0, 0, 0.5] },
        "mesh": { "grid": { "center": [0, -0.1, 0], "size": [0.5, 0.5], "cells": [1, 1] } } }
    ]
  })");
}

std::string refusal(const nlohmann::json& j) {
  try {
    parse_scene(j, "kinds.json");
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}

TEST(SceneKinds, the_registry_lists_sph_cloth_mesh_external_in_order) {
  std::vector<std::string> names;
  for (const SolverKind& k : solver_kinds()) {
    names.emplace_back(k.solver);
    EXPECT_EQ(&solver_kind(k.solver), &k);
  }
  EXPECT_EQ(names, (std::vector<std::string>{"sph", "cloth", "mesh", "external"}));
  nlohmann::json j = three_kinds();
  j["participants"][0]["solver"] = "lbm";
  EXPECT_TRUE(refusal(j).ends_with(
      "kinds.json: 'participants[0].solver' is 'lbm', expected sph | cloth | mesh | external"))
      << refusal(j);
}

TEST(SceneKinds, each_participant_holds_the_spec_of_its_kind_with_its_defaults) {
  const Scene s = parse_scene(three_kinds(), "kinds.json");
  const ParticipantSpec &water = s.participants[0], &cloth = s.participants[1], &wall = s.participants[2];
  ASSERT_TRUE(water.sph());
  EXPECT_FALSE(water.cloth() || water.kinematic());
  EXPECT_EQ(water.role, "fluid");
  EXPECT_EQ(water.sph()->spacing, 0.01);
  EXPECT_EQ(water.sph()->density, 1000) << "the default";
  EXPECT_EQ(water.sph()->pressure_solver, "dfsph");
  ASSERT_TRUE(cloth.cloth());
  EXPECT_EQ(cloth.role, "cloth");
  EXPECT_EQ(cloth.cloth()->pinned, "list");
  EXPECT_EQ(cloth.cloth()->pinned_vertices, (std::vector<int>{0, 3}));
  EXPECT_EQ(cloth.cloth()->substeps, 2);
  EXPECT_EQ(cloth.cloth()->areal_density, 0.1) << "the default";
  ASSERT_TRUE(cloth.cloth()->mesh.grid);
  EXPECT_EQ(cloth.cloth()->mesh.grid->cells[0], 4);
  ASSERT_TRUE(wall.kinematic());
  EXPECT_EQ(wall.role, "mesh");
  EXPECT_EQ(wall.kinematic()->motion_velocity, Vec3(0, 0, 0.5));
  const ResourceEstimate e = estimate_resources(s);
  EXPECT_EQ(e.particles.amount, 10 * 4 * 10);
  EXPECT_EQ(e.mesh_vertices.amount, 5 * 5 + 2 * 2);
  EXPECT_EQ(e.steps.amount, 10 * 2) << "the cloth's substeps";
  EXPECT_EQ(e.steps.key, "participants[1].substeps");
}

TEST(SceneKinds, a_key_of_another_kind_is_refused_naming_it) {
  nlohmann::json j = three_kinds();
  j["participants"][0]["pinned"] = "corners";
  EXPECT_TRUE(refusal(j).ends_with("kinds.json: 'participants[0].pinned' is not a known key here"))
      << refusal(j);
  j = three_kinds();
  j["participants"][1]["spacing"] = 0.01;
  EXPECT_TRUE(refusal(j).ends_with("kinds.json: 'participants[1].spacing' is not a known key here"))
      << refusal(j);
  j = three_kinds();
  j["participants"][2]["substeps"] = 2;
  EXPECT_TRUE(refusal(j).ends_with("kinds.json: 'participants[2].substeps' is not a known key here"))
      << refusal(j);
}

// The coupler's own names are refused: a participant called so would write the coupler's log file.
TEST(SceneKinds, a_participant_named_as_the_coupler_is_refused) {
  nlohmann::json j = three_kinds();
  EXPECT_EQ(refusal(j), "") << "positive control: the scene itself is read";
  for (const char* name : {"coupler", "drench-coupler"}) {
    j = three_kinds();
    j["participants"][1]["name"] = name;
    EXPECT_NE(refusal(j).find("'participants[1].name' '" + std::string(name) + "' is the coupler's own name"),
              std::string::npos)
        << refusal(j);
  }
  j = three_kinds();
  j["participants"][1]["name"] = "coupler2";
  EXPECT_EQ(refusal(j), "") << "a name that only begins like it is fine";
}

}  // namespace
}  // namespace drench::scene
