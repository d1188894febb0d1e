#pragma once
// Contact-aware surface reconstruction of a particle fluid (paper §4): the one entry point that the CLI
// (`drench reconstruct`) and `drench run` call.
#include <cstddef>
#include <span>

#include "drench/geometry/vec.hpp"
#include "drench/surface/marching_cubes.hpp"

namespace drench {

// Lengths follow splashsurf: the particle radius in metres, the rest in multiples of it.
struct ReconstructParams {
  double particle_radius = 0.0;   // r (m), > 0
  double smoothing_length = 2.0;  // l (× r); the kernel's compact support is R = 2 l r
  double cube_size = 1.0;         // marching-cubes cell edge c (× r)
  // Normalised density (1 in the bulk of the fluid) at and below which a particle neighbourhood adds no
  // radius to the surface (Onderik et al.'s w_min); the full radius is added from w = 1 on. In [0, 1).
  double surface_threshold = 0.0;
  // Paper §4. Off: the plain reconstruction, to compare against.
  bool contact_aware = true;
  double contact_delta = -1.0;  // δ (m); < 0: half the cell edge, the least δ that leaves every grid edge
                                // crossing the cloth with an outside end
  // After marching cubes, test every fluid triangle near the cloth exactly against it and, where one
  // touches, reset that cube's inside nodes and extract again, until none touches. Needs contact_aware.
  bool guarantee = true;
  // The field and marching cubes over the occupied blocks only (BlockField); off: the dense grid, the
  // first implementation, kept to compare against (the same surface, slower).
  bool sparse = true;
};

struct ReconstructStats {
  std::size_t particles = 0;
  std::size_t grid_nodes = 0;              // nodes of the (dense) grid
  std::size_t blocks = 0;                  // occupied blocks (sparse)
  std::size_t stored_nodes = 0;            // nodes the field stores: the grid's, or the blocks'
  std::size_t computed_nodes = 0;          // nodes with a particle within R
  std::size_t near_cloth_nodes = 0;        // nodes that paid for the contact steps
  std::size_t delta_reset_nodes = 0;       // Figure 2 (b)
  std::size_t tested_contributions = 0;    // node-particle segments tested against the cloth
  std::size_t occluded_contributions = 0;  // Figure 2 (a): ... that the cloth hid
  int repair_passes = 0;                   // extractions after the first (guarantee step)
  std::size_t repair_reset_nodes = 0;      // nodes the guarantee step reset
  std::size_t touching_triangles =
      0;  // fluid triangles still touching the cloth at the end (0 with guarantee)
  double seconds_field = 0, seconds_marching = 0, seconds_repair = 0, seconds_total = 0;
  double cpu_seconds = 0;  // processor time of the whole process over the call, all threads (std::clock)
};

struct Reconstruction {
  SurfaceMesh mesh;
  ReconstructStats stats;
};

// particles: #P positions (m). cloth_vertices / cloth_triangles: the cloth (#V positions, #F triangles),
// optional; without them, or with contact_aware off, the plain reconstruction. The grid covers the particles'
// box grown by R plus two cells, so the surface is closed. Throws std::invalid_argument naming the parameter
// when one is out of range, or when the grid would exceed 2^31 nodes; std::out_of_range when a cloth index
// is outside the vertex list.
Reconstruction reconstruct(std::span<const Vec3> particles, const ReconstructParams& params,
                           std::span<const Vec3> cloth_vertices = {},
                           std::span<const Tri> cloth_triangles = {});

}  // namespace drench
