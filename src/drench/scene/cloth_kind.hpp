#pragma once
// The keys of a "cloth" participant (the reference cloth solver, adapters/cloth), read by cloth_kind.cpp.
#include <string>
#include <vector>

#include "drench/scene/mesh_kind.hpp"

namespace drench::scene {

struct ClothSpec {
  MeshSpec mesh;
  std::string pinned = "none";  // "corners" | "none" | "list" (then pinned_vertices)
  std::vector<int> pinned_vertices;
  double areal_density = 0.1, stretch = 1e3, bend = 1e-4, damping = 0.0;
  int substeps = 1;            // backward-Euler steps per window
  double cg_tolerance = 1e-6;  // relative residual at which CG stops
};

}  // namespace drench::scene
