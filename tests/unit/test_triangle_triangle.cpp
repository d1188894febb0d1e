// Exact orientation predicates and exact triangle-triangle intersection.
#include <gtest/gtest.h>

#include <array>
#include <boost/multiprecision/cpp_int.hpp>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "drench/geometry/orient.hpp"
#include "drench/geometry/triangle_triangle.hpp"

namespace drench {
namespace {

using boost::multiprecision::cpp_rational;
using Vec2 = Eigen::Vector2d;

// References in rational arithmetic, independent of the integer scaling inside orient.cpp: a double
// converts to cpp_rational exactly.
cpp_rational det3(const std::array<std::array<cpp_rational, 3>, 3>& m) {
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
         m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

std::array<cpp_rational, 3> rational_difference(const Vec3& p, const Vec3& q) {  // p - q
  return {cpp_rational(p.x()) - cpp_rational(q.x()), cpp_rational(p.y()) - cpp_rational(q.y()),
          cpp_rational(p.z()) - cpp_rational(q.z())};
}

int rational_orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return det3({rational_difference(b, a), rational_difference(c, a), rational_difference(d, a)}).sign();
}

int rational_orient2d(const Vec2& a, const Vec2& b, const Vec2& c) {
  const cpp_rational ux = cpp_rational(b.x()) - cpp_rational(a.x()),
                     uy = cpp_rational(b.y()) - cpp_rational(a.y());
  const cpp_rational vx = cpp_rational(c.x()) - cpp_rational(a.x()),
                     vy = cpp_rational(c.y()) - cpp_rational(a.y());
  return cpp_rational(ux * vy - uy * vx).sign();
}

int sign(double x) {
  return (x > 0) - (x < 0);
}

// What the predicates replace: plain double evaluation.
int naive_orient2d(const Vec2& a, const Vec2& b, const Vec2& c) {
  return sign((b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x()));
}
int naive_orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return sign((b - a).cross(c - a).dot(d - a));
}

// Segment-triangle by Cramer's rule in rationals: a + s (b - a) = t0 + u (t1 - t0) + v (t2 - t0). Only
// meaningful when that system is regular; returns -1 when it is singular (segment parallel to the plane,
// or a degenerate triangle or segment).
int rational_segment_triangle(const Vec3& a, const Vec3& b, const Vec3& t0, const Vec3& t1, const Vec3& t2) {
  const auto d = rational_difference(b, a);
  const auto e1 = rational_difference(t0, t1);  // -(t1 - t0)
  const auto e2 = rational_difference(t0, t2);
  const auto r = rational_difference(t0, a);
  auto columns = [](const auto& x, const auto& y, const auto& z) {
    return std::array<std::array<cpp_rational, 3>, 3>{
        {{x[0], y[0], z[0]}, {x[1], y[1], z[1]}, {x[2], y[2], z[2]}}};
  };
  const cpp_rational D = det3(columns(d, e1, e2));
  if (D == 0) return -1;
  const cpp_rational s = det3(columns(r, e1, e2)) / D;
  const cpp_rational u = det3(columns(d, r, e2)) / D;
  const cpp_rational v = det3(columns(d, e1, r)) / D;
  return s >= 0 && s <= 1 && u >= 0 && v >= 0 && u + v <= 1;
}

// Two closed triangles meet iff an edge of one meets the other (an end of the overlap of their
// intervals on the planes' common line lies on an edge; coplanar ones either cross at edges or nest).
bool edge_based_triangles_intersect(const std::array<Vec3, 3>& p, const std::array<Vec3, 3>& q) {
  for (int k = 0; k < 3; ++k) {
    if (segment_intersects_triangle(p[k], p[(k + 1) % 3], q[0], q[1], q[2])) return true;
    if (segment_intersects_triangle(q[k], q[(k + 1) % 3], p[0], p[1], p[2])) return true;
  }
  return false;
}

bool intersect(const std::array<Vec3, 3>& p, const std::array<Vec3, 3>& q) {
  return triangles_intersect(p[0], p[1], p[2], q[0], q[1], q[2]);
}

// The test must not depend on which triangle comes first, nor on the order or orientation of vertices.
void expect_intersect_all_orders(const std::array<Vec3, 3>& p, const std::array<Vec3, 3>& q, bool expected) {
  const std::array<std::array<int, 3>, 6> orders{
      {{0, 1, 2}, {1, 2, 0}, {2, 0, 1}, {0, 2, 1}, {2, 1, 0}, {1, 0, 2}}};
  for (const auto& o : orders) {
    for (const auto& w : orders) {
      const std::array<Vec3, 3> po{p[o[0]], p[o[1]], p[o[2]]}, qw{q[w[0]], q[w[1]], q[w[2]]};
      EXPECT_EQ(intersect(po, qw), expected);
      EXPECT_EQ(intersect(qw, po), expected);
    }
  }
}

// ---------------------------------------------------------------------------------------------------
// orient2d / orient3d

// Kettner et al., "Classroom examples of robustness problems in geometric computations" (2008): p near
// the line through q and r, moved by single ulps. Plain doubles get signs wrong and contradict
// themselves across rotations of the arguments.
TEST(Orient2d, kettner_classroom_example_is_exact_and_consistent) {
  const Vec2 q(12, 12), r(24, 24);
  const double ulp = std::ldexp(1.0, -53);  // of 0.5
  int naive_wrong = 0, naive_inconsistent = 0;
  for (int i = 0; i < 256; ++i) {
    for (int j = 0; j < 256; ++j) {
      const Vec2 p(0.5 + i * ulp, 0.5 + j * ulp);
      const int exact = rational_orient2d(p, q, r);
      ASSERT_EQ(orient2d(p, q, r), exact) << i << " " << j;
      ASSERT_EQ(orient2d(q, r, p), exact);
      ASSERT_EQ(orient2d(r, p, q), exact);
      ASSERT_EQ(orient2d(q, p, r), -exact);
      naive_wrong += naive_orient2d(p, q, r) != exact;
      naive_inconsistent += naive_orient2d(p, q, r) != naive_orient2d(q, r, p) ||
                            naive_orient2d(q, r, p) != naive_orient2d(r, p, q);
    }
  }
  // The example only proves something if doubles do fail on it.
  EXPECT_GT(naive_wrong, 0);
  EXPECT_GT(naive_inconsistent, 0);
}

TEST(Orient2d, collinear_and_coincident_points_are_zero) {
  EXPECT_EQ(orient2d({0.1, 0.2}, {0.1, 0.2}, {0.3, 0.7}), 0);
  EXPECT_EQ(orient2d({0.1, 0.1}, {0.1, 0.1}, {0.1, 0.1}), 0);
  EXPECT_EQ(orient2d({1, 1}, {2, 3}, {3, 5}), 0);
  EXPECT_EQ(orient2d({0, 0}, {1, 0}, {0, 1}), 1);
  EXPECT_EQ(orient2d({0, 0}, {0, 1}, {1, 0}), -1);
}

// d on the plane of a, b, c up to rounding, then moved by multiples of 1e-17 across it: the true sign
// changes somewhere in the sweep, far below the double evaluation's rounding error.
TEST(Orient3d, tiny_perturbations_off_a_tilted_plane_are_exact) {
  const Vec3 a(0.1, 0.2, 0.3), b(3.7, -1.3, 2.9), c(-2.1, 4.4, 1.7);
  int naive_wrong = 0, positive = 0, negative = 0;
  for (int s = 0; s < 10; ++s) {
    const Vec3 on_plane = a + (0.1 + 0.08 * s) * (b - a) + (0.7 - 0.05 * s) * (c - a);
    for (int k = -60; k <= 60; ++k) {
      const Vec3 d = on_plane + Vec3(0, 0, k * 1e-17);
      const int exact = rational_orient3d(a, b, c, d);
      ASSERT_EQ(orient3d(a, b, c, d), exact) << s << " " << k;
      // Even permutations keep the sign, odd ones flip it.
      ASSERT_EQ(orient3d(b, c, a, d), exact);
      ASSERT_EQ(orient3d(d, c, b, a), exact);
      ASSERT_EQ(orient3d(b, a, c, d), -exact);
      ASSERT_EQ(orient3d(a, b, d, c), -exact);
      naive_wrong += naive_orient3d(a, b, c, d) != exact;
      positive += exact > 0;
      negative += exact < 0;
    }
  }
  EXPECT_GT(naive_wrong, 0);
  EXPECT_GT(positive, 0);
  EXPECT_GT(negative, 0);
}

TEST(Orient3d, exactly_coplanar_is_zero_and_one_ulp_off_is_not) {
  // Dyadic coordinates, so d is exactly on the plane; a generic plane, no axis-aligned shortcuts.
  const Vec3 a(0.125, -3.5, 2.0), b(7.25, 1.0, -0.5), c(-1.75, 2.25, 5.5);
  const Vec3 d = a + 0.375 * (b - a) + 0.8125 * (c - a);
  ASSERT_EQ(rational_orient3d(a, b, c, d), 0);
  EXPECT_EQ(orient3d(a, b, c, d), 0);
  const int normal_z_sign = sign((b - a).cross(c - a).z());
  Vec3 up = d, down = d;
  up.z() = std::nextafter(d.z(), INFINITY);
  down.z() = std::nextafter(d.z(), -INFINITY);
  EXPECT_EQ(orient3d(a, b, c, up), normal_z_sign);
  EXPECT_EQ(orient3d(a, b, c, down), -normal_z_sign);
}

// Products that overflow, and products that underflow into subnormals, are where the plain filter bound
// stops being valid.
TEST(Orient3d, overflowing_and_underflowing_coordinates_are_exact) {
  const Vec3 o = Vec3::Zero();
  EXPECT_EQ(orient3d(o, {1e300, 0, 0}, {0, 1e300, 0}, {0, 0, 1e300}), 1);
  EXPECT_EQ(orient3d({-1e308, 0, 0}, {1e308, 0, 0}, {0, 1e308, 0}, {0, 0, -1e308}), -1);
  EXPECT_EQ(orient3d(o, {1e-310, 0, 0}, {0, 1e-310, 0}, {0, 0, 1e-310}), 1);
  EXPECT_EQ(orient3d(o, {1e-160, 0, 0}, {0, 1e-160, 0}, {0, 0, -1e-160}), -1);
  const Vec3 tiny_a(1e-200, 2e-200, 3e-200), tiny_b(4e-200, 1e-200, 0), tiny_c(0, 5e-200, 1e-200);
  const Vec3 tiny_d = tiny_a + 0.5 * (tiny_b - tiny_a) + 0.25 * (tiny_c - tiny_a);
  EXPECT_EQ(orient3d(tiny_a, tiny_b, tiny_c, tiny_d), rational_orient3d(tiny_a, tiny_b, tiny_c, tiny_d));
  EXPECT_EQ(orient2d({0, 0}, {1e-170, 0}, {0, 1e-170}), 1);
  EXPECT_EQ(orient2d({1e200, 1e200}, {-1e200, 3e200}, {1e-300, 2e-300}),
            rational_orient2d({1e200, 1e200}, {-1e200, 3e200}, {1e-300, 2e-300}));
}

// With coordinates near 2^-357 the degree-3 products are subnormal and lose relative precision; Shewchuk's
// bound alone (relative to the permanent) then certifies wrong signs, as in the first configuration,
// found by random search.
TEST(Orient3d, subnormal_products_do_not_fool_the_filter) {
  const Vec3 a(0x1.1b622f00e2d4p-357, -0x1.28a50082c9a2ap-355, 0x1.8505738aadf26p-354);
  const Vec3 b(-0x1.25310731e6adcp-356, 0x1.d6a9e017044b4p-354, 0x1.d33323046c568p-356);
  const Vec3 c(-0x1.dccf70e7df95ap-355, 0x1.e2d3ff4814bp-358, 0x1.de427eb93e82p-357);
  const Vec3 d(-0x1.5d93f62cc6c73p-356, 0x1.9b973ff09288p-355, 0x1.5533c83de0dfdp-355);
  ASSERT_EQ(rational_orient3d(a, b, c, d), 1);
  EXPECT_EQ(orient3d(a, b, c, d), 1);

  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-370, -340);
  for (int n = 0; n < 20000; ++n) {
    const int e = exponent(rng);
    auto random_point = [&] {
      return Vec3(std::ldexp(mantissa(rng), e), std::ldexp(mantissa(rng), e), std::ldexp(mantissa(rng), e));
    };
    const Vec3 p = random_point(), q = random_point(), r = random_point(), s = random_point();
    ASSERT_EQ(orient3d(p, q, r, s), rational_orient3d(p, q, r, s)) << n;
  }
}

