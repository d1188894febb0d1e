#include "drench/surface/scalar_field.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <limits>
#include <numeric>

namespace drench {
namespace {

// Particles sorted into a dense grid of cells of edge R over the node grid, so that every particle within R
// of a point lies in the 3x3x3 cells around the point's cell.
struct CellList {
  Vec3 origin;
  double cell = 1, inv_cell = 1;
  int cx = 0, cy = 0, cz = 0;
  std::vector<uint32_t> start;  // cell c holds sorted[start[c] .. start[c+1])
  std::vector<Vec3> sorted;
  std::vector<uint32_t> order;  // sorted[k] = particles[order[k]]

  std::array<int, 3> cell_of(const Vec3& x) const {
    std::array<int, 3> c;
    const int dims[3] = {cx, cy, cz};
    for (int a = 0; a < 3; ++a)
      c[std::size_t(a)] = std::clamp(int(std::floor((x[a] - origin[a]) * inv_cell)), 0, dims[a] - 1);
    return c;
  }
  std::size_t index(int i, int j, int k) const {
    return std::size_t(i) + std::size_t(cx) * (std::size_t(j) + std::size_t(cy) * std::size_t(k));
  }

  // Calls f(k) for every sorted particle k in the cells within one cell of x.
  template <class F>
  void around(const Vec3& x, F&& f) const {
    const auto c = cell_of(x);
    for (int k = std::max(0, c[2] - 1); k <= std::min(cz - 1, c[2] + 1); ++k)
      for (int j = std::max(0, c[1] - 1); j <= std::min(cy - 1, c[1] + 1); ++j) {
        const std::size_t row = index(0, j, k);
        const int i0 = std::max(0, c[0] - 1), i1 = std::min(cx - 1, c[0] + 1);
        // The cells of one row are contiguous in `sorted`.
        for (uint32_t p = start[row + std::size_t(i0)]; p < start[row + std::size_t(i1) + 1]; ++p) f(p);
      }
  }
};

CellList make_cells(std::span<const Vec3> particles, const NodeGrid& grid, double support) {
  CellList cl;
  cl.origin = grid.origin;
  cl.cell = support;
  cl.inv_cell = 1.0 / support;
  const Vec3 extent = grid.cell * Vec3(grid.nx - 1, grid.ny - 1, grid.nz - 1);
  cl.cx = std::max(1, int(std::ceil(extent[0] * cl.inv_cell)) + 1);
  cl.cy = std::max(1, int(std::ceil(extent[1] * cl.inv_cell)) + 1);
  cl.cz = std::max(1, int(std::ceil(extent[2] * cl.inv_cell)) + 1);
  const std::size_t cells = std::size_t(cl.cx) * std::size_t(cl.cy) * std::size_t(cl.cz);
  std::vector<uint32_t> cell_of(particles.size());
  cl.start.assign(cells + 1, 0);
  for (std::size_t p = 0; p < particles.size(); ++p) {
    const auto c = cl.cell_of(particles[p]);
    cell_of[p] = uint32_t(cl.index(c[0], c[1], c[2]));
    ++cl.start[cell_of[p] + 1];
  }
  std::partial_sum(cl.start.begin(), cl.start.end(), cl.start.begin());
  std::vector<uint32_t> fill(cl.start.begin(), cl.start.end() - 1);
  cl.order.resize(particles.size());
  cl.sorted.resize(particles.size());
  for (std::size_t p = 0; p < particles.size(); ++p) {
    const uint32_t k = fill[cell_of[p]]++;
    cl.order[k] = uint32_t(p);
    cl.sorted[k] = particles[p];
  }
  return cl;
}

// Zhu & Bridson's poly6 kernel of support R, normalised so that ∫ W = 1.
struct Kernel {
  double R, R2, inv_R2, norm;
  explicit Kernel(double support)
      : R(support),
        R2(support * support),
        inv_R2(1.0 / R2),
        norm(315.0 / (64.0 * M_PI * support * support * support)) {}
  double operator()(double d2) const {
    const double s = 1.0 - d2 * inv_R2;
    return norm * s * s * s;
  }
};

// Onderik et al.: each particle's volume from its own number density (in cell-list order).
std::vector<double> particle_volumes(const CellList& cl, const Kernel& W) {
  std::vector<double> volume(cl.sorted.size());
#pragma omp parallel for schedule(static)
  for (std::size_t p = 0; p < cl.sorted.size(); ++p) {
    double n = 0;
    const Vec3 x = cl.sorted[p];
    cl.around(x, [&](uint32_t q) {
      const double d2 = (cl.sorted[q] - x).squaredNorm();
      if (d2 < W.R2) n += W(d2);
    });
    volume[p] = 1.0 / n;  // n >= W(0) > 0: the particle itself
  }
  return volume;
}

// What the particles within R of a node add up to: w = Σ V_i W, s = Σ V_i W x_i. Both paths add a node's
// particles in cell-list order, so their sums agree bit for bit.
struct NodeSums {
  double w = 0;
  Vec3 s = Vec3::Zero();
  bool any = false;
  void add(double vw, const Vec3& x) {
    any = true;
    w += vw;
    s += vw * x;
  }
};

// Everything the per-node steps read.
struct FieldContext {
  const CellList& cl;
  const std::vector<double>& volume;
  Kernel W;
  const FieldParams& fp;
  const ClothVisibility* cloth;
  double delta;
};

// The paper's contact steps (§4, Figure 2) at node x, which has cloth candidates. `within_delta`: whether
// the node lies within δ of the cloth; `each(f)` calls f(q) for the particles q within R of the node, in
// cell-list order; `hidden(q)`: whether the cloth hides particle q from the node. False when the node
// takes no part: within δ of the cloth (b), or nothing left once the particles it does not see are taken
// back out of `sums` (a), in the order they were added.
template <class Each, class Hidden>
bool contact_steps(const FieldContext& c, const Vec3& x, bool within_delta, NodeSums& sums, Each&& each,
                   Hidden&& hidden, FieldStats& st) {
  ++st.near_cloth_nodes;
  if (within_delta) {
    ++st.delta_reset_nodes;
    return false;
  }
  // Counted here rather than in `st`, which the calls in `hidden` could alias.
  std::size_t tested = 0, occluded = 0;
  each([&](uint32_t q) {
    ++tested;
    if (!hidden(q)) return;
    ++occluded;
    // The squared distance as the splat and the gather compute it: only a hidden particle needs it.
    const double vw = c.volume[q] * c.W((c.cl.sorted[q] - x).squaredNorm());
    sums.w -= vw;
    sums.s -= vw * c.cl.sorted[q];
  });
  st.tested_contributions += tested;
  st.occluded_contributions += occluded;
  // w is about 1 in the bulk: what is left after taking every neighbour out is rounding.
  return sums.w > 1e-9;
}

// The contact steps at node x of the dense path: its particles gathered from the cell list, each tested
// against every candidate (the cloth triangles whose boxes meet x's box grown by R).
bool dense_contact_steps(const FieldContext& c, const Vec3& x, NodeSums& sums,
                         std::span<const uint32_t> candidates, FieldStats& st) {
  auto each = [&](auto&& f) {
    c.cl.around(x, [&](uint32_t q) {
      const double d2 = (c.cl.sorted[q] - x).squaredNorm();
      if (d2 < c.W.R2) f(q);
    });
  };
  auto hidden = [&](uint32_t q) { return c.cloth->occluded(x, c.cl.sorted[q], candidates); };
  return contact_steps(c, x, c.cloth->distance(x, candidates) <= c.delta, sums, each, hidden, st);
}

// phi at node x from its final sums; false when nothing is left (the node stays outside).
bool node_phi(const FieldContext& c, const Vec3& x, const NodeSums& sums, float& phi, FieldStats& st) {
  if (sums.w <= 0) return false;
  ++st.computed_nodes;
  const double value =
      (x - sums.s / sums.w).norm() - c.fp.particle_radius * radius_decay(sums.w, c.fp.w_min, c.fp.w_max);
  phi = float(std::min(value, c.W.R));
  return true;
}

void add_stats(FieldStats& total, const FieldStats& local) {
  total.computed_nodes += local.computed_nodes;
  total.near_cloth_nodes += local.near_cloth_nodes;
  total.delta_reset_nodes += local.delta_reset_nodes;
  total.tested_contributions += local.tested_contributions;
  total.occluded_contributions += local.occluded_contributions;
}

// The dense path's filter: the cells of the cell list whose box, grown by R, meets a cloth triangle's box;
// only nodes in them can have a cloth triangle within their reach R, so only they query the cloth's hash.
std::vector<char> cloth_cells(const CellList& cl, const ClothVisibility& cloth, double R) {
  std::vector<char> near(std::size_t(cl.cx) * std::size_t(cl.cy) * std::size_t(cl.cz), 0);
  std::vector<uint32_t> hits;
#pragma omp parallel for schedule(dynamic, 1) private(hits)
  for (int k = 0; k < cl.cz; ++k)
    for (int j = 0; j < cl.cy; ++j)
      for (int i = 0; i < cl.cx; ++i) {
        Aabb box;
        box.add(cl.origin + cl.cell * Vec3(i, j, k));
        box.add(cl.origin + cl.cell * Vec3(i + 1, j + 1, k + 1));
        box.inflate(R * (1 + 1e-9));
        cloth.near(box, hits);
        near[cl.index(i, j, k)] = !hits.empty();
      }
  return near;
}

// The particles within R of each node of a block, each node's in the order they were added (increasing
// cell-list index), one list per node. A list per node rather than one chain through all of them: the
// contact loop reads a node's list in sequence instead of chasing links through megabytes of entries, and
// the lists keep their room from block to block (a chain's one array grew, and was copied, to several MB
// per thread). The squared distances are not kept: the contact loop computes them again, bit for bit the
// same expression, for the few particles the cloth hides.
class Contributions {
 public:
  void clear() {
    for (std::size_t n = 0; n < BlockField::kNodes; ++n) lists_[n].clear();
  }
  void add(int n, uint32_t q) { lists_[std::size_t(n)].push_back(q); }
  std::span<const uint32_t> of(int n) const { return lists_[std::size_t(n)]; }

