#pragma once
// The node grid stored sparsely: only the blocks of kBlock^3 nodes that some particle reaches hold values;
// every other node is `outside`. The scalar field and marching cubes work block by block over it.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"
#include "drench/surface/grid.hpp"

namespace drench {

struct BlockField {
  static constexpr int kBlock = 8;  // nodes per block edge
  static constexpr int kNodes = kBlock * kBlock * kBlock;

  NodeGrid grid;
  int bx = 0, by = 0,
      bz = 0;  // blocks per axis; block (a, b, c) holds nodes kBlock * (a, b, c) + [0, kBlock)^3
  std::vector<int32_t> slot;  // per block a + bx * (b + by * c): its position in `blocks`, or -1 when empty
  std::vector<std::array<int, 3>> blocks;  // the occupied blocks, in increasing a + bx * (b + by * c)
  std::vector<float> phi;                  // kNodes values per occupied block, node (i, j, k) of a block at
                                           // i + kBlock * (j + kBlock * k)
  float outside = 1.0f;                    // the value of every node outside the occupied blocks

  // Slot of block (a, b, c); -1 when it is empty or outside the block grid.
  int32_t slot_of(int a, int b, int c) const {
    if (a < 0 || b < 0 || c < 0 || a >= bx || b >= by || c >= bz) return -1;
    return slot[std::size_t(a) + std::size_t(bx) * (std::size_t(b) + std::size_t(by) * std::size_t(c))];
  }
  static int local(int i, int j, int k) { return i + kBlock * (j + kBlock * k); }
  // Position of node (i, j, k) in `phi`, or -1 when its block is empty.
  std::ptrdiff_t offset(int i, int j, int k) const {
    const int32_t s = slot_of(i / kBlock, j / kBlock, k / kBlock);
    if (s < 0) return -1;
    return std::ptrdiff_t(s) * kNodes + local(i % kBlock, j % kBlock, k % kBlock);
  }
  float value(int i, int j, int k) const {
    const std::ptrdiff_t o = offset(i, j, k);
    return o < 0 ? outside : phi[std::size_t(o)];
  }
  // Nodes of block `s` (a slot) that lie in the grid: [lo, hi) per axis, in global node coordinates.
  std::array<int, 3> lo(std::size_t s) const {
    return {blocks[s][0] * kBlock, blocks[s][1] * kBlock, blocks[s][2] * kBlock};
  }
  std::array<int, 3> hi(std::size_t s) const;

  // The dense values, NodeGrid indexing (for tests and comparisons).
  std::vector<float> dense() const;
};

// The empty block field over `grid` in which every block that has a node within `reach` of a particle, or
// one node next to such a node, is occupied (values `outside`).
BlockField occupied_blocks(const NodeGrid& grid, std::span<const Vec3> particles, double reach,
                           float outside);

}  // namespace drench