// Random exponents across the whole double range, many near-coplanar.
TEST(Orient3d, agrees_with_rational_reference_across_the_double_range) {
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-1070, 1000);
  for (int n = 0; n < 3000; ++n) {
    const int e = exponent(rng);
    auto random_point = [&] {
      return Vec3(std::ldexp(mantissa(rng), e), std::ldexp(mantissa(rng), e), std::ldexp(mantissa(rng), e));
    };
    const Vec3 a = random_point(), b = random_point(), c = random_point();
    const Vec3 d = n % 2 ? random_point() : Vec3(a + 0.3 * (b - a) + 0.6 * (c - a));
    const int exact = rational_orient3d(a, b, c, d);
    ASSERT_EQ(orient3d(a, b, c, d), exact) << n;
    ASSERT_EQ(orient3d_exact(a, b, c, d), exact) << n;
    const Vec2 a2 = a.head<2>(), b2 = b.head<2>();
    const Vec2 c2 = n % 2 ? Vec2(c.head<2>()) : Vec2(a2 + 0.3 * (b2 - a2));
    ASSERT_EQ(orient2d(a2, b2, c2), rational_orient2d(a2, b2, c2)) << n;
    ASSERT_EQ(orient2d_exact(a2, b2, c2), rational_orient2d(a2, b2, c2)) << n;
  }
}

