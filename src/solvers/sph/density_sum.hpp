#pragma once
// The SSE2 inner loop of the SPH density (internal to drench_sph: included by its .cpp files only).
#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include <cmath>
#include <cstdint>

#include "solvers/sph/kernel_cubic_spline.hpp"

namespace drench::sph {

// sum_k m[J[k]] W(|x - xp[J[k]]|) over the neighbour list J (xp: positions as 3 n doubles): the inner loop
// of the PCISPH density, two neighbours at a time with SSE2 where available. Each term is the value of
// CubicSpline::W bit for bit; the two lanes are summed separately (round-off differs from a sequential sum).
inline double density_sum(const CubicSpline& kernel, const double* xp, const double* m,
                          const std::uint32_t* J, std::uint32_t count, const Eigen::Vector3d& x) {
  const double inv_H = kernel.inv_support(), sigma = kernel.W0();
  std::uint32_t k = 0;
  double sum = 0;
#ifdef __SSE2__
  const __m128d vx = _mm_set1_pd(x.x()), vy = _mm_set1_pd(x.y()), vz = _mm_set1_pd(x.z());
  const __m128d vinv = _mm_set1_pd(inv_H), vsigma = _mm_set1_pd(sigma), vsigma2 = _mm_set1_pd(sigma * 2.0);
  const __m128d one = _mm_set1_pd(1.0), half = _mm_set1_pd(0.5), six = _mm_set1_pd(6.0);
  __m128d acc = _mm_setzero_pd();
  for (; k + 1 < count; k += 2) {
    const double* a = xp + 3 * static_cast<std::size_t>(J[k]);
    const double* b = xp + 3 * static_cast<std::size_t>(J[k + 1]);
    const __m128d dx = _mm_sub_pd(vx, _mm_set_pd(b[0], a[0]));
    const __m128d dy = _mm_sub_pd(vy, _mm_set_pd(b[1], a[1]));
    const __m128d dz = _mm_sub_pd(vz, _mm_set_pd(b[2], a[2]));
    const __m128d r2 = _mm_add_pd(_mm_add_pd(_mm_mul_pd(dx, dx), _mm_mul_pd(dy, dy)), _mm_mul_pd(dz, dz));
    const __m128d q = _mm_mul_pd(_mm_sqrt_pd(r2), vinv);
    const __m128d am = _mm_sub_pd(one, q);
    // sigma (6 q^2 (q - 1) + 1) for q <= 1/2, 2 sigma (1 - q)^3 for q < 1, else 0 (as CubicSpline::W).
    const __m128d inner = _mm_mul_pd(
        vsigma, _mm_add_pd(_mm_mul_pd(_mm_mul_pd(_mm_mul_pd(six, q), q), _mm_sub_pd(q, one)), one));
    const __m128d outer = _mm_mul_pd(_mm_mul_pd(_mm_mul_pd(vsigma2, am), am), am);
    const __m128d is_inner = _mm_cmple_pd(q, half), is_in = _mm_cmplt_pd(q, one);
    const __m128d w =
        _mm_or_pd(_mm_and_pd(is_inner, inner), _mm_andnot_pd(is_inner, _mm_and_pd(is_in, outer)));
    acc = _mm_add_pd(acc, _mm_mul_pd(_mm_set_pd(m[J[k + 1]], m[J[k]]), w));
  }
  sum = _mm_cvtsd_f64(acc) + _mm_cvtsd_f64(_mm_unpackhi_pd(acc, acc));
#endif
  for (; k < count; ++k) {
    const double* a = xp + 3 * static_cast<std::size_t>(J[k]);
    const double dx = x.x() - a[0], dy = x.y() - a[1], dz = x.z() - a[2];
    sum += m[J[k]] * kernel.Wq(std::sqrt(dx * dx + dy * dy + dz * dz) * inv_H);
  }
  return sum;
}

}  // namespace drench::sph
