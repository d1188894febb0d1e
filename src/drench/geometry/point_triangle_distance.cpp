#include "drench/geometry/point_triangle_distance.hpp"

#include <cmath>

namespace drench {

namespace {

ClosestPoint make(const Vec3& p, const Vec3& bary, const Vec3& x0, const Vec3& x1, const Vec3& x2,
                  Feature f) {
  ClosestPoint c;
  c.barycentric = bary;
  c.point = bary[0] * x0 + bary[1] * x1 + bary[2] * x2;
  c.distance = (p - c.point).norm();
  c.feature = f;
  return c;
}

// Closest point over the three edges only: exact for degenerate triangles, whose closed set is the union
// of their edges.
ClosestPoint closest_on_edges(const Vec3& p, const Vec3& x0, const Vec3& x1, const Vec3& x2) {
  const double s01 = closest_parameter_on_segment(p, x0, x1);
  const double s12 = closest_parameter_on_segment(p, x1, x2);
  const double s20 = closest_parameter_on_segment(p, x2, x0);
  ClosestPoint best = make(p, Vec3(1 - s01, s01, 0), x0, x1, x2, Feature::edge01);
  ClosestPoint c = make(p, Vec3(0, 1 - s12, s12), x0, x1, x2, Feature::edge12);
  if (c.distance < best.distance) best = c;
  c = make(p, Vec3(s20, 0, 1 - s20), x0, x1, x2, Feature::edge20);
  if (c.distance < best.distance) best = c;
  // Name the vertex when an edge parameter sits at its end.
  const Vec3& w = best.barycentric;
  if (w[0] == 1.0) best.feature = Feature::vertex0;
  if (w[1] == 1.0) best.feature = Feature::vertex1;
  if (w[2] == 1.0) best.feature = Feature::vertex2;
  return best;
}

}  // namespace

ClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& x0, const Vec3& x1, const Vec3& x2) {
  // Inside test by signed areas of the sub-triangles projected along the normal: each weight is
  // accurate to about u / sin(sharpest angle), far better than region tests built from dot products,
  // which cancel catastrophically on thin triangles. Outside the face, the closest point lies on an
  // edge, and the segment routine is accurate for any shape.
  const Vec3 n = (x1 - x0).cross(x2 - x0);
  const double n2 = n.squaredNorm();
  if (n2 > 0) {
    const double l0 = (x1 - p).cross(x2 - p).dot(n), l1 = (x2 - p).cross(x0 - p).dot(n);
    const double l2 = (x0 - p).cross(x1 - p).dot(n);
    if (l0 >= 0 && l1 >= 0 && l2 >= 0) {
      const double sum = l0 + l1 + l2;
      if (sum > 0) return make(p, Vec3(l0, l1, l2) / sum, x0, x1, x2, Feature::face);
    }
  }
  return closest_on_edges(p, x0, x1, x2);
}

}  // namespace drench
