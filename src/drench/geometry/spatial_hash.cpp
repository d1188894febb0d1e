#include "drench/geometry/spatial_hash.hpp"

#include <algorithm>
#include <bit>
#include <cassert>
#include <limits>

namespace drench {

// Rounding to the nearest float is monotonic: boxes that overlap in doubles overlap in floats, so the float
// test passes every box the exact one would (and, rarely, one that only nearly touches).
SpatialHash::FloatBox SpatialHash::to_floats(const Aabb& box) {
  FloatBox f;
  for (int k = 0; k < 3; ++k)
    f.lo[k] = static_cast<float>(box.lo[k]), f.hi[k] = static_cast<float>(box.hi[k]);
  return f;
}

// Each box's first and last cells; boxes that span too many cells, or whose cells lie too far from the
// others for 32 bits, go to the oversized list. The entries' cells are kept relative to the least first
// cell, or, when some box lies too far from it for 32 bits, to the median first cell, so that one box far
// away on any side cannot push the others out (then a second pass decides again which boxes fit). Returns
// the number of (box, cell) entries to store.
size_t SpatialHash::place_boxes() {
  constexpr int64_t far = std::numeric_limits<int32_t>::max();
  first_.resize(boxes_.size()), last_cell_.resize(boxes_.size());
  ref_ = Cell::Constant(std::numeric_limits<int64_t>::max());
  Cell reach = Cell::Constant(std::numeric_limits<int64_t>::min());
  size_t total = 0;
  for (size_t i = 0; i < boxes_.size(); ++i) {
    if (boxes_[i].empty()) continue;
    first_[i] = cell_of(boxes_[i].lo), last_cell_[i] = cell_of(boxes_[i].hi);
    const int64_t cells = (last_cell_[i] - first_[i] + Cell::Ones()).prod();
    inserted_[i] = cells <= kMaxCellsPerBox;
    if (!inserted_[i]) {
      oversized_.push_back(static_cast<uint32_t>(i));
      continue;
    }
    ref_ = ref_.cwiseMin(first_[i]), reach = reach.cwiseMax(last_cell_[i]);
    total += static_cast<size_t>(cells);
  }
  base_ = ref_, top_ = reach;  // every inserted box lies within 32 bits of ref_
  if (((reach - ref_).array() > far).any()) {
    ref_ = median_first_cell();
    oversized_.clear();
    total = 0;
    base_ = Cell::Constant(std::numeric_limits<int64_t>::max());
    top_ = Cell::Constant(std::numeric_limits<int64_t>::min());
    for (size_t i = 0; i < boxes_.size(); ++i) {
      if (inserted_[i] &&
          (((first_[i] - ref_).array() < -far).any() || ((last_cell_[i] - ref_).array() > far).any()))
        inserted_[i] = 0;
      if (!inserted_[i]) {
        if (!boxes_[i].empty()) oversized_.push_back(static_cast<uint32_t>(i));
        continue;
      }
      base_ = base_.cwiseMin(first_[i]), top_ = top_.cwiseMax(last_cell_[i]);
      total += static_cast<size_t>((last_cell_[i] - first_[i] + Cell::Ones()).prod());
    }
  }
  if (total == 0) base_ = top_ = Cell::Zero();
  return total;
}

SpatialHash::Cell SpatialHash::median_first_cell() const {
  Cell median = Cell::Zero();
  std::vector<int64_t> v;
  for (int k = 0; k < 3; ++k) {
    v.clear();
    for (size_t i = 0; i < boxes_.size(); ++i)
      if (inserted_[i]) v.push_back(first_[i][k]);
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    median[k] = v[v.size() / 2];
  }
  return median;
}

void SpatialHash::build(std::span<const Aabb> boxes, double cell_size) {
  assert(cell_size > 0);
  cell_ = cell_size;
  inv_cell_ = 1.0 / cell_size;
  boxes_.assign(boxes.begin(), boxes.end());
  oversized_.clear();
  inserted_.assign(boxes_.size(), 0);
  const size_t total = place_boxes();

  // A dense grid over the cells the boxes cover when it has at most a few cells per entry (no collisions,
  // neighbouring cells side by side in memory), else a table of about two buckets per entry.
  dims_ = (top_ - base_ + Cell::Ones()).cwiseMax(1);
  dense_ = total > 0 && (dims_.array() < (int64_t{1} << 20)).all() &&
           dims_.prod() <= static_cast<int64_t>(std::max<size_t>(4096, kDenseCellsPerEntry * total));
  const uint32_t table = dense_ ? static_cast<uint32_t>(dims_.prod())
                                : std::bit_ceil(static_cast<uint32_t>(std::max<size_t>(64, 2 * total)));
  mask_ = table - 1;
  start_.assign(table + 1, 0);

  // Counting sort into buckets. A box covering two cells that hash to one bucket is stored there once:
  // `last_` remembers the most recent id written to each bucket (a dense grid has no such cells).
  if (!dense_) last_.assign(table, UINT32_MAX);
  auto for_each_bucket = [&](size_t i, auto&& g) {
    for (int64_t z = first_[i][2]; z <= last_cell_[i][2]; ++z)
      for (int64_t y = first_[i][1]; y <= last_cell_[i][1]; ++y)
        for (int64_t x = first_[i][0]; x <= last_cell_[i][0]; ++x) {
          const uint32_t b = bucket(x, y, z);
          if (!dense_) {
            if (last_[b] == i) continue;
            last_[b] = static_cast<uint32_t>(i);
          }
          g(b);
        }
  };
  for (size_t i = 0; i < boxes_.size(); ++i)
    if (inserted_[i]) for_each_bucket(i, [&](uint32_t b) { ++start_[b + 1]; });
  // Each bucket fills whole blocks: its count rounded up to kLanes, the unused lanes NaN.
  for (uint32_t b = 0; b < table; ++b)
    start_[b + 1] = start_[b] + (start_[b + 1] + kLanes - 1) / kLanes * kLanes;
  // Every lane is written below, by its entry or as padding: the blocks are not initialised first (that
  // wrote each block twice per build).
  blocks_.resize(start_[table] / kLanes);
  entries_.resize(start_[table]);
  fill_.assign(start_.begin(), start_.end() - 1);
  if (!dense_) std::fill(last_.begin(), last_.end(), UINT32_MAX);
  for (size_t i = 0; i < boxes_.size(); ++i) {
    if (!inserted_[i]) continue;
    const FloatBox f = to_floats(boxes_[i]);
    Entry e;
    for (int k = 0; k < 3; ++k) e.first[k] = static_cast<int32_t>(first_[i][k] - ref_[k]);
    e.id = static_cast<uint32_t>(i);
    for_each_bucket(i, [&](uint32_t b) {
      const uint32_t s = fill_[b]++;
      Block& block = blocks_[s / kLanes];
      for (int k = 0; k < 3; ++k) block.lo[k][s % kLanes] = f.lo[k], block.hi[k][s % kLanes] = f.hi[k];
      entries_[s] = e;
    });
  }
  constexpr float nan = std::numeric_limits<float>::quiet_NaN();
  for (uint32_t b = 0; b < table; ++b)
    for (uint32_t s = fill_[b]; s < start_[b + 1]; ++s) {
      Block& block = blocks_[s / kLanes];
      for (int k = 0; k < 3; ++k) block.lo[k][s % kLanes] = nan, block.hi[k][s % kLanes] = nan;
    }
}

}  // namespace drench
