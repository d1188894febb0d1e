#pragma once
// A broad phase over boxes that move a little from one query round to the next (the triangles of a
// cloth from window to window): a spatial hash (Teschner et al. 2003) of "fat" boxes, each box inflated by
// a margin when it is stored. update() re-inserts only the boxes that left their fat box, so a cloth that
// moves less than the margin per window costs one pass over its boxes, not a rebuild; the table is sized
// once and never cleared. Queries filter by the current boxes and report ids in ascending order, so what a
// query returns depends only on the current boxes, never on the history of updates.
#include <cstdint>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"

namespace drench {

class BoxIndex {
 public:
  // boxes: #B current boxes (ids are their positions). Keeps the table when B is unchanged and the mean
  // box extent still suits the cell size; otherwise rebuilds. Returns the number of boxes (re)inserted.
  size_t update(std::span<const Aabb> boxes);

  // Box `id` changed to `box` (e.g. grew inside a window); re-inserts it when it left its fat box.
  void update_one(uint32_t id, const Aabb& box);

  // Appends to `out` the ids whose current box overlaps `box`, ascending, each once.
  void query(const Aabb& box, std::vector<uint32_t>& out) const;

  size_t size() const { return box_.size(); }
  const Aabb& box(uint32_t id) const { return box_[id]; }
  double cell_size() const { return cell_; }

 private:
  struct CellRange {
    int64_t lo[3], hi[3];
    double count() const { return double(hi[0] - lo[0] + 1) * double(hi[1] - lo[1] + 1) * double(hi[2] - lo[2] + 1); }
  };
  CellRange cells_of(const Aabb& box) const;
  uint32_t bucket(int64_t x, int64_t y, int64_t z) const;
  template <class F>
  void for_each_bucket(const CellRange& r, F&& f) const;
  void rebuild(std::span<const Aabb> boxes, double mean_extent);
  void insert(uint32_t id);
  void erase(uint32_t id);
  static bool contains(const Aabb& outer, const Aabb& inner) {
    return (outer.lo.array() <= inner.lo.array()).all() && (inner.hi.array() <= outer.hi.array()).all();
  }

  static constexpr int64_t kMaxCellsPerBox = 512;  // larger boxes go to the oversized list
  double cell_ = 0, inv_cell_ = 0, margin_ = 0;
  uint32_t mask_ = 0;
  std::vector<Aabb> box_, fat_;                   // per id: current box, and the fat box it is stored with
  std::vector<uint8_t> oversized_;                // per id: stored in oversized_ids_ instead of the table
  std::vector<uint32_t> oversized_ids_;           // ascending
  std::vector<std::vector<uint32_t>> buckets_;    // ids per bucket (unordered)
};

}  // namespace drench
