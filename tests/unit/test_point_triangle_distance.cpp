// Closest point on a triangle: the seven feature regions, their boundaries, degenerate triangles, and two
// independent references (dense sampling of the triangle, and exact rational arithmetic).
#include <gtest/gtest.h>

#include <array>
#include <boost/multiprecision/cpp_int.hpp>
#include <cmath>
#include <random>
#include <vector>

#include "drench/geometry/point_triangle_distance.hpp"
#include "test_support.hpp"

namespace drench {
namespace {

using test::min_sine;
using test::random_vec;

using Rational = boost::multiprecision::cpp_rational;

// Exact squared distance from p to the closed triangle (a, b, c), in rational arithmetic: every double
// converts to a rational exactly, so this is the true answer for the inputs as stored.
struct Q3 {
  Rational x, y, z;
};
Q3 exact(const Vec3& v) {
  return {Rational(v[0]), Rational(v[1]), Rational(v[2])};
}
// Named functions, not operators: an operator* taking a Rational would be tried (and fail to compile) for
// every Eigen product in this file.
Q3 minus(const Q3& a, const Q3& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
Q3 scaled(const Rational& s, const Q3& a) {
  return {s * a.x, s * a.y, s * a.z};
}
Rational dot(const Q3& a, const Q3& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}

Rational exact_segment_distance2(const Q3& p, const Q3& a, const Q3& b) {
  const Q3 ab = minus(b, a), ap = minus(p, a);
  const Rational len2 = dot(ab, ab);
  Rational s = 0;
  if (len2 != 0) s = std::clamp(Rational(dot(ap, ab) / len2), Rational(0), Rational(1));
  const Q3 d = minus(ap, scaled(s, ab));
  return dot(d, d);
}

double exact_distance(const Vec3& pd, const Vec3& ad, const Vec3& bd, const Vec3& cd) {
  const Q3 p = exact(pd), a = exact(ad), b = exact(bd), c = exact(cd);
  const Q3 e1 = minus(b, a), e2 = minus(c, a), w = minus(p, a);
  const Rational g11 = dot(e1, e1), g12 = dot(e1, e2), g22 = dot(e2, e2);
  const Rational det = g11 * g22 - g12 * g12;  // zero exactly when the triangle has zero area
  if (det != 0) {
    const Rational r1 = dot(e1, w), r2 = dot(e2, w);
    const Rational s = (g22 * r1 - g12 * r2) / det, t = (g11 * r2 - g12 * r1) / det;
    if (s >= 0 && t >= 0 && s + t <= 1) {
      const Q3 d = minus(minus(w, scaled(s, e1)), scaled(t, e2));
      return std::sqrt(dot(d, d).convert_to<double>());
    }
  }
  const Rational d2 = std::min(
      {exact_segment_distance2(p, a, b), exact_segment_distance2(p, b, c), exact_segment_distance2(p, c, a)});
  return std::sqrt(d2.convert_to<double>());
}

// The weights are non-negative, sum to 1, and reproduce the returned point; the distance is |p - point|.
void expect_consistent(const ClosestPoint& cp, const Vec3& p, const Vec3& x0, const Vec3& x1,
                       const Vec3& x2) {
  const double scale = std::max({x0.norm(), x1.norm(), x2.norm(), p.norm(), 1e-300});
  // A few units of roundoff below zero are tolerated here; exact non-negativity is the contract, and its
  // one known violation has its own test (PointTriangleDistanceThin).
  constexpr double kSlack = 4 * kUnitRoundoff;
  EXPECT_GE(cp.barycentric[0], -kSlack);
  EXPECT_GE(cp.barycentric[1], -kSlack);
  EXPECT_GE(cp.barycentric[2], -kSlack);
  EXPECT_NEAR(cp.barycentric.sum(), 1.0, 4e-16);
  const Vec3 from_weights = cp.barycentric[0] * x0 + cp.barycentric[1] * x1 + cp.barycentric[2] * x2;
  EXPECT_LE((from_weights - cp.point).norm(), 4e-16 * scale);
  EXPECT_NEAR(cp.distance, (p - cp.point).norm(), 4e-16 * scale);
}

TEST(PointTriangleDistance, random_points_never_beaten_by_dense_sampling) {
  std::mt19937_64 rng(20240611);
  constexpr int kN = 160;  // samples per edge: a grid of (kN+1)(kN+2)/2 points of the triangle
  for (int trial = 0; trial < 120; ++trial) {
    const Vec3 x0 = random_vec(rng, -1, 1), x1 = random_vec(rng, -1, 1), x2 = random_vec(rng, -1, 1);
    const double lmax = std::max({(x1 - x0).norm(), (x2 - x0).norm(), (x2 - x1).norm()});
    for (int k = 0; k < 4; ++k) {
      const Vec3 p = random_vec(rng, -1.5, 1.5);
      const ClosestPoint cp = closest_point_on_triangle(p, x0, x1, x2);
      double sampled = std::numeric_limits<double>::infinity();
      for (int i = 0; i <= kN; ++i)
        for (int j = 0; i + j <= kN; ++j) {
          const double b1 = double(i) / kN, b2 = double(j) / kN;
          sampled = std::min(sampled, (p - ((1 - b1 - b2) * x0 + b1 * x1 + b2 * x2)).norm());
        }
      SCOPED_TRACE(testing::Message() << "trial " << trial << " point " << k);
      // Every sample is a point of the triangle: none may be closer than the reported distance...
      EXPECT_GE(sampled, cp.distance - 1e-14);
      // ...and every point of the triangle lies within one grid cell (diameter <= lmax / kN) of a sample.
      EXPECT_LE(sampled, cp.distance + lmax / kN + 1e-14);
      expect_consistent(cp, p, x0, x1, x2);
    }
  }
}

TEST(PointTriangleDistance, random_well_shaped_triangles_match_exact_rational_distance) {
  std::mt19937_64 rng(777);
  int checked = 0;
  while (checked < 3000) {
    const Vec3 x0 = random_vec(rng, -1, 1), x1 = random_vec(rng, -1, 1), x2 = random_vec(rng, -1, 1);
    if (min_sine(x0, x1, x2) < 0.05) continue;  // thin triangles are covered by their own tests
    // Half the points near the plane, where the face and edge regions meet.
    Vec3 p = random_vec(rng, -1.5, 1.5);
    if (checked % 2) {
      const Vec3 n = (x1 - x0).cross(x2 - x0).normalized();
      p -= (p - x0).dot(n) * n * (1 - 1e-3);
    }
    const ClosestPoint cp = closest_point_on_triangle(p, x0, x1, x2);
    const double ref = exact_distance(p, x0, x1, x2);
    ASSERT_NEAR(cp.distance, ref, 2e-15 + 1e-15 * ref) << "case " << checked;
    expect_consistent(cp, p, x0, x1, x2);
    ++checked;
  }
}

// Triangle x0 = (0,0,0), x1 = (2,0,0), x2 = (0,2,0) in the plane z = 0; one point in each of the seven
// Voronoi regions, with its closest point worked out by hand.
struct RegionCase {
  const char* name;
  Vec3 p;
  Vec3 closest;
  Vec3 weights;
  Feature feature;
};

TEST(PointTriangleDistance, each_of_the_seven_feature_regions_has_the_analytic_answer) {
  const Vec3 x0(0, 0, 0), x1(2, 0, 0), x2(0, 2, 0);
  const std::vector<RegionCase> cases = {
      {"face", {0.5, 0.5, 0.75}, {0.5, 0.5, 0}, {0.5, 0.25, 0.25}, Feature::face},
      {"face below", {0.25, 1.0, -3.0}, {0.25, 1.0, 0}, {0.375, 0.125, 0.5}, Feature::face},
      {"edge01", {1.5, -1.0, 0.5}, {1.5, 0, 0}, {0.25, 0.75, 0}, Feature::edge01},
      {"edge12", {1.5, 1.5, 0.25}, {1, 1, 0}, {0, 0.5, 0.5}, Feature::edge12},
      {"edge20", {-1.0, 0.5, -0.5}, {0, 0.5, 0}, {0.75, 0, 0.25}, Feature::edge20},
      {"vertex0", {-1.0, -2.0, 0.5}, {0, 0, 0}, {1, 0, 0}, Feature::vertex0},
      {"vertex1", {3.0, -1.0, 0.25}, {2, 0, 0}, {0, 1, 0}, Feature::vertex1},
      {"vertex2", {-1.0, 3.0, -0.25}, {0, 2, 0}, {0, 0, 1}, Feature::vertex2},
  };
  for (const RegionCase& c : cases) {
    SCOPED_TRACE(c.name);
    const ClosestPoint cp = closest_point_on_triangle(c.p, x0, x1, x2);
    const double expected = (c.p - c.closest).norm();
    EXPECT_EQ(cp.feature, c.feature);
    EXPECT_NEAR(cp.distance, expected, 1e-15 * expected);
    EXPECT_LE((cp.point - c.closest).norm(), 1e-15);
    EXPECT_LE((cp.barycentric - c.weights).lpNorm<Eigen::Infinity>(), 1e-15);
    expect_consistent(cp, c.p, x0, x1, x2);
  }
}

TEST(PointTriangleDistance, feature_regions_survive_a_rigid_motion) {
  // The same seven cases after a rotation and a translation: the distance is a geometric quantity.
  const Vec3 x0(0, 0, 0), x1(2, 0, 0), x2(0, 2, 0);
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const Vec3 shift(0.3, -1.7, 2.9);
  auto rigid = [&](const Vec3& v) -> Vec3 { return r * v + shift; };
  const std::vector<Vec3> points = {{0.5, 0.5, 0.75},  {1.5, -1.0, 0.5},  {1.5, 1.5, 0.25},
                                    {-1.0, 0.5, -0.5}, {-1.0, -2.0, 0.5}, {3.0, -1.0, 0.25},
                                    {-1.0, 3.0, -0.25}};
  for (const Vec3& p : points) {
    const ClosestPoint flat = closest_point_on_triangle(p, x0, x1, x2);
    const ClosestPoint moved = closest_point_on_triangle(rigid(p), rigid(x0), rigid(x1), rigid(x2));
    EXPECT_EQ(moved.feature, flat.feature);
    EXPECT_NEAR(moved.distance, flat.distance, 1e-14);
    EXPECT_NEAR(moved.distance, exact_distance(rigid(p), rigid(x0), rigid(x1), rigid(x2)), 4e-15);
    EXPECT_LE((moved.point - rigid(flat.point)).norm(), 1e-14);
  }
}

// Points at +-1e-12 around every vertex and edge (in the plane, out of it, and at a height): the region
// the code picks may flip from one side to the other, but the distance must stay continuous (1-Lipschitz)
// and correct to a few units of roundoff.
TEST(PointTriangleDistance, offsets_of_1e_12_around_vertices_and_edges_stay_continuous_and_exact) {
  const std::array<std::array<Vec3, 3>, 2> triangles = {{
      {Vec3(0.3, -0.2, 0.1), Vec3(1.3, 0.4, -0.2), Vec3(0.1, 0.9, 0.5)},  // generic, in 3D
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.9, 0.3, 0)},                  // obtuse at x2
  }};
  constexpr double kOffset = 1e-12;
  for (const auto& tri : triangles) {
    const Vec3& x0 = tri[0];
    const Vec3& x1 = tri[1];
    const Vec3& x2 = tri[2];
    const Vec3 n = (x1 - x0).cross(x2 - x0).normalized();
    // Anchors: the three vertices, and points at 1/2 and 1/3 of every edge.
    std::vector<Vec3> anchors = {x0, x1, x2};
    for (int e = 0; e < 3; ++e) {
      const Vec3& a = tri[e];
      const Vec3& b = tri[(e + 1) % 3];
      anchors.push_back(0.5 * (a + b));
      anchors.push_back(a + (b - a) / 3.0);
    }
    std::vector<Vec3> directions;
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j)
        for (int k = -1; k <= 1; ++k)
          if (i || j || k) directions.push_back(Vec3(i, j, k).normalized());
    for (const Vec3& e : std::array<Vec3, 3>{x1 - x0, x2 - x1, x0 - x2}) {
      const Vec3 out = e.cross(n).normalized();  // in-plane, pointing out of the triangle
      directions.push_back(out);
      directions.push_back(-out);
      directions.push_back(e.normalized());
    }
    int count = 0;
    for (const Vec3& anchor : anchors)
      for (double height : {0.0, 1e-12, -0.5, 0.25})
        for (const Vec3& dir : directions)
          for (double sign : {1.0, -1.0}) {
            const Vec3 base = anchor + height * n;
            const Vec3 p = base + sign * kOffset * dir;
            const ClosestPoint cp = closest_point_on_triangle(p, x0, x1, x2);
            const ClosestPoint at_base = closest_point_on_triangle(base, x0, x1, x2);
            const double ref = exact_distance(p, x0, x1, x2);
            SCOPED_TRACE(testing::Message() << "anchor " << anchor.transpose() << " height " << height
                                            << " offset " << (sign * kOffset * dir).transpose());
            ASSERT_NEAR(cp.distance, ref, 1e-15 * std::max(ref, 1.0));
            // Continuity across the region boundary: the distance function is 1-Lipschitz.
            ASSERT_LE(std::abs(cp.distance - at_base.distance), (p - base).norm() + 2e-15);
            expect_consistent(cp, p, x0, x1, x2);
            ++count;
          }
    EXPECT_GT(count, 1000);
  }
}

