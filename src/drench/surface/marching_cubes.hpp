#pragma once
// Marching cubes (Lorensen & Cline 1987) over a NodeGrid with a complete, consistent case table.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"
#include "drench/surface/block_field.hpp"
#include "drench/surface/grid.hpp"

namespace drench {

// A triangle mesh: #V positions, #F triangles of zero-based indices into them.
struct SurfaceMesh {
  std::vector<Vec3> vertices;
  std::vector<Tri> triangles;
};

// The triangles of one cube configuration as lists of cube-edge indices (0..11), three per triangle, at most
// twelve (in practice five) triangles. Corner c of a cube sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1);
// edge e joins kCubeEdges[e][0] and kCubeEdges[e][1]. Bit c of `mask` is set when corner c is inside.
//
// The table is generated, not typed in: on every cube face the crossing points are joined so that the face's
// inside corners are cut off (separated) on ambiguous faces, the same rule for both cubes that share a face,
// so neighbouring cubes agree and the surface is closed; the per-face segments are chained into loops and
// each loop is fanned into triangles. Triangles are oriented with their normal pointing to the outside.
struct CubeCase {
  std::array<std::array<int8_t, 3>, 12> triangles{};  // the first `count` are used
  int count = 0;
};
const std::array<CubeCase, 256>& cube_case_table();
extern const std::array<std::array<int, 2>, 12> kCubeEdges;

// Extracts the surface {phi = 0} of the grid values (#nodes, indexed as in NodeGrid; inside is phi < 0).
// Vertices sit on grid edges at the linear zero crossing; each grid edge gives at most one vertex shared by
// its cubes. Where the inside region stays away from the grid boundary the result is a closed, oriented
// 2-manifold. Parallel over z-slabs (OpenMP); the output does not depend on the thread count.
// cube_of_triangle, when non-null, receives the index (as NodeGrid::index of its lowest node) of the cube
// each triangle came from.
SurfaceMesh marching_cubes(const NodeGrid& grid, std::span<const float> phi,
                           std::vector<std::size_t>* cube_of_triangle = nullptr);

// The same over a block field: only the cubes whose lowest node lies in an occupied block, which are all the
// cubes with a node inside when every node next to an inside one lies in an occupied block (as
// `occupied_blocks` makes them). The same vertices and triangles as marching_cubes(field.grid,
// field.dense()) but numbered block by block; parallel over blocks, independent of the thread count.
SurfaceMesh marching_cubes(const BlockField& field, std::vector<std::size_t>* cube_of_triangle = nullptr);

}  // namespace drench
