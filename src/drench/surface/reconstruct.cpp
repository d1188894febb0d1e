#include "drench/surface/reconstruct.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <stdexcept>
#include <string>

#include "drench/surface/scalar_field.hpp"
#include "drench/surface/visibility.hpp"

namespace drench {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

void require(bool ok, const std::string& what, double value) {
  if (!ok) throw std::invalid_argument("reconstruct: " + what + " (got " + std::to_string(value) + ")");
}

NodeGrid make_grid(std::span<const Vec3> particles, double cell, double margin) {
  Aabb box;
  for (const Vec3& p : particles) {
    if (!p.allFinite()) throw std::invalid_argument("reconstruct: a particle position is not finite");
    box.add(p);
  }
  NodeGrid g;
  g.cell = cell;
  if (box.empty()) return g;
  box.inflate(margin);
  g.origin = box.lo;
  const Vec3 n = ((box.hi - box.lo) / cell).array().ceil() + 1;
  if (n.prod() > double(1u << 27))
    throw std::invalid_argument("reconstruct: the grid would have " + std::to_string(n.prod()) +
                                " nodes; use a larger cube size");
  g.nx = int(n[0]);
  g.ny = int(n[1]);
  g.nz = int(n[2]);
  return g;
}

// The field in the layout the parameters ask for, with what the guarantee step needs of it.
struct Field {
  bool sparse = true;
  std::vector<float> dense;  // NodeGrid indexing
  BlockField blocks;
  std::vector<char> block_near_cloth;  // per occupied block: a cloth box within R + a cell of its nodes

  SurfaceMesh extract(const NodeGrid& g, std::vector<std::size_t>* cube_of) const {
    return sparse ? marching_cubes(blocks, cube_of) : marching_cubes(g, dense, cube_of);
  }
  // The value of node (i, j, k), or null where the sparse field stores none (outside).
  float* node(const NodeGrid& g, int i, int j, int k) {
    if (!sparse) return &dense[g.index(i, j, k)];
    const std::ptrdiff_t o = blocks.offset(i, j, k);
    return o < 0 ? nullptr : &blocks.phi[std::size_t(o)];
  }
  // False for a cube whose triangles cannot touch the cloth: no cloth box near its block.
  bool may_touch(const NodeGrid& g, std::size_t cube) const {
    if (!sparse) return true;
    const auto n = g.coords(cube);
    constexpr int B = BlockField::kBlock;
    return block_near_cloth[std::size_t(blocks.slot_of(n[0] / B, n[1] / B, n[2] / B))] != 0;
  }
};

std::vector<char> blocks_near_cloth(const BlockField& f, const ClothVisibility& cloth, double reach) {
  std::vector<char> near(f.blocks.size(), 0);
  std::vector<uint32_t> hits;
  for (std::size_t s = 0; s < f.blocks.size(); ++s) {
    const auto lo = f.lo(s), hi = f.hi(s);
    Aabb box;
    box.add(f.grid.position(lo[0], lo[1], lo[2]));
    box.add(f.grid.position(hi[0], hi[1], hi[2]));
    box.inflate(reach);
    cloth.near(box, hits);
    near[s] = !hits.empty();
  }
  return near;
}

// Whether surface triangle `tri` meets a cloth triangle (candidates: scratch for the cloth's index).
bool touches_cloth(const SurfaceMesh& mesh, const Tri& tri, const ClothVisibility& cloth,
                   std::vector<uint32_t>& candidates) {
  const Vec3 &a = mesh.vertices[std::size_t(tri[0])], &b = mesh.vertices[std::size_t(tri[1])],
             &c = mesh.vertices[std::size_t(tri[2])];
  Aabb box;
  box.add(a);
  box.add(b);
  box.add(c);
  cloth.near(box, candidates);
  return !candidates.empty() && cloth.intersects(a, b, c, candidates);
}

// The guarantee step: indices of the cubes whose triangles touch the cloth.
std::vector<std::size_t> touching_cubes(const SurfaceMesh& mesh, const std::vector<std::size_t>& cube_of,
                                        const ClothVisibility& cloth, const Field& field, const NodeGrid& g) {
  std::vector<std::size_t> cubes;
  const std::ptrdiff_t n = std::ptrdiff_t(mesh.triangles.size());
#pragma omp parallel
  {
    std::vector<uint32_t> candidates;
    std::vector<std::size_t> local;
#pragma omp for schedule(static) nowait
    for (std::ptrdiff_t t = 0; t < n; ++t) {
      if (!field.may_touch(g, cube_of[std::size_t(t)])) continue;
      if (touches_cloth(mesh, mesh.triangles[std::size_t(t)], cloth, candidates))
        local.push_back(cube_of[std::size_t(t)]);
    }
#pragma omp critical
    cubes.insert(cubes.end(), local.begin(), local.end());
  }
  std::sort(cubes.begin(), cubes.end());
  cubes.erase(std::unique(cubes.begin(), cubes.end()), cubes.end());
  return cubes;
}

// The guarantee step: while a fluid triangle touches the cloth, reset its cube's inside nodes and extract
// again (with `repair`; else only count). Leaves the number of touching triangles in st.
void guarantee(Field& field, const NodeGrid& grid, const ClothVisibility& cloth, bool repair, float outside,
               std::vector<std::size_t>& cube_of, SurfaceMesh& mesh, ReconstructStats& st) {
  for (;;) {
    const std::vector<std::size_t> cubes = touching_cubes(mesh, cube_of, cloth, field, grid);
    st.touching_triangles = cubes.size();  // cubes, while repairing; triangles once settled
    if (cubes.empty() || !repair) break;
    // Resetting only ever turns inside nodes outside, so this ends: each pass resets at least one node.
    for (std::size_t base : cubes) {
      const auto n = grid.coords(base);
      for (int c = 0; c < 8; ++c) {
        float* node = field.node(grid, n[0] + (c & 1), n[1] + ((c >> 1) & 1), n[2] + ((c >> 2) & 1));
        if (node && *node < 0) {
          *node = outside;
          ++st.repair_reset_nodes;
        }
      }
    }
    ++st.repair_passes;
    mesh = field.extract(grid, &cube_of);
  }
  if (st.touching_triangles == 0) return;
  // Without the repair, report triangles rather than cubes.
  std::size_t touching = 0;
  std::vector<uint32_t> candidates;
  for (const Tri& tri : mesh.triangles) touching += touches_cloth(mesh, tri, cloth, candidates);
  st.touching_triangles = touching;
}

}  // namespace