TEST(PointTriangleDistance, zero_area_collinear_triangle_is_its_longest_segment) {
  const Vec3 d(1, 2, 3);
  const Vec3 o(-1, 0.5, 2);
  // Collinear in exact arithmetic (integer multiples of d, exactly representable): the middle vertex in
  // every one of the three positions.
  const std::vector<std::array<Vec3, 3>> triangles = {
      {o, o + d, o + 3 * d}, {o + d, o, o + 3 * d}, {o, o + 3 * d, o + d}, {o + 3 * d, o + 2 * d, o}};
  const Vec3 lo = o, hi = o + 3 * d;
  std::mt19937_64 rng(99);
  for (const auto& tri : triangles) {
    for (int k = 0; k < 400; ++k) {
      const Vec3 p = random_vec(rng, -4, 12);
      // Analytic answer: the distance to the segment [lo, hi].
      const double s = std::clamp((p - lo).dot(hi - lo) / (hi - lo).squaredNorm(), 0.0, 1.0);
      const double expected = (p - (lo + s * (hi - lo))).norm();
      const ClosestPoint cp = closest_point_on_triangle(p, tri[0], tri[1], tri[2]);
      ASSERT_NEAR(cp.distance, expected, 1e-14 * std::max(expected, 1.0)) << "point " << p.transpose();
      expect_consistent(cp, p, tri[0], tri[1], tri[2]);
    }
    // Points exactly on the segment, between and at the vertices.
    for (double s : {0.0, 0.25, 1.0 / 3, 0.5, 2.0 / 3, 1.0}) {
      const Vec3 p = lo + s * (hi - lo);
      const ClosestPoint cp = closest_point_on_triangle(p, tri[0], tri[1], tri[2]);
      EXPECT_NEAR(cp.distance, 0.0, 1e-14) << "s = " << s;
    }
  }
  // Two coincident vertices: also a segment.
  const Vec3 a(0.5, -0.5, 1), b(2, 1, 0);
  const Vec3 p(1, 3, -2);
  const double s = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
  const double expected = (p - (a + s * (b - a))).norm();
  for (const auto& tri : std::vector<std::array<Vec3, 3>>{{a, a, b}, {a, b, a}, {b, a, a}}) {
    const ClosestPoint cp = closest_point_on_triangle(p, tri[0], tri[1], tri[2]);
    EXPECT_NEAR(cp.distance, expected, 1e-14);
    expect_consistent(cp, p, tri[0], tri[1], tri[2]);
  }
}