// ---------------------------------------------------------------------------------------------------
// triangles_intersect

const std::array<Vec3, 3> kUnitXY{Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};

TEST(TrianglesIntersect, crossing_triangles) {
  expect_intersect_all_orders(kUnitXY, {Vec3(0.2, 0.2, -1), Vec3(0.3, 0.2, 1), Vec3(0.25, 0.6, 1)}, true);
  // A vertical triangle pierced through its middle by the flat one, neither containing the other's
  // vertices: only edge interiors cross.
  expect_intersect_all_orders(kUnitXY, {Vec3(-1, 0.3, -1), Vec3(2, 0.3, -1), Vec3(0.2, 0.3, 1)}, true);
}

TEST(TrianglesIntersect, separated_triangles) {
  expect_intersect_all_orders(kUnitXY, {Vec3(0, 0, 1), Vec3(1, 0, 1), Vec3(0, 1, 2)}, false);
  // Straddles the plane, but outside the triangle, past its hypotenuse.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.8, 0.8, -1), Vec3(2, 0.8, 1), Vec3(0.8, 2, 1)}, false);
}

TEST(TrianglesIntersect, almost_touching_with_1e_12_gap_is_separate) {
  const double gap = 1e-12;
  // Vertex just above the interior.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.25, 0.25, gap), Vec3(0.5, 0.25, 1), Vec3(0.25, 0.5, 1)},
                              false);
  // Each straddles the other's plane, so no plane test rejects them, but on the line where the planes
  // cross their intervals [0, 0.5] and [0.5 + gap, 3] miss each other.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.5, 0.5 + gap, 0), Vec3(0.5, 3, 1), Vec3(0.5, 3, -1)}, false);
  // Just past a vertex of the hypotenuse, in the plane.
  expect_intersect_all_orders(kUnitXY, {Vec3(1 + gap, 0, 0), Vec3(2, 0, 0), Vec3(2, 1, 0)}, false);
  // The same configurations closed: now they touch.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.25, 0.25, 0), Vec3(0.5, 0.25, 1), Vec3(0.25, 0.5, 1)}, true);
  expect_intersect_all_orders(kUnitXY, {Vec3(0.5, 0.5, 0), Vec3(0.5, 3, 1), Vec3(0.5, 3, -1)}, true);
  expect_intersect_all_orders(kUnitXY, {Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(2, 1, 0)}, true);
}

