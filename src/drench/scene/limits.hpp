#pragma once
// What a scene asks of the machine and of double arithmetic, checked by parse_scene after every key was
// read, so that `drench run`, drench-coupler and every adapter refuse the same scenes before anything starts:
// a resource estimate against the runtime.max_* limits (a user raises them by key), magnitudes the state can
// hold, and meshes the solvers can use (no degenerate cloth triangle, pinned vertices in range).
#include <string>

#include "drench/scene/scene.hpp"

namespace drench::scene {

// Every mass, speed and coordinate a run starts with or reaches under gravity stays within
// [1 / kMaxMagnitude, kMaxMagnitude] (SI units): products and squares of them (energies, impulses, hashes)
// are then finite by a wide margin.
inline constexpr double kMaxMagnitude = 1e50;

// Rough bytes per item over every process (solver state, neighbour lists, the coupler's copy, the
// transport's segment), for runtime.max_memory_mb.
inline constexpr double kBytesPerParticle = 1024, kBytesPerMeshVertex = 2048, kBytesPerSurfaceCell = 16;

// One resource and the key that asks for most of it.
struct Demand {
  double amount = 0;
  std::string key;  // e.g. "participants[0].blocks[1]"
  std::string why;  // how it was counted, for the message
};

// What the scene needs at its largest, in doubles (nothing here overflows).
struct ResourceEstimate {
  Demand particles;      // blocks / spacing^3, emitters' rate x duration, container walls
  Demand mesh_vertices;  // cloth and mesh participants (grid cells or the obj's vertices)
  Demand steps;          // windows x the most sub-steps of one window (cloth substeps, implicit passes)
  Demand surface_cells;  // the surface grid over the scene's extent, when the scene has `surface`
  Demand memory_mb;      // the three counts above at kBytesPer*
};

ResourceEstimate estimate_resources(const Scene& s);

// Throws SceneError naming the key and the file for the first thing the scene asks too much of.
void check_scene_limits(const Scene& s);

}  // namespace drench::scene