TEST(PointTriangleDistance, all_three_vertices_equal_is_a_point) {
  const Vec3 x(1.25, -2.5, 3.75);
  std::mt19937_64 rng(5);
  for (int k = 0; k < 200; ++k) {
    const Vec3 p = x + random_vec(rng, -2, 2) * (k % 2 ? 1.0 : 1e-9);
    const ClosestPoint cp = closest_point_on_triangle(p, x, x, x);
    EXPECT_EQ(cp.point, x);
    EXPECT_NEAR(cp.distance, (p - x).norm(), 1e-16 * (p - x).norm());
    expect_consistent(cp, p, x, x, x);
  }
  const ClosestPoint on = closest_point_on_triangle(x, x, x, x);
  EXPECT_EQ(on.distance, 0.0);
}

// Needle x0 = (0,0,0), x1 = (1,0,0), x2 = (1, eps, 0): edge 12 has length eps. Points whose answer is
// analytic whatever eps is: above and below the needle, beyond its tip, beside its long edges.
TEST(PointTriangleDistance, needle_triangle_one_edge_tiny_away_from_its_inside) {
  for (double eps : {1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-13, 1e-16}) {
    SCOPED_TRACE(testing::Message() << "eps " << eps);
    const Vec3 x0(0, 0, 0), x1(1, 0, 0), x2(1, eps, 0);
    struct Case {
      Vec3 p;
      double expected;
    };
    const std::vector<Case> cases = {
        {{0.5, 0, 1}, 1.0},          // straight above the long edge 01
        {{0.25, 0, -2}, 2.0},        // below it
        {{0.5, -1e-3, 0}, 1e-3},     // beside edge 01, in the plane
        {{-3, 4, 0}, 5.0},           // beyond the tip x0
        {{-0.6, 0, 0.8}, 1.0},       // beyond the tip x0, off the plane
        {{4, 0, -4}, 5.0},           // beyond x1
        {{1.6, eps, 0.8}, 1.0},      // beyond x2
        {{1, 0.5 * eps, 0.5}, 0.5},  // above the tiny edge
        {{0.5, 0, 0}, 0.0},          // on the needle's long edge 01
        {{1, 0.5 * eps, 0}, 0.0},    // on the tiny edge
    };
    for (const Case& c : cases) {
      const ClosestPoint cp = closest_point_on_triangle(c.p, x0, x1, x2);
      EXPECT_NEAR(cp.distance, c.expected, 1e-14 * std::max(c.expected, 1.0)) << "p " << c.p.transpose();
      expect_consistent(cp, c.p, x0, x1, x2);
    }
  }
}