TEST(TrianglesIntersect, touching_at_a_vertex) {
  // Shared vertex, otherwise apart (different planes).
  expect_intersect_all_orders(kUnitXY, {Vec3(0, 0, 0), Vec3(-1, 0, 1), Vec3(0, -1, 1)}, true);
  // A vertex on the other's edge interior, non-representable position on the hypotenuse x + y = 1.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.375, 0.625, 0), Vec3(1, 1, 1), Vec3(1, 1, -1)}, true);
}

TEST(TrianglesIntersect, touching_along_an_edge) {
  // Hinge: shared edge, different planes.
  expect_intersect_all_orders(kUnitXY, {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 1)}, true);
  // Edge of one lying inside the face of the other.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.1, 0.1, 0), Vec3(0.6, 0.1, 0), Vec3(0.3, 0.2, 1)}, true);
  // Coplanar neighbours across the hypotenuse.
  expect_intersect_all_orders(kUnitXY, {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0)}, true);
}

// The plane x + 2y + 3z = 6 is not a coordinate plane, and every point below is exactly on it.
TEST(TrianglesIntersect, coplanar_in_a_tilted_plane) {
  const std::array<Vec3, 3> big{Vec3(6, 0, 0), Vec3(0, 3, 0), Vec3(0, 0, 2)};
  // Nested: small triangle strictly inside the big one, no edges cross.
  const std::array<Vec3, 3> nested{Vec3(3, 0.75, 0.5), Vec3(1.5, 1.5, 0.5), Vec3(1.5, 0.75, 1)};
  for (const auto& p : nested) ASSERT_EQ(p.x() + 2 * p.y() + 3 * p.z(), 6.0);
  expect_intersect_all_orders(big, nested, true);
  // Overlapping, edges crossing.
  const std::array<Vec3, 3> overlapping{Vec3(3, 0.75, 0.5), Vec3(7.5, -0.75, 0), Vec3(4.5, -0.75, 1)};
  for (const auto& p : overlapping) ASSERT_EQ(p.x() + 2 * p.y() + 3 * p.z(), 6.0);
  expect_intersect_all_orders(big, overlapping, true);
  // Disjoint: across the edge (6, 0, 0)-(0, 3, 0) of the big one, in its plane.
  const std::array<Vec3, 3> disjoint{Vec3(6, 1.5, -1), Vec3(3, 3, -1), Vec3(6, 3, -2)};
  for (const auto& p : disjoint) ASSERT_EQ(p.x() + 2 * p.y() + 3 * p.z(), 6.0);
  expect_intersect_all_orders(big, disjoint, false);
}

