#include "drench/geometry/spatial_hash.hpp"

#include <bit>
#include <cassert>

namespace drench {

void SpatialHash::build(std::span<const Aabb> boxes, double cell_size) {
  assert(cell_size > 0);
  cell_ = cell_size;
  inv_cell_ = 1.0 / cell_size;
  boxes_.assign(boxes.begin(), boxes.end());
  lo_cell_.resize(boxes_.size());
  oversized_.clear();

  // Cells per box, to size the table at about two buckets per entry.
  std::vector<uint8_t> inserted(boxes_.size(), 0);
  size_t total = 0;
  for (size_t i = 0; i < boxes_.size(); ++i) {
    if (boxes_[i].empty()) {
      lo_cell_[i] = Cell::Constant(INT64_MAX);
      continue;
    }
    const Cell lo = cell_of(boxes_[i].lo), hi = cell_of(boxes_[i].hi);
    lo_cell_[i] = lo;
    const int64_t n = (hi - lo + Cell::Ones()).prod();
    if (n > kMaxCellsPerBox) {
      oversized_.push_back(static_cast<uint32_t>(i));
    } else {
      inserted[i] = 1;
      total += static_cast<size_t>(n);
    }
  }
  const uint32_t table = std::bit_ceil(static_cast<uint32_t>(std::max<size_t>(64, 2 * total)));
  mask_ = table - 1;
  start_.assign(table + 1, 0);
  entries_.resize(total);

  // Counting sort into buckets. A box covering two cells that hash to one bucket is stored there once:
  // `last` remembers the most recent id written to each bucket.
  std::vector<uint32_t> last(table, UINT32_MAX);
  auto for_each_bucket = [&](size_t i, auto&& g) {
    const Cell lo = lo_cell_[i], hi = cell_of(boxes_[i].hi);
    for (int64_t x = lo[0]; x <= hi[0]; ++x)
      for (int64_t y = lo[1]; y <= hi[1]; ++y)
        for (int64_t z = lo[2]; z <= hi[2]; ++z) {
          const uint32_t b = bucket(x, y, z);
          if (last[b] == i) continue;
          last[b] = static_cast<uint32_t>(i);
          g(b);
        }
  };
  for (size_t i = 0; i < boxes_.size(); ++i)
    if (inserted[i]) for_each_bucket(i, [&](uint32_t b) { ++start_[b + 1]; });
  for (uint32_t b = 0; b < table; ++b) start_[b + 1] += start_[b];
  entries_.resize(start_[table]);
  std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
  std::fill(last.begin(), last.end(), UINT32_MAX);
  for (size_t i = 0; i < boxes_.size(); ++i)
    if (inserted[i]) for_each_bucket(i, [&](uint32_t b) { entries_[fill[b]++] = static_cast<uint32_t>(i); });
}

}  // namespace drench
