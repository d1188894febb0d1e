#pragma once
// The keys of an "sph" participant (the reference SPH solver, adapters/sph), read by sph_kind.cpp.
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "drench/geometry/vec.hpp"

namespace drench::scene {

struct BlockSpec {
  Vec3 min, max, velocity = Vec3::Zero();
};

struct JetSpec {
  Vec3 center, direction;
  double radius = 0.01, speed = 2.0, start = 0.0, end = std::numeric_limits<double>::infinity();
};

struct SphSpec {
  double spacing = 0.005, density = 1000, viscosity = 0;
  std::vector<BlockSpec> blocks;
  std::vector<JetSpec> emitters;
  double kill_below = -std::numeric_limits<double>::infinity();
  std::string pressure_solver = "dfsph";  // "dfsph" | "pcisph" (drench::sph::PressureSolver)
  std::optional<Aabb> container;          // walls of boundary particles, when the scene needs them
};

}  // namespace drench::scene