// A sliver standing in the vertical plane y = 3x: its normal has no z component, yet the rounded cross
// product's largest component is z. Projecting along z would flatten both triangles onto a line.
TEST(TrianglesIntersect, coplanar_where_rounding_misjudges_the_dominant_axis) {
  const Vec3 a(0x1.00001p+20, 0x1.800018p+21, 0), b(0x1.1e16936718e58p-1, 0x1.ad21dd1aa5584p+0, 0),
      c(0x1.90ec966387e4p-5, 0x1.2cb170caa5ebp-3, 1e-12);
  const Vec3 rounded_normal = (b - a).cross(c - a).cwiseAbs();
  ASSERT_EQ(orient2d(a.head<2>(), b.head<2>(), c.head<2>()), 0);
  ASSERT_GT(rounded_normal.z(), rounded_normal.x());
  ASSERT_GT(rounded_normal.z(), rounded_normal.y());
  // Both in the same plane (on y = 3x); the first reaches P's vertex a, the second stops short of P.
  const double s = 0x1p-10;
  expect_intersect_all_orders({a, b, c}, {Vec3(0.25, 0.75, -1), Vec3(0.25, 0.75, 1), Vec3(0x1p21, 0x3p21, 0)},
                              true);
  expect_intersect_all_orders({a, b, c}, {Vec3(s, 3 * s, -1), Vec3(s, 3 * s, 1), Vec3(2 * s, 6 * s, 0)},
                              false);
}

TEST(TrianglesIntersect, coplanar_overlapping_and_disjoint_in_xy) {
  expect_intersect_all_orders(kUnitXY, {Vec3(0.5, 0.5, 0), Vec3(-0.5, 0.5, 0), Vec3(0.5, -0.5, 0)}, true);
  // Star of David: every vertex outside the other, edges cross.
  expect_intersect_all_orders({Vec3(0, 0, 0), Vec3(4, 0, 0), Vec3(2, 3, 0)},
                              {Vec3(0, 2, 0), Vec3(2, -1, 0), Vec3(4, 2, 0)}, true);
  // Only separable by an edge of the second triangle, not of the first.
  expect_intersect_all_orders(kUnitXY, {Vec3(1.2, -1, 0), Vec3(1.2, 1, 0), Vec3(3, 0, 0)}, false);
  // Same plane, far apart.
  expect_intersect_all_orders(kUnitXY, {Vec3(5, 5, 0), Vec3(6, 5, 0), Vec3(5, 6, 0)}, false);
}

