#pragma once
// The coupler's threads (OpenMP; OMP_NUM_THREADS picks the count). Work is split into contiguous chunks of
// an index range, one per thread, and whatever the chunks collect is joined in chunk order: the result is
// the one of a single loop over the range whatever the thread count, bit for bit.
#include <omp.h>

#include <algorithm>
#include <cstddef>

namespace drench::parallel {

// When not 0, replaces every grain below: tests set 1 so that their small scenes are split across threads
// as a large scene is.
inline size_t grain_override = 0;

// Chunks for n items: one per thread, but none smaller than `grain` items (threads cost a few µs to wake).
inline int chunks_for(size_t n, size_t grain = 2048) {
  if (grain_override > 0) grain = grain_override;
  const size_t by_size = std::max<size_t>(1, n / grain);
  return static_cast<int>(std::min<size_t>(by_size, static_cast<size_t>(std::max(omp_get_max_threads(), 1))));
}

inline size_t chunk_begin(size_t n, int chunk, int chunks) {
  return n * static_cast<size_t>(chunk) / static_cast<size_t>(chunks);
}

// Calls f(chunk, begin, end) for each of `chunks` contiguous chunks of [0, n), concurrently.
template <class F>
void for_chunks(size_t n, int chunks, F&& f) {
#pragma omp parallel for num_threads(chunks) schedule(static, 1) if (chunks > 1)
  for (int c = 0; c < chunks; ++c) f(c, chunk_begin(n, c, chunks), chunk_begin(n, c + 1, chunks));
}

// Calls f(i) for each i in [0, n), concurrently; f must write only what belongs to i.
template <class F>
void for_each_index(size_t n, F&& f, size_t grain = 2048) {
  for_chunks(n, chunks_for(n, grain), [&](int, size_t begin, size_t end) {
    for (size_t i = begin; i < end; ++i) f(i);
  });
}

}  // namespace drench::parallel
