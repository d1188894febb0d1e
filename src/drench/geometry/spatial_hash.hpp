#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"

namespace drench {

// Spatial hash of axis-aligned boxes (Teschner et al. 2003, "Optimized Spatial Hashing for Collision
// Detection of Deformable Objects"): a uniform grid of cells hashed into a flat table built by counting
// sort, so a build is two linear passes and a query touches only the cells its box covers. Each box id
// is reported at most once per query.
class SpatialHash {
 public:
  // boxes: #B list of boxes (ids are their positions); cell_size > 0.
  void build(std::span<const Aabb> boxes, double cell_size);

  // Calls f(id) once for every stored box that overlaps `box`.
  template <class F>
  void query(const Aabb& box, F&& f) const;

  double cell_size() const { return cell_; }

 private:
  using Cell = Eigen::Matrix<int64_t, 3, 1>;
  Cell cell_of(const Vec3& x) const {
    return Cell(static_cast<int64_t>(std::floor(x[0] * inv_cell_)),
                static_cast<int64_t>(std::floor(x[1] * inv_cell_)),
                static_cast<int64_t>(std::floor(x[2] * inv_cell_)));
  }
  uint32_t bucket(int64_t x, int64_t y, int64_t z) const {
    const uint64_t h = static_cast<uint64_t>(x) * 73856093ull ^ static_cast<uint64_t>(y) * 19349663ull ^
                       static_cast<uint64_t>(z) * 83492791ull;
    return static_cast<uint32_t>((h ^ (h >> 29)) & mask_);
  }
  static constexpr int64_t kMaxCellsPerBox = 4096;  // larger boxes go to the oversized list

  double cell_ = 1, inv_cell_ = 1;
  uint32_t mask_ = 0;
  std::vector<uint32_t> start_;    // bucket b holds entries_[start_[b] .. start_[b+1])
  std::vector<uint32_t> entries_;  // box ids
  std::vector<Aabb> boxes_;
  std::vector<Cell> lo_cell_;        // first cell of each box
  std::vector<uint32_t> oversized_;  // ids of boxes spanning too many cells to insert
};

template <class F>
void SpatialHash::query(const Aabb& box, F&& f) const {
  if (box.empty()) return;
  for (uint32_t id : oversized_)
    if (boxes_[id].overlaps(box)) f(id);
  if (entries_.empty()) return;
  const Cell lo = cell_of(box.lo), hi = cell_of(box.hi);
  const int64_t span = (hi - lo + Cell::Ones()).prod();
  if (span > kMaxCellsPerBox) {  // a huge query box: scanning every box is cheaper
    for (uint32_t id = 0; id < boxes_.size(); ++id)
      if (boxes_[id].overlaps(box) && std::find(oversized_.begin(), oversized_.end(), id) == oversized_.end())
        f(id);
    return;
  }
  for (int64_t x = lo[0]; x <= hi[0]; ++x)
    for (int64_t y = lo[1]; y <= hi[1]; ++y)
      for (int64_t z = lo[2]; z <= hi[2]; ++z) {
        const uint32_t b = bucket(x, y, z);
        for (uint32_t e = start_[b]; e < start_[b + 1]; ++e) {
          const uint32_t id = entries_[e];
          if (!boxes_[id].overlaps(box)) continue;
          // Report the pair only in the first cell the two boxes share, so that it is reported once.
          const Cell& l = lo_cell_[id];
          if (std::max(l[0], lo[0]) == x && std::max(l[1], lo[1]) == y && std::max(l[2], lo[2]) == z) f(id);
        }
      }
}

}  // namespace drench