Reconstruction reconstruct(std::span<const Vec3> particles, const ReconstructParams& p,
                           std::span<const Vec3> cloth_vertices, std::span<const Tri> cloth_triangles) {
  const auto t0 = Clock::now();
  const std::clock_t cpu0 = std::clock();
  require(p.particle_radius > 0 && std::isfinite(p.particle_radius), "particle radius must be > 0",
          p.particle_radius);
  require(p.smoothing_length > 0 && std::isfinite(p.smoothing_length), "smoothing length must be > 0",
          p.smoothing_length);
  require(p.cube_size > 0 && std::isfinite(p.cube_size), "cube size must be > 0", p.cube_size);
  require(p.surface_threshold >= 0 && p.surface_threshold < 1, "surface threshold must be in [0, 1)",
          p.surface_threshold);
  require(std::isfinite(p.contact_delta), "contact delta must be finite", p.contact_delta);

  Reconstruction out;
  ReconstructStats& st = out.stats;
  st.particles = particles.size();
  const double r = p.particle_radius, R = 2 * p.smoothing_length * r, cell = p.cube_size * r;
  // A hair over half a cell, so that rounding cannot spare both ends of an edge cut at its midpoint.
  const double delta = p.contact_delta < 0 ? 0.5 * cell * (1 + 1e-6) : p.contact_delta;
  const NodeGrid grid = make_grid(particles, cell, R + 2 * cell);
  st.grid_nodes = grid.size();
  if (grid.size() == 0) {
    st.seconds_total = since(t0);
    st.cpu_seconds = double(std::clock() - cpu0) / CLOCKS_PER_SEC;
    return out;
  }

  const bool contact = p.contact_aware && !cloth_triangles.empty();
  ClothVisibility cloth(cloth_vertices, contact ? cloth_triangles : std::span<const Tri>{}, R);

  FieldParams fp;
  fp.particle_radius = r;
  fp.support = R;
  fp.w_min = p.surface_threshold;
  fp.w_max = 1.0;
  FieldStats fs;
  auto t = Clock::now();
  Field field;
  field.sparse = p.sparse;
  const ClothVisibility* seen = contact ? &cloth : nullptr;
  if (p.sparse) {
    field.blocks = scalar_field_sparse(particles, fp, grid, seen, delta, &fs);
    st.blocks = field.blocks.blocks.size();
    st.stored_nodes = st.blocks * BlockField::kNodes;
  } else {
    field.dense = scalar_field(particles, fp, grid, seen, delta, &fs);
    st.stored_nodes = grid.size();
  }
  st.seconds_field = since(t);
  st.computed_nodes = fs.computed_nodes;
  st.near_cloth_nodes = fs.near_cloth_nodes;
  st.delta_reset_nodes = fs.delta_reset_nodes;
  st.tested_contributions = fs.tested_contributions;
  st.occluded_contributions = fs.occluded_contributions;

  t = Clock::now();
  std::vector<std::size_t> cube_of;
  out.mesh = field.extract(grid, contact ? &cube_of : nullptr);
  st.seconds_marching = since(t);

  if (contact) {
    t = Clock::now();
    if (p.sparse) field.block_near_cloth = blocks_near_cloth(field.blocks, cloth, 1e-6 * cell);
    guarantee(field, grid, cloth, p.guarantee, float(R), cube_of, out.mesh, st);
    st.seconds_repair = since(t);
  }
  st.seconds_total = since(t0);
  st.cpu_seconds = double(std::clock() - cpu0) / CLOCKS_PER_SEC;
  return out;
}

}  // namespace drench
