#pragma once
// The `mesh` key of the participants that are triangle meshes (cloth_kind.hpp, and the kinematic "mesh"
// participant below), read by mesh_kind.cpp.
#include <filesystem>
#include <optional>

#include "drench/geometry/vec.hpp"

namespace drench::scene {

struct GridSpec {
  Vec3 center = Vec3::Zero();
  double size[2] = {1, 1};
  int cells[2] = {10, 10};
  int normal = 1;  // axis the grid faces: 0 = x, 1 = y, 2 = z
};

struct MeshSpec {
  std::optional<GridSpec> grid;
  std::filesystem::path obj;  // absolute (resolved against the scene's folder)
};

// A "mesh" participant (adapters/mesh): kinematic, it moves with `motion` and is never pushed back.
struct KinematicSpec {
  MeshSpec mesh;
  Vec3 motion_velocity = Vec3::Zero();  // motion.velocity (m/s)
};

}  // namespace drench::scene