TEST(TrianglesIntersect, collinear_triangle_piercing_another) {
  // Three collinear vertices along a vertical line through the interior: a needle through the face.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.3, 0.3, -1), Vec3(0.3, 0.3, 0.5), Vec3(0.3, 0.3, 1)}, true);
  // The same needle beside the triangle, and one ending 1e-12 short of the face.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.6, 0.6, -1), Vec3(0.6, 0.6, 0.5), Vec3(0.6, 0.6, 1)}, false);
  expect_intersect_all_orders(kUnitXY, {Vec3(0.3, 0.3, 1e-12), Vec3(0.3, 0.3, 0.5), Vec3(0.3, 0.3, 1)},
                              false);
  // A needle lying in the plane, crossing the hypotenuse from outside.
  expect_intersect_all_orders(kUnitXY, {Vec3(0.75, 0.75, 0), Vec3(2, 2, 0), Vec3(0.25, 0.25, 0)}, true);
  // A point triangle in the face, and just above it.
  const Vec3 x(0.25, 0.5, 0);
  expect_intersect_all_orders(kUnitXY, {x, x, x}, true);
  const Vec3 y(0.25, 0.5, 1e-300);
  expect_intersect_all_orders(kUnitXY, {y, y, y}, false);
  // Two needles: crossing, and skew by 1e-12.
  expect_intersect_all_orders({Vec3(0, 0, 0), Vec3(1, 1, 1), Vec3(2, 2, 2)},
                              {Vec3(2, 0, 0), Vec3(0, 2, 2), Vec3(1, 1, 1)}, true);
  expect_intersect_all_orders({Vec3(0, 0, 0), Vec3(1, 1, 1), Vec3(2, 2, 2)},
                              {Vec3(2, 0, 1e-12), Vec3(0, 2, 2 + 1e-12), Vec3(0, 2, 2 + 1e-12)}, false);
}

// Tiny integer coordinates make coplanar, touching and degenerate configurations common; the
// Guigue-Devillers path must agree with the edge-based characterisation on all of them.
TEST(TrianglesIntersect, matches_edge_based_reference_on_lattice_configurations) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> coordinate(0, 2);
  auto lattice_point = [&] { return Vec3(coordinate(rng), coordinate(rng), coordinate(rng)); };
  int hits = 0;
  for (int n = 0; n < 20000; ++n) {
    const std::array<Vec3, 3> p{lattice_point(), lattice_point(), lattice_point()};
    const std::array<Vec3, 3> q{lattice_point(), lattice_point(), lattice_point()};
    const bool expected = edge_based_triangles_intersect(p, q);
    ASSERT_EQ(intersect(p, q), expected) << n;
    ASSERT_EQ(intersect(q, p), expected) << n;
    hits += expected;
  }
  EXPECT_GT(hits, 2000);
  EXPECT_LT(hits, 18000);
}

TEST(SegmentIntersectsTriangle, matches_rational_cramer_reference) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> coordinate(-2, 2);
  auto lattice_point = [&] { return Vec3(coordinate(rng), coordinate(rng), coordinate(rng)); };
  int checked = 0, hits = 0;
  for (int n = 0; n < 20000; ++n) {
    const Vec3 a = lattice_point(), b = lattice_point(), t0 = lattice_point(), t1 = lattice_point(),
               t2 = lattice_point();
    const int expected = rational_segment_triangle(a, b, t0, t1, t2);
    if (expected < 0) continue;
    ASSERT_EQ(segment_intersects_triangle(a, b, t0, t1, t2), expected == 1) << n;
    ASSERT_EQ(segment_intersects_triangle(b, a, t2, t1, t0), expected == 1) << n;
    ++checked;
    hits += expected;
  }
  EXPECT_GT(checked, 10000);
  EXPECT_GT(hits, 1000);
}

// ---------------------------------------------------------------------------------------------------
// count_intersecting_pairs

struct Mesh {
  std::vector<Vec3> v;
  std::vector<Tri> t;
};

std::size_t brute_force_pairs(const Mesh& a, const Mesh& b) {
  std::size_t count = 0;
  for (const Tri& s : a.t) {
    for (const Tri& r : b.t)
      count += triangles_intersect(a.v[s[0]], a.v[s[1]], a.v[s[2]], b.v[r[0]], b.v[r[1]], b.v[r[2]]);
  }
  return count;
}

Mesh random_soup(unsigned seed, int triangles, double size) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> centre(0.0, 1.0), offset(-size, size);
  Mesh m;
  for (int k = 0; k < triangles; ++k) {
    const Vec3 c(centre(rng), centre(rng), centre(rng));
    for (int i = 0; i < 3; ++i) m.v.push_back(c + Vec3(offset(rng), offset(rng), offset(rng)));
    m.t.push_back({3 * k, 3 * k + 1, 3 * k + 2});
  }
  return m;
}

