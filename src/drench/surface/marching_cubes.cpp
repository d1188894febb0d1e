#include "drench/surface/marching_cubes.hpp"

#include <algorithm>
#include <cassert>
#include <numeric>

namespace drench {

const std::array<std::array<int, 2>, 12> kCubeEdges = {{{0, 1},
                                                        {2, 3},
                                                        {4, 5},
                                                        {6, 7},  // along x
                                                        {0, 2},
                                                        {1, 3},
                                                        {4, 6},
                                                        {5, 7},  // along y
                                                        {0, 4},
                                                        {1, 5},
                                                        {2, 6},
                                                        {3, 7}}};  // along z

namespace {

// The six faces, corners counter-clockwise seen from outside the cube.
constexpr int kFaces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                              {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};

int edge_of(int a, int b) {
  if (a > b) std::swap(a, b);
  for (int e = 0; e < 12; ++e)
    if (kCubeEdges[e][0] == a && kCubeEdges[e][1] == b) return e;
  assert(false && "corners do not share a cube edge");
  return -1;
}

// True when cube edges a and b lie on a common face.
bool share_face(int a, int b) {
  for (const auto& q : kFaces) {
    bool has_a = false, has_b = false;
    for (int k = 0; k < 4; ++k) {
      const int e = edge_of(q[k], q[(k + 1) % 4]);
      has_a = has_a || e == a;
      has_b = has_b || e == b;
    }
    if (has_a && has_b) return true;
  }
  return false;
}

// Triangulates the polygon loop[first..last] (its edge (first, last) given) with no diagonal between two
// crossings of one face; appends the triangles in the loop's orientation. False when there is none.
bool triangulate(const std::vector<int>& loop, std::size_t first, std::size_t last,
                 std::vector<std::array<int, 3>>& out) {
  if (last - first < 2) return true;
  for (std::size_t k = first + 1; k < last; ++k) {
    if (k > first + 1 && share_face(loop[first], loop[k])) continue;
    if (k + 1 < last && share_face(loop[k], loop[last])) continue;
    const std::size_t mark = out.size();
    out.push_back({loop[first], loop[k], loop[last]});
    if (triangulate(loop, first, k, out) && triangulate(loop, k, last, out)) return true;
    out.resize(mark);
  }
  return false;
}

CubeCase make_case(int mask) {
  auto inside = [mask](int c) { return (mask >> c) & 1; };
  // next[e]: the crossing that follows crossing e on the loop. Walking a face counter-clockwise from
  // outside, a crossing is an entry (outside -> inside) or an exit; joining each entry to the next exit cuts
  // off the face's inside corners and orients the segment so that the surface faces outwards.
  std::array<int, 12> next;
  next.fill(-1);
  for (const auto& q : kFaces) {
    int edge[4], kind[4];  // kind: +1 entry, -1 exit, 0 none; for edge q[k] -> q[k+1]
    for (int k = 0; k < 4; ++k) {
      const int a = q[k], b = q[(k + 1) % 4];
      edge[k] = edge_of(a, b);
      kind[k] = inside(a) == inside(b) ? 0 : (inside(b) ? +1 : -1);
    }
    for (int k = 0; k < 4; ++k) {
      if (kind[k] != +1) continue;
      for (int s = 1; s < 4; ++s)
        if (kind[(k + s) % 4] == -1) {
          next[edge[k]] = edge[(k + s) % 4];
          break;
        }
    }
  }
  CubeCase out;
  std::array<bool, 12> seen{};
  for (int start = 0; start < 12; ++start) {
    if (next[start] < 0 || seen[start]) continue;
    std::vector<int> loop;
    for (int e = start; !seen[e]; e = next[e]) {
      assert(next[e] >= 0);
      seen[e] = true;
      loop.push_back(e);
    }
    // A diagonal joining two crossings of one (ambiguous) face would lie in that face and coincide with the
    // neighbouring cube's diagonal, an edge of four triangles: triangulate with diagonals through the cube.
    std::vector<std::array<int, 3>> tris;
    const bool ok = triangulate(loop, 0, loop.size() - 1, tris);
    assert(ok && "every loop has a triangulation with diagonals through the cube");
    (void)ok;
    assert(out.count + int(tris.size()) <= 12);
    for (const auto& t : tris)
      out.triangles[std::size_t(out.count++)] = {int8_t(t[0]), int8_t(t[1]), int8_t(t[2])};
  }
  return out;
}

}  // namespace

const std::array<CubeCase, 256>& cube_case_table() {
  static const std::array<CubeCase, 256> table = [] {
    std::array<CubeCase, 256> t;
    for (int m = 0; m < 256; ++m) t[m] = make_case(m);
    return t;
  }();
  return table;
}

namespace {

// The zero crossing on the grid edge from node (i, j, k) along `axis`, whose end values fa, fb lie on
// different sides; strictly inside the edge because phi < 0 on one end and >= 0 on the other.
Vec3 crossing(const NodeGrid& g, int i, int j, int k, int axis, double fa, double fb) {
  double t = fa / (fa - fb);
  t = std::clamp(t, 1e-6, 1.0 - 1e-6);  // never on a node: keeps every triangle non-degenerate
  Vec3 p = g.position(i, j, k);
  p[axis] += t * g.cell;
  return p;
}

// Lower node (as an offset with the given node strides) and axis of each of the 12 cube edges.
struct CubeEdgeOffsets {
  std::array<std::size_t, 12> base;
  std::array<int, 12> axis;
};
CubeEdgeOffsets cube_edge_offsets(const std::size_t stride[3]) {
  CubeEdgeOffsets o;
  for (int e = 0; e < 12; ++e) {
    const int a = kCubeEdges[e][0], b = kCubeEdges[e][1];
    o.axis[e] = (a ^ b) == 1 ? 0 : ((a ^ b) == 2 ? 1 : 2);
    o.base[e] = (a & 1) * stride[0] + ((a >> 1) & 1) * stride[1] + ((a >> 2) & 1) * stride[2];
  }
  return o;
}

// Inside mask of the cube whose lowest node is `base` (bit c for corner c).
template <class Inside>
int cube_mask(std::size_t base, const std::size_t stride[3], Inside&& inside) {
  int mask = 0;
  for (int c = 0; c < 8; ++c)
    mask |= int(inside(base + (c & 1) * stride[0] + ((c >> 1) & 1) * stride[1] + ((c >> 2) & 1) * stride[2]))
            << c;
  return mask;
}

// Appends the triangles of case `cc`; vertex(axis, node) gives the vertex id of a grid edge.
template <class Vertex>
void emit_cube(const CubeCase& cc, std::size_t base, const CubeEdgeOffsets& o, Vertex&& vertex,
               std::vector<Tri>& out) {
  for (int t = 0; t < cc.count; ++t) {
    Tri tri;
    for (int v = 0; v < 3; ++v) {
      const int e = cc.triangles[std::size_t(t)][std::size_t(v)];
      tri[std::size_t(v)] = vertex(o.axis[e], base + o.base[e]);
      assert(tri[std::size_t(v)] >= 0);
    }
    out.push_back(tri);
  }
}

// Concatenates the per-slab or per-block triangles (and their cubes) in order.
void append_parts(const std::vector<std::vector<Tri>>& tris,
                  const std::vector<std::vector<std::size_t>>& cubes, SurfaceMesh& mesh,
                  std::vector<std::size_t>* cube_of_triangle) {
  std::size_t total = 0;
  for (const auto& t : tris) total += t.size();
  mesh.triangles.clear();
  mesh.triangles.reserve(total);
  for (const auto& t : tris) mesh.triangles.insert(mesh.triangles.end(), t.begin(), t.end());
  if (!cube_of_triangle) return;
  cube_of_triangle->clear();
  cube_of_triangle->reserve(total);
  for (const auto& c : cubes) cube_of_triangle->insert(cube_of_triangle->end(), c.begin(), c.end());
}

}  // namespace

SurfaceMesh marching_cubes(const NodeGrid& g, std::span<const float> phi,
                           std::vector<std::size_t>* cube_of_triangle) {
  assert(phi.size() == g.size());
  const auto& table = cube_case_table();
  const int nz = g.nz;
  const std::size_t n = g.size();
  auto inside = [&](std::size_t i) { return phi[i] < 0.0f; };
  const std::size_t stride[3] = {1, std::size_t(g.nx), std::size_t(g.nx) * std::size_t(g.ny)};
  const int dims[3] = {g.nx, g.ny, g.nz};

  // Pass 1: one vertex per grid edge whose ends lie on different sides; ids numbered slab by slab.
  std::vector<int32_t> edge_vertex(3 * n, -1);  // [axis * n + lower node]
  std::vector<std::size_t> slab_count(std::size_t(nz) + 1, 0);
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < nz; ++k) {
    std::size_t count = 0;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t a = g.index(i, j, k);
        const int ijk[3] = {i, j, k};
        for (int axis = 0; axis < 3; ++axis)
          if (ijk[axis] + 1 < dims[axis] && inside(a) != inside(a + stride[axis])) ++count;
      }
    slab_count[std::size_t(k) + 1] = count;
  }
  std::partial_sum(slab_count.begin(), slab_count.end(), slab_count.begin());
  SurfaceMesh mesh;
  mesh.vertices.resize(slab_count.back());
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < nz; ++k) {
    std::size_t id = slab_count[std::size_t(k)];
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t a = g.index(i, j, k);
        const int ijk[3] = {i, j, k};
        for (int axis = 0; axis < 3; ++axis) {
          if (ijk[axis] + 1 >= dims[axis]) continue;
          const std::size_t b = a + stride[axis];
          if (inside(a) == inside(b)) continue;
          mesh.vertices[id] = crossing(g, i, j, k, axis, phi[a], phi[b]);
          edge_vertex[std::size_t(axis) * n + a] = int32_t(id);
          ++id;
        }
      }
  }

  // Pass 2: triangles cube by cube, slab by slab, concatenated in slab order.
  const int cube_slabs = std::max(0, nz - 1);
  std::vector<std::vector<Tri>> slab_tris(static_cast<std::size_t>(cube_slabs));
  std::vector<std::vector<std::size_t>> slab_cubes(static_cast<std::size_t>(cube_slabs));
  const CubeEdgeOffsets offsets = cube_edge_offsets(stride);
  auto vertex = [&](int axis, std::size_t node) { return edge_vertex[std::size_t(axis) * n + node]; };
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < cube_slabs; ++k) {
    auto& tris = slab_tris[std::size_t(k)];
    for (int j = 0; j + 1 < g.ny; ++j)
      for (int i = 0; i + 1 < g.nx; ++i) {
        const std::size_t base = g.index(i, j, k);
        emit_cube(table[std::size_t(cube_mask(base, stride, inside))], base, offsets, vertex, tris);
        if (cube_of_triangle) slab_cubes[std::size_t(k)].resize(tris.size(), base);
      }
  }
  append_parts(slab_tris, slab_cubes, mesh, cube_of_triangle);
  return mesh;
}

