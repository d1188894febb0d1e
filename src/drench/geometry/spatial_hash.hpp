#pragma once
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"

#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace drench {

// Spatial hash of axis-aligned boxes (Teschner et al. 2003, "Optimized Spatial Hashing for Collision
// Detection of Deformable Objects"): a uniform grid of cells hashed into a flat table built by counting
// sort, so a build is two linear passes and a query touches only the cells its box covers. Each box id
// is reported at most once per query.
//
// A bucket holds copies of its boxes, not only their ids: its entries' boxes in floats, four at a time lane
// by lane, so that a query tests four entries with a few vector instructions and looks further (their first
// cells, the exact box) only for those whose float box meets its own (a superset of the exact answer, rarely
// larger). When the boxes lie together the buckets are the cells of a dense grid over them, without
// collisions.
class SpatialHash {
 public:
  // boxes: #B list of boxes (ids are their positions); cell_size > 0.
  void build(std::span<const Aabb> boxes, double cell_size);

  // Calls f(id) once for every stored box that overlaps `box`, bucket after bucket in the order of the
  // cells the box covers, ids ascending within a bucket.
  template <class F>
  void query(const Aabb& box, F&& f) const;

  double cell_size() const { return cell_; }

 private:
  using Cell = Eigen::Matrix<int64_t, 3, 1>;
  struct FloatBox {
    float lo[3], hi[3];
  };
  // Four entries' float boxes, lane k of each row the entry k's; an unused lane holds NaN, which meets
  // nothing. A bucket's entries fill whole blocks.
  struct alignas(16) Block {
    float lo[3][4], hi[3][4];
  };
  struct Entry {
    int32_t first[3];  // its first cell, relative to ref_
    uint32_t id;
  };
  static constexpr uint32_t kLanes = 4;
  static FloatBox to_floats(const Aabb& box);
  // Bit k set when lane k's box meets q, without a branch: most entries fail on some axis.
  static uint32_t overlap_mask(const Block& block, const FloatBox& q);
  // floor(x / cell) without a call into libm (what std::floor costs on baseline x86-64).
  static int64_t floor_to_int(double u) {
    const auto t = static_cast<int64_t>(u);
    return t - (u < static_cast<double>(t) ? 1 : 0);
  }
  Cell cell_of(const Vec3& x) const {
    return Cell(floor_to_int(x[0] * inv_cell_), floor_to_int(x[1] * inv_cell_),
                floor_to_int(x[2] * inv_cell_));
  }
  uint32_t bucket(int64_t x, int64_t y, int64_t z) const {
    if (dense_)
      return static_cast<uint32_t>(((z - base_[2]) * dims_[1] + (y - base_[1])) * dims_[0] + (x - base_[0]));
    const uint64_t h = static_cast<uint64_t>(x) * 73856093ull ^ static_cast<uint64_t>(y) * 19349663ull ^
                       static_cast<uint64_t>(z) * 83492791ull;
    return static_cast<uint32_t>((h ^ (h >> 29)) & mask_);
  }
  // Larger boxes, and boxes whose cells lie too far from the others for 32 bits, go to the oversized list.
  static constexpr int64_t kMaxCellsPerBox = 4096;
  static constexpr size_t kDenseCellsPerEntry = 4;
  size_t place_boxes();
  Cell median_first_cell() const;

  double cell_ = 1, inv_cell_ = 1;
  uint32_t mask_ = 0;
  Cell ref_ = Cell::Zero();                        // the entries' first cells are stored relative to this one
  Cell base_ = Cell::Zero();                       // the least first cell of the boxes in the buckets
  Cell top_ = Cell::Zero(), dims_ = Cell::Ones();  // the greatest last cell; the cells from base_ to top_
  bool dense_ = false;                             // buckets are the cells base_ .. top_ (else hashed cells)
  std::vector<uint32_t> start_;  // bucket b holds entries_[start_[b] .. start_[b+1]), a multiple of kLanes
  std::vector<Block> blocks_;    // entry s's float box: lane s % kLanes of blocks_[s / kLanes]
  std::vector<Entry> entries_;
  std::vector<Aabb> boxes_;
  std::vector<uint32_t> oversized_;      // ids of boxes spanning too many cells to insert
  std::vector<uint8_t> inserted_;        // per id: 1 if in the buckets
  std::vector<Cell> first_, last_cell_;  // scratch of build, kept for reuse
  std::vector<uint32_t> last_, fill_;
};

inline uint32_t SpatialHash::overlap_mask(const Block& block, const FloatBox& q) {
#ifdef __SSE2__
  __m128 in = _mm_castsi128_ps(_mm_set1_epi32(-1));
  for (int k = 0; k < 3; ++k) {
    const __m128 lo = _mm_load_ps(block.lo[k]), hi = _mm_load_ps(block.hi[k]);
    in = _mm_and_ps(
        in, _mm_and_ps(_mm_cmple_ps(lo, _mm_set1_ps(q.hi[k])), _mm_cmple_ps(_mm_set1_ps(q.lo[k]), hi)));
  }
  return static_cast<uint32_t>(_mm_movemask_ps(in));
#else
  uint32_t mask = 0;
  for (uint32_t j = 0; j < kLanes; ++j)
    mask |= static_cast<uint32_t>((block.lo[0][j] <= q.hi[0]) & (q.lo[0] <= block.hi[0][j]) &
                                  (block.lo[1][j] <= q.hi[1]) & (q.lo[1] <= block.hi[1][j]) &
                                  (block.lo[2][j] <= q.hi[2]) & (q.lo[2] <= block.hi[2][j]))
            << j;
  return mask;
#endif
}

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
      if (inserted_[id] && boxes_[id].overlaps(box)) f(id);
    return;
  }
  const FloatBox q = to_floats(box);
  const Cell rel = lo - ref_;  // the query's first cell, in the entries' frame
  const bool one_cell = lo == hi;
  // A dense grid holds nothing outside base_ .. top_: only the cells inside are visited. The first shared
  // cell below is unchanged by the clamp (no entry's first cell lies below base_).
  const Cell from = dense_ ? lo.cwiseMax(base_) : lo, to = dense_ ? hi.cwiseMin(top_) : hi;
  for (int64_t z = from[2]; z <= to[2]; ++z)
    for (int64_t y = from[1]; y <= to[1]; ++y)
      for (int64_t x = from[0]; x <= to[0]; ++x) {
        const uint32_t b = bucket(x, y, z);
        for (uint32_t s = start_[b]; s != start_[b + 1]; s += kLanes)
          for (uint32_t m = overlap_mask(blocks_[s / kLanes], q); m != 0; m &= m - 1) {
            const Entry& e = entries_[s + std::countr_zero(m)];
            // Report the pair only in the first cell the two boxes share, so that it is reported once. A
            // query within one cell needs no such test: a box is in a bucket once, and a box that overlaps
            // the query covers the query's cell, which is then the first one they share.
            if (!one_cell && (std::max<int64_t>(e.first[0], rel[0]) != x - ref_[0] ||
                              std::max<int64_t>(e.first[1], rel[1]) != y - ref_[1] ||
                              std::max<int64_t>(e.first[2], rel[2]) != z - ref_[2]))
              continue;
            if (boxes_[e.id].overlaps(box)) f(e.id);
          }
      }
}

}  // namespace drench
