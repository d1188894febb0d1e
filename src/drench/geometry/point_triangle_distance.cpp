#include "drench/geometry/point_triangle_distance.hpp"

#include <cmath>

namespace drench {

double closest_parameter_on_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  if (!(len2 > 0.0)) return 0.0;
  return std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
}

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
  const Vec3 ab = x1 - x0, ac = x2 - x0, ap = p - x0;
  const Vec3 n = ab.cross(ac);
  const double n2 = n.squaredNorm();
  // A triangle whose area is tiny next to its edge lengths is treated as its edges: the face branch's
  // division by the area would lose all accuracy there.
  const double scale2 = std::max({ab.squaredNorm(), ac.squaredNorm(), (x2 - x1).squaredNorm()});
  if (!(n2 > 1e-24 * scale2 * scale2)) return closest_on_edges(p, x0, x1, x2);

  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return make(p, Vec3(1, 0, 0), x0, x1, x2, Feature::vertex0);
  const Vec3 bp = p - x1;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return make(p, Vec3(0, 1, 0), x0, x1, x2, Feature::vertex1);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double s = d1 / (d1 - d3);
    return make(p, Vec3(1 - s, s, 0), x0, x1, x2, Feature::edge01);
  }
  const Vec3 cp = p - x2;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return make(p, Vec3(0, 0, 1), x0, x1, x2, Feature::vertex2);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double s = d2 / (d2 - d6);
    return make(p, Vec3(1 - s, 0, s), x0, x1, x2, Feature::edge20);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double s = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return make(p, Vec3(0, 1 - s, s), x0, x1, x2, Feature::edge12);
  }
  // Face region: project onto the plane.
  const double denom = va + vb + vc;
  if (!(denom > 0)) return closest_on_edges(p, x0, x1, x2);
  const double v = vb / denom, w = vc / denom;
  return make(p, Vec3(1 - v - w, v, w), x0, x1, x2, Feature::face);
}

}  // namespace drench