namespace {

// A block's nodes and those of its upper neighbours, (kBlock + 1)^3 of them: every cube whose lowest node
// lies in the block, and every grid edge leaving one of its nodes, has its ends here.
struct Window {
  static constexpr int kEdge = BlockField::kBlock + 1;
  static constexpr std::size_t kNodes = std::size_t(kEdge) * kEdge * kEdge;
  static constexpr std::size_t kStride[3] = {1, std::size_t(kEdge), std::size_t(kEdge) * kEdge};
  std::array<float, kNodes> phi;
  std::array<int32_t, 3 * kNodes> edge;  // [axis * kNodes + node]: vertex id, -1 for none (or unknown yet)
  std::array<int, 3> lo, hi;             // the block's nodes in the grid, [lo, hi) per axis

  static std::size_t at(int i, int j, int k) { return std::size_t(i) + kStride[1] * j + kStride[2] * k; }
};

// Calls f(window node, neighbour slot or -1, node in that block) for every node of the window of block s.
template <class F>
void for_window(const BlockField& field, std::size_t s, F&& f) {
  constexpr int B = BlockField::kBlock;
  const auto& b = field.blocks[s];
  int32_t neighbour[8];
  for (int d = 0; d < 8; ++d)
    neighbour[d] = field.slot_of(b[0] + (d & 1), b[1] + ((d >> 1) & 1), b[2] + (d >> 2));
  for (int k = 0; k < Window::kEdge; ++k)
    for (int j = 0; j < Window::kEdge; ++j)
      for (int i = 0; i < Window::kEdge; ++i) {
        const int d = int(i == B) | int(j == B) << 1 | int(k == B) << 2;
        f(Window::at(i, j, k), neighbour[d], BlockField::local(i % B, j % B, k % B));
      }
}

void load_phi(const BlockField& field, std::size_t s, Window& w) {
  w.lo = field.lo(s);
  w.hi = field.hi(s);
  for_window(field, s, [&](std::size_t n, int32_t slot, int local) {
    w.phi[n] =
        slot < 0 ? field.outside : field.phi[std::size_t(slot) * BlockField::kNodes + std::size_t(local)];
  });
}

// Calls f(axis, window node, global i, j, k) for every grid edge that leaves a node of the block and
// crosses the surface.
template <class F>
void for_block_crossings(const NodeGrid& g, const Window& w, F&& f) {
  const int dims[3] = {g.nx, g.ny, g.nz};
  for (int k = w.lo[2]; k < w.hi[2]; ++k)
    for (int j = w.lo[1]; j < w.hi[1]; ++j)
      for (int i = w.lo[0]; i < w.hi[0]; ++i) {
        const std::size_t a = Window::at(i - w.lo[0], j - w.lo[1], k - w.lo[2]);
        const int ijk[3] = {i, j, k};
        for (int axis = 0; axis < 3; ++axis)
          if (ijk[axis] + 1 < dims[axis] && (w.phi[a] < 0.0f) != (w.phi[a + Window::kStride[axis]] < 0.0f))
            f(axis, a, i, j, k);
      }
}

}  // namespace