// ---------------------------------------------------------------------------------------------------------
// Thin triangles (regression): region tests built from dot products once lost accuracy like (1/sine)^2 on
// triangles whose sharpest angle has a sine between 1e-12 and 1e-3, e.g. p = (0.75, 2e-9, 0) inside
// x0 = (0,0,0), x1 = (1,0,0), x2 = (1, 1e-8, 0) came out at distance 0.05. The inside test now uses signed
// sub-triangle areas.
// ---------------------------------------------------------------------------------------------------------
TEST(PointTriangleDistanceThin, needle_point_inside_reports_distance_0_05) {
  const Vec3 x0(0, 0, 0), x1(1, 0, 0), x2(1, 1e-8, 0);
  const Vec3 p(0.75, 2e-9, 0);  // inside: at x = 0.75 the needle spans 0 <= y <= 7.5e-9
  ASSERT_EQ(exact_distance(p, x0, x1, x2), 0.0);
  const ClosestPoint cp = closest_point_on_triangle(p, x0, x1, x2);
  EXPECT_NEAR(cp.distance, 0.0, 1e-14);
  EXPECT_LE((cp.point - p).norm(), 1e-14);
}

TEST(PointTriangleDistanceThin, needle_point_on_long_edge_reports_half_the_needle_width) {
  // Same cause, smaller effect: the point lies on edge 20 of a needle of width 1e-10 and is classified
  // into the region of edge 01, so the answer is off by the needle's half-width.
  const Vec3 x0(0, 0, 0), x1(1, 0, 0), x2(1, 1e-10, 0);
  const Vec3 p(0.5, 0.5e-10, 0);
  ASSERT_EQ(exact_distance(p, x0, x1, x2), 0.0);
  EXPECT_NEAR(closest_point_on_triangle(p, x0, x1, x2).distance, 0.0, 1e-14);
}