Mesh lattice_soup(unsigned seed, int triangles) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> coordinate(0, 4);
  Mesh m;
  for (int k = 0; k < triangles; ++k) {
    for (int i = 0; i < 3; ++i) m.v.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
    m.t.push_back({3 * k, 3 * k + 1, 3 * k + 2});
  }
  return m;
}

// n x n unit cells in the plane z = height, each split along its (i, j)-(i+1, j+1) diagonal.
Mesh flat_grid(int n, double height) {
  Mesh m;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) m.v.emplace_back(i, j, height);
  }
  auto id = [n](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      m.t.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.t.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return m;
}

TEST(CountIntersectingPairs, matches_brute_force_on_random_soups) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const Mesh a = random_soup(seed, 200, 0.15), b = random_soup(seed + 100, 200, 0.15);
    const std::size_t expected = brute_force_pairs(a, b);
    EXPECT_GT(expected, 50u) << "soups too sparse to test anything";
    EXPECT_EQ(count_intersecting_pairs(a.v, a.t, b.v, b.t), expected) << seed;
    EXPECT_EQ(count_intersecting_pairs(b.v, b.t, a.v, a.t), expected) << seed;
  }
}

TEST(CountIntersectingPairs, matches_brute_force_on_lattice_soups_with_touching_and_degenerate_triangles) {
  for (unsigned seed : {4u, 5u}) {
    const Mesh a = lattice_soup(seed, 200), b = lattice_soup(seed + 100, 200);
    const std::size_t expected = brute_force_pairs(a, b);
    EXPECT_GT(expected, 1000u);
    EXPECT_EQ(count_intersecting_pairs(a.v, a.t, b.v, b.t), expected) << seed;
  }
}

TEST(CountIntersectingPairs, parallel_grids_1e_9_apart_do_not_intersect) {
  const Mesh a = flat_grid(20, 0.0), b = flat_grid(20, 1e-9);
  EXPECT_EQ(count_intersecting_pairs(a.v, a.t, b.v, b.t), 0u);
  // Closing the gap makes every triangle touch its copy and its neighbours.
  const Mesh c = flat_grid(20, 0.0);
  EXPECT_GE(count_intersecting_pairs(a.v, a.t, c.v, c.t), a.t.size());
}

// The copy rotated by 90 degrees about the line y = k + 1/2, z = 0 lies in the plane y = k + 1/2 and
// meets the grid along that line. Only cell row k of each mesh reaches it, where every cell's two
// triangles cover x in [i, i + 1/2] and [i + 1/2, i + 1]: 2n intervals tiling [0, n] in both meshes.
// Two closed intervals of that tiling meet iff they are equal or adjacent (touching at one point, where
// both triangles' edges cross the line): 2n + 2 (2n - 1) = 6n - 2 pairs.
TEST(CountIntersectingPairs, grid_and_its_copy_rotated_about_a_line_in_its_plane) {
  const int n = 12, k = 5;
  const Mesh a = flat_grid(n, 0.0);
  Mesh b = a;
  const double y0 = k + 0.5;
  for (Vec3& p : b.v) p = Vec3(p.x(), y0 - p.z(), p.y() - y0);  // (y, z) -> (-z, y) about (y0, 0)
  EXPECT_EQ(count_intersecting_pairs(a.v, a.t, b.v, b.t), static_cast<std::size_t>(6 * n - 2));
  EXPECT_EQ(count_intersecting_pairs(a.v, a.t, b.v, b.t), brute_force_pairs(a, b));
}

TEST(CountIntersectingPairs, empty_meshes_have_no_pairs) {
  const Mesh a = flat_grid(3, 0.0);
  EXPECT_EQ(count_intersecting_pairs(a.v, a.t, {}, {}), 0u);
  EXPECT_EQ(count_intersecting_pairs({}, {}, a.v, a.t), 0u);
}

TEST(CountIntersectingPairs, index_outside_the_vertex_list_throws) {
  const Mesh a = flat_grid(2, 0.0);
  Mesh b = a;
  b.t.back()[2] = static_cast<int>(b.v.size());
  EXPECT_THROW(count_intersecting_pairs(a.v, a.t, b.v, b.t), std::out_of_range);
}

}  // namespace
}  // namespace drench
