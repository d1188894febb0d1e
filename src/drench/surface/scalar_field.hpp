#pragma once
// The fluid's scalar field on the marching-cubes grid: Zhu & Bridson 2005 ("Animating sand as a fluid")
// with the Onderik et al. 2011 modifications against uneven particle distributions, and the paper's two
// contact steps (§4): visibility and the δ reset.
#include <cstdint>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"
#include "drench/surface/block_field.hpp"
#include "drench/surface/grid.hpp"
#include "drench/surface/visibility.hpp"

namespace drench {

struct FieldParams {
  double particle_radius = 0.0;  // r (m)
  double support = 0.0;          // compact support R of the kernel (m)
  // Onderik et al.'s radius decay g(w): the full radius r where the normalised density w >= w_max, none
  // where w <= w_min, smooth in between.
  double w_min = 0.0;
  double w_max = 1.0;
};

struct FieldStats {
  std::size_t computed_nodes = 0;          // nodes with at least one particle within R
  std::size_t near_cloth_nodes = 0;        // nodes that paid for the visibility test
  std::size_t delta_reset_nodes = 0;       // nodes closer than δ to the cloth, reset to outside
  std::size_t tested_contributions = 0;    // node-particle segments tested against the cloth
  std::size_t occluded_contributions = 0;  // ... of which the cloth hid
};

// phi at every node of `grid` (NodeGrid indexing): with the poly6 kernel W of support R and particle
// volumes V_i = 1 / Σ_j W(x_i - x_j) (Onderik et al.: each particle's own density, so sparse and dense
// regions both sum to about 1),
//   w(x) = Σ V_i W(x - x_i),  x̄(x) = Σ V_i W(x - x_i) x_i / w(x),  phi(x) = |x - x̄| - r g(w)
// over the particles i that contribute; phi < 0 is inside. A node with no contributing particle, or
// one reset by the δ step, gets +R (outside, and far enough that every zero crossing next to it stays
// within r / (r + R) of a cell from its inside neighbour).
//
// With `cloth` (may be null), a node whose R-box meets a cloth triangle's box counts only the particles it
// sees (the segment node -> particle meets no cloth triangle), and a node closer than `delta` to a cloth
// triangle is reset. Parallel over z-slabs (OpenMP); the result does not depend on the thread count.
std::vector<float> scalar_field(std::span<const Vec3> particles, const FieldParams& params,
                                const NodeGrid& grid, const ClothVisibility* cloth, double delta,
                                FieldStats* stats = nullptr);

// The same field over the occupied blocks only (`occupied_blocks` with reach R): at every node of an
// occupied block bitwise the value `scalar_field` gives it, +R everywhere else (where `scalar_field` gives +R
// too). Each block gathers the particles of the cell list near it and splats them onto its nodes; the
// visibility test runs only in blocks whose reach meets a cloth triangle's box, and there a particle is
// tested only against the triangles no farther from the node than the particle. Parallel over blocks
// (OpenMP); the result does not depend on the thread count.
BlockField scalar_field_sparse(std::span<const Vec3> particles, const FieldParams& params,
                               const NodeGrid& grid, const ClothVisibility* cloth, double delta,
                               FieldStats* stats = nullptr);

// Onderik et al.'s radius decay (see FieldParams).
inline double radius_decay(double w, double w_min, double w_max) {
  if (w >= w_max) return 1.0;
  if (w <= w_min) return 0.0;
  const double s = (w - w_max) / (w_max - w_min);
  return (1 - s * s) * (1 - s * s);
}

}  // namespace drench
