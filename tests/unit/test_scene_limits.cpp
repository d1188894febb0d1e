// The resource estimate of scene/limits.hpp: it counts what the solvers will create (the SPH lattice of a
// block and of a jet's disc, a grid's vertices, windows x sub-steps x passes), and a limit is a bound the
// scene may reach but not pass.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "drench/scene/limits.hpp"

namespace drench::scene {
namespace {

nlohmann::json jet_and_block() {
  return nlohmann::json::parse(R"({
    "time": { "dt": 0.001, "end": 0.5 },
    "coupling": { "scheme": "implicit", "max_iterations": 20 },
    "participants": [
      { "name": "water", "solver": "sph", "spacing": 0.005,
        "emitters": [ { "center": [0, 0.15, 0], "direction": [0, -1, 0], "radius": 0.03, "speed": 1.5,
                        "start": 0.0, "end": 0.45 } ] },
      { "name": "drop", "solver": "sph", "spacing": 0.01,
        "blocks": [ { "min": [-0.04, 0.01, -0.04], "max": [0.04, 0.05, 0.04] } ] },
      { "name": "cloth", "solver": "cloth", "substeps": 4,
        "mesh": { "grid": { "center": [0, 0, 0], "size": [0.3, 0.3], "cells": [56, 56], "normal": "y" } } }
    ]
  })");
}

TEST(SceneLimits, the_estimate_counts_the_solvers_lattices_grids_and_passes) {
  const ResourceEstimate e = estimate_resources(parse_scene(jet_and_block(), "jet_and_block.json"));
  // Jet: 113 lattice points with a^2 + b^2 <= 6^2, one layer per spacing / speed over 0.45 s (135 layers);
  // block: 8 x 4 x 8.
  EXPECT_EQ(e.particles.amount, 113 * 135 + 256);
  EXPECT_EQ(e.particles.key, "participants[0].emitters[0]");
  EXPECT_EQ(e.mesh_vertices.amount, 57 * 57);
  EXPECT_EQ(e.steps.amount, 500 * 4 * 20);
  EXPECT_EQ(e.steps.key, "coupling.max_iterations");
  EXPECT_EQ(e.surface_cells.amount, 0) << "no surface block";
}

// An external participant brings its own solver: drench knows nothing of its particles or vertices. The
// same scene with a reference fluid and cloth replaced by external ones (the positive control is the test
// above) estimates the drop alone.
TEST(SceneLimits, external_participants_count_nothing) {
  nlohmann::json j = jet_and_block();
  j["participants"][0] = {{"name", "water"}, {"solver", "external"}, {"role", "fluid"}};
  j["participants"][2] = {{"name", "cloth"}, {"solver", "external"}, {"role", "cloth"}};
  const Scene s = parse_scene(j, "external.json");
  EXPECT_EQ(s.participants[0].role, "fluid");
  EXPECT_EQ(s.participants[1].role, "fluid") << "an sph participant's role";
  const ResourceEstimate e = estimate_resources(s);
  EXPECT_EQ(e.particles.amount, 256);
  EXPECT_EQ(e.mesh_vertices.amount, 0);
  EXPECT_EQ(e.steps.amount, 500 * 20) << "no cloth substeps";
}

TEST(SceneLimits, a_limit_admits_what_reaches_it_and_refuses_one_more) {
  nlohmann::json j = jet_and_block();
  j["runtime"]["max_cloth_vertices"] = 57 * 57;
  EXPECT_NO_THROW(parse_scene(j, "limit.json"));
  j["runtime"]["max_cloth_vertices"] = 57 * 57 - 1;
  try {
    parse_scene(j, "limit.json");
    FAIL() << "3249 vertices passed a limit of 3248";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("limit.json: 'participants[2].mesh.grid.cells' asks for about 3.25e+03"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("raise 'runtime.max_cloth_vertices'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace drench::scene
