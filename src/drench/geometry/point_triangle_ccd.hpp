#pragma once
#include <algorithm>
#include <cmath>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include "drench/geometry/vec.hpp"

namespace drench {

// One point and one triangle moving linearly from their start to their end positions over a
// normalised window t in [0, 1].
struct PointTriangleMotion {
  Vec3 p0, a0, b0, c0;  // start: point, triangle vertices
  Vec3 p1, a1, b1, c1;  // end
};

struct CcdHit {
  bool hit = false;
  double t = 1.0;  // earliest time in [0, 1] at which contact cannot be ruled out
};

// Conservative point-triangle continuous collision detection (paper §3.3, eq. 6).
//
// Reports a hit whenever the point may come within `eta` of the closed triangle at some t in [0, 1];
// never misses one. The coplanarity cubic ((x21 + t v21) x (x31 + t v31)) . (xp1 + t vp1) is kept in
// Bernstein form, whose coefficients bound it on any sub-interval; intervals are discarded only when the
// cubic provably stays outside the band |signed distance| <= eta (with forward rounding-error bounds of
// the computed coefficients), or when a Lipschitz bound on the point-triangle distance proves separation.
// Every tolerance scales with the coordinates of the query, none is an absolute constant. Degenerate
// input (coplanar motion, zero-area or collapsing triangles, contact at t = 0 or 1) needs no special case:
// those intervals are simply never discarded.
//
// `max_depth` bounds the bisection and `max_intervals` the intervals examined in all; an interval still
// undecided at that depth, or when the budget runs out, is reported as a hit (conservative). The budget
// matters for motions that graze the eta-band over a long time (a point sliding along the triangle's
// plane just outside it), whose undecided intervals otherwise grow exponentially with the depth.
CcdHit point_triangle_ccd(const PointTriangleMotion& m, double eta, int max_depth = 40,
                          int max_intervals = 4096);

// The first test point_triangle_ccd makes: true when the boxes of the relative motion (the point's and that
// of the triangle, which holds the origin, relative to vertex a), inflated by eta and by rounding, are apart,
// and so no hit can be reported for any tolerance <= eta. Inline and with two axes to a vector register, for
// callers that ask about many pairs. It is the CCD's test but for the largest coordinate that scales the
// rounding allowance, taken from the boxes' extremes instead of from the six vectors: the largest |x| of a
// set is the larger of -min and max, and the triangle's box holds 0. So, with the same subtractions, its
// boxes and allowance are the CCD's (but for the sign of a zero, which no comparison sees) and it answers as
// the CCD's test does; when a relative coordinate is NaN it says the boxes overlap (the CCD's min and max
// may drop a NaN or keep it). It never says apart where the CCD's test does not.
inline bool point_triangle_boxes_apart(const PointTriangleMotion& m, double eta) {
  constexpr double u8 = 8 * kUnitRoundoff;
#ifdef __SSE2__
  struct Boxes {
    __m128d lo, hi, plo, phi, sum;  // the triangle's box and the point's; the sum of all their coordinates
  };
  auto boxes = [&m](auto load) {  // for the axes that `load` puts into the two lanes
    const __m128d a0 = load(m.a0), a1 = load(m.a1);
    const __m128d P0 = _mm_sub_pd(load(m.p0), a0), P1 = _mm_sub_pd(load(m.p1), a1);
    const __m128d B0 = _mm_sub_pd(load(m.b0), a0), B1 = _mm_sub_pd(load(m.b1), a1);
    const __m128d C0 = _mm_sub_pd(load(m.c0), a0), C1 = _mm_sub_pd(load(m.c1), a1);
    const __m128d zero = _mm_setzero_pd();
    return Boxes{_mm_min_pd(_mm_min_pd(_mm_min_pd(B0, B1), _mm_min_pd(C0, C1)), zero),
                 _mm_max_pd(_mm_max_pd(_mm_max_pd(B0, B1), _mm_max_pd(C0, C1)), zero), _mm_min_pd(P0, P1),
                 _mm_max_pd(P0, P1),
                 _mm_add_pd(_mm_add_pd(_mm_add_pd(P0, P1), _mm_add_pd(B0, B1)), _mm_add_pd(C0, C1))};
  };
  const Boxes xy = boxes([](const Vec3& v) { return _mm_loadu_pd(v.data()); });
  const Boxes zz = boxes([](const Vec3& v) { return _mm_set1_pd(v[2]); });
  const __m128d zero = _mm_setzero_pd();
  auto largest = [&](const Boxes& b) {
    return _mm_max_pd(_mm_max_pd(_mm_sub_pd(zero, b.lo), b.hi), _mm_max_pd(_mm_sub_pd(zero, b.plo), b.phi));
  };
  __m128d s = _mm_max_pd(largest(xy), largest(zz));
  s = _mm_max_sd(s, _mm_unpackhi_pd(s, s));
  const __m128d r = _mm_set1_pd(eta + u8 * _mm_cvtsd_f64(s));
  auto apart = [&](const Boxes& b) {
    return _mm_or_pd(_mm_cmpgt_pd(_mm_sub_pd(b.lo, r), b.phi), _mm_cmpgt_pd(b.plo, _mm_add_pd(b.hi, r)));
  };
  const __m128d ordered = _mm_and_pd(_mm_cmpord_pd(xy.sum, xy.sum), _mm_cmpord_pd(zz.sum, zz.sum));
  return _mm_movemask_pd(_mm_and_pd(_mm_or_pd(apart(xy), apart(zz)), ordered)) != 0;
#else
  double lo[3], hi[3], plo[3], phi[3], sum = 0, scale = 0;
  for (int k = 0; k < 3; ++k) {
    const double a0 = m.a0[k], a1 = m.a1[k];
    const double P0 = m.p0[k] - a0, P1 = m.p1[k] - a1;
    const double B0 = m.b0[k] - a0, B1 = m.b1[k] - a1, C0 = m.c0[k] - a0, C1 = m.c1[k] - a1;
    lo[k] = std::min({0.0, B0, B1, C0, C1}), hi[k] = std::max({0.0, B0, B1, C0, C1});
    plo[k] = std::min(P0, P1), phi[k] = std::max(P0, P1);
    sum += P0 + P1 + B0 + B1 + C0 + C1;
    scale = std::max({scale, -lo[k], hi[k], -plo[k], phi[k]});
  }
  if (std::isnan(sum)) return false;
  const double r = eta + u8 * scale;
  bool apart = false;
  for (int k = 0; k < 3; ++k) apart |= (lo[k] - r > phi[k]) | (plo[k] > hi[k] + r);
  return apart;
#endif
}

// Lower bound on the distance between point p and triangle (a, b, c), rigorous under the standard
// rounding model: the true distance is never smaller than the returned value.
double point_triangle_distance_lower_bound(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace drench