TEST(PointTriangleDistanceThin, needle_triangle_points_inside_and_near_match_exact_distance) {
  std::mt19937_64 rng(31337);
  std::uniform_real_distribution<double> u(-0.1, 1.1), v(-1, 2);
  for (double eps : {1e-3, 1e-5, 1e-7, 1e-9, 1e-11}) {
    const Vec3 x0(0, 0, 0), x1(1, 0, 0), x2(1, eps, 0);
    double worst = 0;
    Vec3 worst_p = Vec3::Zero();
    for (int k = 0; k < 2000; ++k) {
      const Vec3 p(u(rng), eps * v(rng), k % 2 ? 0.0 : eps * v(rng));
      const double err =
          std::abs(closest_point_on_triangle(p, x0, x1, x2).distance - exact_distance(p, x0, x1, x2));
      if (err > worst) {
        worst = err;
        worst_p = p;
      }
    }
    EXPECT_LE(worst, 1e-14) << "needle eps " << eps << ": worst error at p = (" << worst_p[0] << ", "
                            << worst_p[1] << ", " << worst_p[2] << ")";
  }
}

TEST(PointTriangleDistanceThin, thin_triangle_random_points_match_exact_distance) {
  // Cap-shaped slivers: x2 sits at height eps over a random point of edge 01.
  std::mt19937_64 rng(4242);
  std::uniform_real_distribution<double> u(0, 1);
  for (double eps : {1e-3, 1e-5, 1e-7, 1e-9}) {
    double worst = 0;
    for (int k = 0; k < 1000; ++k) {
      const Vec3 x0 = random_vec(rng, 0, 1), x1 = random_vec(rng, 0, 1);
      const Vec3 side = (x1 - x0).cross(random_vec(rng, -1, 1)).normalized();
      const Vec3 x2 = x0 + u(rng) * (x1 - x0) + eps * side;
      double b1 = u(rng), b2 = u(rng);
      if (b1 + b2 > 1) b1 = 1 - b1, b2 = 1 - b2;
      const Vec3 p = x0 + b1 * (x1 - x0) + b2 * (x2 - x0);  // on the triangle, up to rounding
      worst = std::max(
          worst, std::abs(closest_point_on_triangle(p, x0, x1, x2).distance - exact_distance(p, x0, x1, x2)));
    }
    // Documented accuracy on slivers: the normal of a sliver is only known to about u / sin(angle) in
    // double precision, so the plane distance is off by up to that much (times the scale, here ~1).
    const double u = std::numeric_limits<double>::epsilon() / 2;
    EXPECT_LE(worst, 1e-14 + 64 * u / eps) << "sliver height " << eps;
  }
}

// Regression: the face branch once computed the first weight as 1 - v - w, a few units of roundoff below
// zero next to edge 12, although the header promises non-negative weights.
TEST(PointTriangleDistanceThin, face_weight_slightly_negative_next_to_edge_12) {
  const Vec3 x0(0.3, -0.2, 0.1), x1(1.3, 0.4, -0.2), x2(0.1, 0.9, 0.5);
  const Vec3 p(1.2999999999995977, 0.40000000000009384, -0.19999999999864748);
  const ClosestPoint cp = closest_point_on_triangle(p, x0, x1, x2);
  EXPECT_GE(cp.barycentric[0], 0.0);
  EXPECT_GE(cp.barycentric[1], 0.0);
  EXPECT_GE(cp.barycentric[2], 0.0);
}

}  // namespace
}  // namespace drench
