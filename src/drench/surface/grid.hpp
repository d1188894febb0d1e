#pragma once
// The regular grid of marching-cubes nodes shared by the scalar field, the contact steps and marching cubes.
#include <array>
#include <cstddef>
#include <cstdint>

#include "drench/geometry/vec.hpp"

namespace drench {

// Nodes origin + cell * (i, j, k) for 0 <= i < nx, 0 <= j < ny, 0 <= k < nz; node (i, j, k) has index
// i + nx * (j + ny * k). Cube (i, j, k) spans nodes (i..i+1, j..j+1, k..k+1).
struct NodeGrid {
  Vec3 origin = Vec3::Zero();
  double cell = 1.0;
  int nx = 0, ny = 0, nz = 0;

  std::size_t size() const { return std::size_t(nx) * std::size_t(ny) * std::size_t(nz); }
  std::size_t index(int i, int j, int k) const {
    return std::size_t(i) + std::size_t(nx) * (std::size_t(j) + std::size_t(ny) * std::size_t(k));
  }
  std::array<int, 3> coords(std::size_t index) const {
    const std::size_t rest = index / std::size_t(nx);
    return {int(index % std::size_t(nx)), int(rest % std::size_t(ny)), int(rest / std::size_t(ny))};
  }
  Vec3 position(int i, int j, int k) const { return origin + cell * Vec3(i, j, k); }
};

}  // namespace drench
