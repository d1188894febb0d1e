#pragma once
#include <algorithm>

#include "drench/geometry/vec.hpp"

namespace drench {

// Which part of the triangle is closest to the query point.
enum class Feature { face, edge01, edge12, edge20, vertex0, vertex1, vertex2 };

struct ClosestPoint {
  Vec3 point;             // closest point on the (closed) triangle
  Vec3 barycentric;       // weights of x0, x1, x2; non-negative, sum 1
  double distance = 0.0;  // |p - point|
  Feature feature = Feature::face;
};

// Closest point on triangle (x0, x1, x2) to p over all seven feature regions. Inside the face (signed
// sub-triangle areas along the normal all non-negative) it is the projection onto the plane; otherwise the
// closest of the three edges. Zero-area triangles are their edges. Accurate to about u / sin(sharpest
// angle) times the scale; the answer is always a point of the closed triangle, with valid weights.
ClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& x0, const Vec3& x1, const Vec3& x2);

// Closest point on segment (a, b) to p; returns the parameter s in [0, 1] (a + s (b - a)).
// Inline: the CCD's distance bound calls it in its innermost loop.
inline double closest_parameter_on_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  if (!(len2 > 0.0)) return 0.0;
  return std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
}

}  // namespace drench