SurfaceMesh marching_cubes(const BlockField& field, std::vector<std::size_t>* cube_of_triangle) {
  const NodeGrid& g = field.grid;
  const auto& table = cube_case_table();
  const std::ptrdiff_t blocks = std::ptrdiff_t(field.blocks.size());
  constexpr std::size_t N = BlockField::kNodes;

  // Pass 1: one vertex per crossing grid edge, owned by the block of its lower node; ids block by block.
  std::vector<std::size_t> first(field.blocks.size() + 1, 0);
#pragma omp parallel
  {
    Window w;
#pragma omp for schedule(dynamic, 1)
    for (std::ptrdiff_t s = 0; s < blocks; ++s) {
      load_phi(field, std::size_t(s), w);
      std::size_t count = 0;
      for_block_crossings(g, w, [&](int, std::size_t, int, int, int) { ++count; });
      first[std::size_t(s) + 1] = count;
    }
  }
  std::partial_sum(first.begin(), first.end(), first.begin());
  SurfaceMesh mesh;
  mesh.vertices.resize(first.back());
  std::vector<int32_t> edge_vertex(3 * N * field.blocks.size(), -1);  // [(slot * 3 + axis) * N + local]
#pragma omp parallel
  {
    Window w;
#pragma omp for schedule(dynamic, 1)
    for (std::ptrdiff_t s = 0; s < blocks; ++s) {
      load_phi(field, std::size_t(s), w);
      std::size_t id = first[std::size_t(s)];
      for_block_crossings(g, w, [&](int axis, std::size_t a, int i, int j, int k) {
        mesh.vertices[id] = crossing(g, i, j, k, axis, w.phi[a], w.phi[a + Window::kStride[axis]]);
        const int local = BlockField::local(i - w.lo[0], j - w.lo[1], k - w.lo[2]);
        edge_vertex[(std::size_t(s) * 3 + std::size_t(axis)) * N + std::size_t(local)] = int32_t(id++);
      });
    }
  }

  // Pass 2: triangles cube by cube, block by block, concatenated in block order.
  std::vector<std::vector<Tri>> block_tris(field.blocks.size());
  std::vector<std::vector<std::size_t>> block_cubes(field.blocks.size());
  const CubeEdgeOffsets offsets = cube_edge_offsets(Window::kStride);
#pragma omp parallel
  {
    Window w;
#pragma omp for schedule(dynamic, 1)
    for (std::ptrdiff_t s = 0; s < blocks; ++s) {
      load_phi(field, std::size_t(s), w);
      for_window(field, std::size_t(s), [&](std::size_t n, int32_t slot, int local) {
        for (std::size_t axis = 0; axis < 3; ++axis)
          w.edge[axis * Window::kNodes + n] =
              slot < 0 ? -1 : edge_vertex[(std::size_t(slot) * 3 + axis) * N + std::size_t(local)];
      });
      auto vertex = [&](int axis, std::size_t node) {
        return w.edge[std::size_t(axis) * Window::kNodes + node];
      };
      auto inside = [&](std::size_t node) { return w.phi[node] < 0.0f; };
      auto& tris = block_tris[std::size_t(s)];
      for (int k = w.lo[2]; k < std::min(w.hi[2], g.nz - 1); ++k)
        for (int j = w.lo[1]; j < std::min(w.hi[1], g.ny - 1); ++j)
          for (int i = w.lo[0]; i < std::min(w.hi[0], g.nx - 1); ++i) {
            const std::size_t base = Window::at(i - w.lo[0], j - w.lo[1], k - w.lo[2]);
            emit_cube(table[std::size_t(cube_mask(base, Window::kStride, inside))], base, offsets, vertex,
                      tris);
            if (cube_of_triangle) block_cubes[std::size_t(s)].resize(tris.size(), g.index(i, j, k));
          }
    }
  }
  append_parts(block_tris, block_cubes, mesh, cube_of_triangle);
  return mesh;
}

}  // namespace drench