 private:
  std::array<std::vector<uint32_t>, BlockField::kNodes> lists_;
};

// Per-thread scratch of the sparse path.
struct BlockScratch {
  std::vector<NodeSums> sums = std::vector<NodeSums>(BlockField::kNodes);
  std::vector<uint32_t> block_candidates, slice_candidates;
  std::vector<ClothVisibility::RowView> rows =
      std::vector<ClothVisibility::RowView>(BlockField::kBlock * BlockField::kBlock);
  uint64_t cloth_rows = 0;      // bit j + kBlock k: row (j, k) of the block has cloth candidates
  Contributions contributions;  // of the nodes in `cloth_rows`
  ClothVisibility::NodeView view;
  // Per particle (cell-list order) the triangle that last hid it from a node of this thread: where the walk
  // for the next node starts.
  std::vector<uint32_t> hint;
};

// The plain sums of one block's nodes: every particle near the block is splatted onto the block's nodes
// within R, particles in cell-list order, so each node adds its particles in the dense path's order. With
// kRecord, every contribution to a node of a row in `rows` (bit j + kBlock k for row (j, k)) is also
// added to `record`.
template <bool kRecord>
void splat_block(const FieldContext& c, const BlockField& f, std::size_t s, std::vector<NodeSums>& sums,
                 uint64_t rows, Contributions& record) {
  const NodeGrid& g = f.grid;
  const CellList& cl = c.cl;
  const auto lo = f.lo(s), hi = f.hi(s);
  std::fill(sums.begin(), sums.end(), NodeSums{});
  const auto c0 = cl.cell_of(g.position(lo[0], lo[1], lo[2]) - Vec3::Constant(c.W.R));
  const auto c1 = cl.cell_of(g.position(hi[0] - 1, hi[1] - 1, hi[2] - 1) + Vec3::Constant(c.W.R));
  const double reach = c.W.R / g.cell + 1e-6;  // in cells, with room for rounding
  for (int ck = c0[2]; ck <= c1[2]; ++ck)
    for (int cj = c0[1]; cj <= c1[1]; ++cj) {
      const std::size_t row = cl.index(0, cj, ck);
      for (uint32_t q = cl.start[row + std::size_t(c0[0])]; q < cl.start[row + std::size_t(c1[0]) + 1]; ++q) {
        const Vec3& xq = cl.sorted[q];
        int n0[3], n1[3];
        for (int a = 0; a < 3; ++a) {
          const double u = (xq[a] - g.origin[a]) / g.cell;
          n0[a] = std::max(lo[a], int(std::ceil(u - reach)));
          n1[a] = std::min(hi[a] - 1, int(std::floor(u + reach)));
        }
        for (int k = n0[2]; k <= n1[2]; ++k)
          for (int j = n0[1]; j <= n1[1]; ++j) {
            const Vec3 first = g.position(n0[0], j, k);
            // Rounding is monotone: dy² + dz² >= R² leaves every d² of the row >= R².
            const double dy = xq[1] - first[1], dz = xq[2] - first[2];
            if (dy * dy + dz * dz >= c.W.R2) continue;
            const bool keep = kRecord && (rows >> (j - lo[1] + BlockField::kBlock * (k - lo[2])) & 1);
            for (int i = n0[0]; i <= n1[0]; ++i) {
              const double d2 = (xq - g.position(i, j, k)).squaredNorm();
              if (d2 >= c.W.R2) continue;
              const int n = BlockField::local(i - lo[0], j - lo[1], k - lo[2]);
              sums[std::size_t(n)].add(c.volume[q] * c.W(d2), xq);
              if (keep) record.add(n, q);
            }
          }
      }
    }
}

// The contact steps at node n of a block, whose view (without a slab yet) is b.view: the particles are
// those the splat recorded, the walks start from b.hint.
bool block_contact_steps(const FieldContext& c, int n, NodeSums& sums, BlockScratch& b, FieldStats& st) {
  ClothVisibility::NodeView& v = b.view;
  auto each = [&](auto&& f) {
    for (uint32_t q : b.contributions.of(n)) f(q);
  };
  auto hidden = [&](uint32_t q) { return c.cloth->occluded(v, c.cl.sorted[q], b.hint[q]); };
  // The slab only where it serves: not for a node within δ.
  const bool near = c.cloth->within(v, c.delta);
  if (!near) c.cloth->slab(v);
  return contact_steps(c, v.node, near, sums, each, hidden, st);
}

// The block's cloth candidates (b.block_candidates): the triangles whose boxes meet the block's nodes' box
// grown by R; empty without cloth.
void block_candidates(const FieldContext& c, const BlockField& f, std::size_t s, BlockScratch& b) {
  b.block_candidates.clear();
  if (!c.cloth) return;
  const NodeGrid& g = f.grid;
  const auto lo = f.lo(s), hi = f.hi(s);
  Aabb box;
  box.add(g.position(lo[0], lo[1], lo[2]));
  box.add(g.position(hi[0] - 1, hi[1] - 1, hi[2] - 1));
  box.inflate(c.W.R * (1 + 1e-9));
  c.cloth->near(box, b.block_candidates);
}

// The cloth near each row of the block's nodes (b.rows, b.cloth_rows), from the block's candidates through
// those near each plane of rows.
void block_rows(const FieldContext& c, const BlockField& f, std::size_t s, BlockScratch& b) {
  const NodeGrid& g = f.grid;
  const auto lo = f.lo(s), hi = f.hi(s);
  b.cloth_rows = 0;
  for (int k = lo[2]; k < hi[2]; ++k) {
    Aabb plane;
    plane.add(g.position(lo[0], lo[1], k));
    plane.add(g.position(hi[0] - 1, hi[1] - 1, k));
    plane.inflate(c.W.R * (1 + 1e-9));
    c.cloth->near(plane, b.block_candidates, b.slice_candidates);
    for (int j = lo[1]; j < hi[1]; ++j) {
      const int r = j - lo[1] + BlockField::kBlock * (k - lo[2]);
      const Vec3 x0 = g.position(lo[0], j, k), x1 = g.position(hi[0] - 1, j, k);
      c.cloth->row_view(x0[0], x1[0], x0[1], x0[2], c.W.R, b.slice_candidates, b.rows[std::size_t(r)]);
      if (!b.rows[std::size_t(r)].empty()) b.cloth_rows |= uint64_t(1) << r;
    }
  }
}

// One block of the sparse field: the plain sums, then the contact steps where a cloth triangle is within
// reach of a node, then phi.
void fill_block(const FieldContext& c, BlockField& f, std::size_t s, BlockScratch& b, FieldStats& st) {
  const NodeGrid& g = f.grid;
  const auto lo = f.lo(s), hi = f.hi(s);
  block_candidates(c, f, s, b);
  b.cloth_rows = 0;
  if (!b.block_candidates.empty()) block_rows(c, f, s, b);
  if (b.cloth_rows) {
    b.contributions.clear();
    splat_block<true>(c, f, s, b.sums, b.cloth_rows, b.contributions);
  } else {
    splat_block<false>(c, f, s, b.sums, 0, b.contributions);
  }
  // No kept candidate is farther than a particle within R, or than δ.
  const double keep = std::max(c.W.R, c.delta);
  float* phi = f.phi.data() + s * BlockField::kNodes;
  for (int k = lo[2]; k < hi[2]; ++k)
    for (int j = lo[1]; j < hi[1]; ++j) {
      const int r = j - lo[1] + BlockField::kBlock * (k - lo[2]);
      const bool near = b.cloth_rows >> r & 1;
      for (int i = lo[0]; i < hi[0]; ++i) {
        const int n = BlockField::local(i - lo[0], j - lo[1], k - lo[2]);
        NodeSums& sums = b.sums[std::size_t(n)];
        if (!sums.any) continue;
        const Vec3 x = g.position(i, j, k);
        // The cloth near the row, then near the node: the same set as the hash gives the node.
        if (near && c.cloth->view(x[0], b.rows[std::size_t(r)], keep, b.view) &&
            !block_contact_steps(c, n, sums, b, st))
          continue;
        node_phi(c, x, sums, phi[n], st);
      }
    }
}

}  // namespace

std::vector<float> scalar_field(std::span<const Vec3> particles, const FieldParams& fp, const NodeGrid& grid,
                                const ClothVisibility* cloth, double delta, FieldStats* stats) {
  const CellList cl = make_cells(particles, grid, fp.support);
  const Kernel W(fp.support);
  const std::vector<double> volume = particle_volumes(cl, W);
  const bool contact = cloth != nullptr && !cloth->empty();
  const FieldContext c{cl, volume, W, fp, contact ? cloth : nullptr, delta};
  const std::vector<char> cloth_cell = contact ? cloth_cells(cl, *cloth, W.R) : std::vector<char>{};
  std::vector<float> phi(grid.size(), float(W.R));
  FieldStats total;
#pragma omp parallel
  {
    FieldStats local;
    std::vector<uint32_t> candidates;
#pragma omp for schedule(dynamic, 1) nowait
    for (int k = 0; k < grid.nz; ++k)
      for (int j = 0; j < grid.ny; ++j)
        for (int i = 0; i < grid.nx; ++i) {
          const Vec3 x = grid.position(i, j, k);
          NodeSums sums;
          cl.around(x, [&](uint32_t q) {
            const double d2 = (cl.sorted[q] - x).squaredNorm();
            if (d2 < W.R2) sums.add(volume[q] * W(d2), cl.sorted[q]);
          });
          if (!sums.any) continue;
          if (contact) {
            const auto cc = cl.cell_of(x);
            if (cloth_cell[cl.index(cc[0], cc[1], cc[2])]) {
              Aabb reach;
              reach.add(x);
              reach.inflate(W.R);
              cloth->near(reach, candidates);
              if (!candidates.empty() && !dense_contact_steps(c, x, sums, candidates, local)) continue;
            }
          }
          node_phi(c, x, sums, phi[grid.index(i, j, k)], local);
        }
#pragma omp critical
    add_stats(total, local);
  }
  if (stats) *stats = total;
  return phi;
}

BlockField scalar_field_sparse(std::span<const Vec3> particles, const FieldParams& fp, const NodeGrid& grid,
                               const ClothVisibility* cloth, double delta, FieldStats* stats) {
  BlockField f = occupied_blocks(grid, particles, fp.support, float(fp.support));
  const CellList cl = make_cells(particles, grid, fp.support);
  const Kernel W(fp.support);
  const std::vector<double> volume = particle_volumes(cl, W);
  const FieldContext c{cl, volume, W, fp, cloth != nullptr && !cloth->empty() ? cloth : nullptr, delta};
  const std::ptrdiff_t blocks = std::ptrdiff_t(f.blocks.size());
  FieldStats total;
#pragma omp parallel
  {
    FieldStats local;
    BlockScratch scratch;
    if (c.cloth) scratch.hint.assign(cl.sorted.size(), ClothVisibility::NodeView::kNone);
#pragma omp for schedule(dynamic, 1) nowait
    for (std::ptrdiff_t s = 0; s < blocks; ++s) fill_block(c, f, std::size_t(s), scratch, local);
#pragma omp critical
    add_stats(total, local);
  }
  if (stats) *stats = total;
  return f;
}

}  // namespace drench
