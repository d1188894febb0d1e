#include "drench/geometry/box_index.hpp"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>

namespace drench {

namespace {
enum : uint8_t { kInTable = 0, kOversized = 1, kAbsent = 2 };
constexpr double kMaxCell = 1e15;
}

BoxIndex::CellRange BoxIndex::cells_of(const Aabb& box) const {
  CellRange r;
  for (int k = 0; k < 3; ++k) {
    // Clamped so that a far-away box stays a valid (oversized) range instead of overflowing.
    r.lo[k] = static_cast<int64_t>(std::clamp(std::floor(box.lo[k] * inv_cell_), -kMaxCell, kMaxCell));
    r.hi[k] = static_cast<int64_t>(std::clamp(std::floor(box.hi[k] * inv_cell_), -kMaxCell, kMaxCell));
  }
  return r;
}

uint32_t BoxIndex::bucket(int64_t x, int64_t y, int64_t z) const {
  const uint64_t h = static_cast<uint64_t>(x) * 73856093ull ^ static_cast<uint64_t>(y) * 19349663ull ^
                     static_cast<uint64_t>(z) * 83492791ull;
  return static_cast<uint32_t>((h ^ (h >> 29)) & mask_);
}

template <class F>
void BoxIndex::for_each_bucket(const CellRange& r, F&& f) const {
  for (int64_t x = r.lo[0]; x <= r.hi[0]; ++x)
    for (int64_t y = r.lo[1]; y <= r.hi[1]; ++y)
      for (int64_t z = r.lo[2]; z <= r.hi[2]; ++z) f(bucket(x, y, z));
}

void BoxIndex::insert(uint32_t id) {
  Aabb fat = box_[id];
  if (fat.empty()) {
    fat_[id] = fat;
    oversized_[id] = kAbsent;
    return;
  }
  fat.inflate(margin_);
  fat_[id] = fat;
  const CellRange r = cells_of(fat);
  if (!(r.count() <= kMaxCellsPerBox)) {
    oversized_[id] = kOversized;
    oversized_ids_.insert(std::lower_bound(oversized_ids_.begin(), oversized_ids_.end(), id), id);
    return;
  }
  oversized_[id] = kInTable;
  // Cells of one box that hash to one bucket store the id once: they are inserted one after another.
  for_each_bucket(r, [&](uint32_t b) {
    std::vector<uint32_t>& v = buckets_[b];
    if (v.empty() || v.back() != id) v.push_back(id);
  });
}

void BoxIndex::erase(uint32_t id) {
  if (oversized_[id] == kAbsent) return;
  if (oversized_[id] == kOversized) {
    oversized_ids_.erase(std::lower_bound(oversized_ids_.begin(), oversized_ids_.end(), id));
    return;
  }
  for_each_bucket(cells_of(fat_[id]), [&](uint32_t b) {
    std::vector<uint32_t>& v = buckets_[b];
    const auto it = std::find(v.begin(), v.end(), id);
    if (it == v.end()) return;  // a second cell of this box in the same bucket
    *it = v.back();
    v.pop_back();
  });
}

void BoxIndex::rebuild(std::span<const Aabb> boxes, double mean_extent) {
  cell_ = std::max(mean_extent, 1e-12);
  inv_cell_ = 1.0 / cell_;
  margin_ = 0.25 * cell_;
  box_.assign(boxes.begin(), boxes.end());
  fat_.resize(box_.size());
  oversized_.assign(box_.size(), kAbsent);
  oversized_ids_.clear();
  // A fat box spans about two cells per axis: about two buckets per stored entry.
  const size_t entries = std::max<size_t>(64, 16 * box_.size());
  const uint32_t table = std::bit_ceil(static_cast<uint32_t>(std::min<size_t>(entries, size_t{1} << 26)));
  mask_ = table - 1;
  buckets_.assign(table, {});
  for (uint32_t id = 0; id < box_.size(); ++id) insert(id);
}

size_t BoxIndex::update(std::span<const Aabb> boxes) {
  double extent = 0;
  size_t counted = 0;
  for (const Aabb& b : boxes)
    if (!b.empty()) extent += (b.hi - b.lo).maxCoeff(), ++counted;
  const double mean = counted ? extent / counted : 1.0;
  if (boxes.size() != box_.size() || !(mean <= 2 * cell_) || !(mean >= 0.5 * cell_)) {
    rebuild(boxes, mean);
    return boxes.size();
  }
  size_t moved = 0;
  for (uint32_t id = 0; id < boxes.size(); ++id) {
    box_[id] = boxes[id];
    if (oversized_[id] != kAbsent && contains(fat_[id], box_[id])) continue;
    if (oversized_[id] == kAbsent && box_[id].empty()) continue;
    erase(id);
    insert(id);
    ++moved;
  }
  return moved;
}

void BoxIndex::update_one(uint32_t id, const Aabb& box) {
  assert(id < box_.size());
  box_[id] = box;
  if (oversized_[id] != kAbsent && contains(fat_[id], box)) return;
  erase(id);
  insert(id);
}

void BoxIndex::query(const Aabb& box, std::vector<uint32_t>& out) const {
  if (box.empty() || box_.empty()) return;
  const size_t first = out.size();
  for (uint32_t id : oversized_ids_)
    if (box_[id].overlaps(box)) out.push_back(id);
  const CellRange r = cells_of(box);
  if (!(r.count() <= kMaxCellsPerBox)) {  // a huge query box: scanning every box is cheaper
    out.resize(first);
    for (uint32_t id = 0; id < box_.size(); ++id)
      if (box_[id].overlaps(box)) out.push_back(id);
    return;
  }
  for_each_bucket(r, [&](uint32_t b) {
    for (uint32_t id : buckets_[b])
      if (box_[id].overlaps(box)) out.push_back(id);
  });
  std::sort(out.begin() + first, out.end());
  out.erase(std::unique(out.begin() + first, out.end()), out.end());
}

}  // namespace drench
