#include "drench/surface/block_field.hpp"

#include <algorithm>
#include <cmath>

namespace drench {

std::array<int, 3> BlockField::hi(std::size_t s) const {
  const std::array<int, 3> l = lo(s);
  return {std::min(l[0] + kBlock, grid.nx), std::min(l[1] + kBlock, grid.ny),
          std::min(l[2] + kBlock, grid.nz)};
}

std::vector<float> BlockField::dense() const {
  std::vector<float> out(grid.size(), outside);
  for (std::size_t s = 0; s < blocks.size(); ++s) {
    const auto l = lo(s), h = hi(s);
    for (int k = l[2]; k < h[2]; ++k)
      for (int j = l[1]; j < h[1]; ++j)
        for (int i = l[0]; i < h[0]; ++i)
          out[grid.index(i, j, k)] = phi[s * kNodes + std::size_t(local(i - l[0], j - l[1], k - l[2]))];
  }
  return out;
}

BlockField occupied_blocks(const NodeGrid& grid, std::span<const Vec3> particles, double reach,
                           float outside) {
  BlockField f;
  f.grid = grid;
  f.outside = outside;
  constexpr int B = BlockField::kBlock;
  f.bx = (grid.nx + B - 1) / B;
  f.by = (grid.ny + B - 1) / B;
  f.bz = (grid.nz + B - 1) / B;
  f.slot.assign(std::size_t(f.bx) * std::size_t(f.by) * std::size_t(f.bz), -1);
  const int dims[3] = {grid.nx, grid.ny, grid.nz}, blocks[3] = {f.bx, f.by, f.bz};
  for (const Vec3& x : particles) {
    // The nodes within reach, and one more on each side: every grid edge and cube with an end within reach
    // then lies in occupied blocks.
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      const double u = (x[a] - grid.origin[a]) / grid.cell, w = reach / grid.cell;
      lo[a] = std::clamp(int(std::floor(u - w)) - 1, 0, dims[a] - 1) / B;
      hi[a] = std::clamp(int(std::ceil(u + w)) + 1, 0, dims[a] - 1) / B;
    }
    for (int c = lo[2]; c <= hi[2]; ++c)
      for (int b = lo[1]; b <= hi[1]; ++b)
        for (int a = lo[0]; a <= hi[0]; ++a)
          f.slot[std::size_t(a) +
                 std::size_t(blocks[0]) * (std::size_t(b) + std::size_t(blocks[1]) * std::size_t(c))] = 0;
  }
  int32_t n = 0;
  for (std::size_t b = 0; b < f.slot.size(); ++b) {
    if (f.slot[b] < 0) continue;
    f.slot[b] = n++;
    const int a = int(b % std::size_t(f.bx)), rest = int(b / std::size_t(f.bx));
    f.blocks.push_back({a, rest % f.by, rest / f.by});
  }
  f.phi.assign(f.blocks.size() * BlockField::kNodes, outside);
  return f;
}

}  // namespace drench
