#pragma once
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
CcdHit point_triangle_ccd(const PointTriangleMotion& m, double eta, int max_depth = 40, int max_intervals = 4096);

// The first test point_triangle_ccd makes: true when the boxes of the relative motion, inflated by eta (and
// rounding), are apart, and so no hit can be reported for any tolerance <= eta. Costs a few dozen flops.
bool point_triangle_boxes_apart(const PointTriangleMotion& m, double eta);

// Lower bound on the distance between point p and triangle (a, b, c), rigorous under the standard
// rounding model: the true distance is never smaller than the returned value.
double point_triangle_distance_lower_bound(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace drench
