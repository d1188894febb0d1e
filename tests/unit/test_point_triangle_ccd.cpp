// Conservative point-triangle CCD: the exact-truth benchmark queries (zero false negatives), the degenerate
// cases that leak in practice (DESIGN.md §1.3), randomized crossings with a known contact time, and the
// query reader's errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "drench/geometry/point_triangle_ccd.hpp"
#include "drench/io/ccd_queries.hpp"
#include "test_support.hpp"

namespace drench {
namespace {

using test::min_sine;
using test::random_vec;
using test::static_triangle;

PointTriangleMotion translated(const PointTriangleMotion& m, const Vec3& d) {
  return {m.p0 + d, m.a0 + d, m.b0 + d, m.c0 + d, m.p1 + d, m.a1 + d, m.b1 + d, m.c1 + d};
}

// The unit right triangle in the plane z = 0, used by most hand-made cases.
const Vec3 kA(0, 0, 0), kB(1, 0, 0), kC(0, 1, 0);

// ---------------------------------------------------------------------------------------------------------
// Benchmark queries with exact ground truth (Wang et al. 2021, handcrafted vertex-face set).

TEST(PointTriangleCcdQueries, every_query_file_has_zero_false_negatives_at_eta_0) {
  const std::filesystem::path folder = test::ccd_query_folder();
  if (!std::filesystem::is_directory(folder))
    GTEST_SKIP() << "CCD query folder " << folder << " is absent; nothing to check";
  const std::vector<std::filesystem::path> files = test::ccd_query_files();
  ASSERT_FALSE(files.empty()) << "no .csv files in " << folder;

  int queries = 0, positives = 0, false_negatives = 0, false_positives = 0;
  for (const auto& file : files) {
    const std::vector<CcdQuery> qs = read_ccd_queries(file.string());
    EXPECT_FALSE(qs.empty()) << file;
    int file_fp = 0;
    for (std::size_t i = 0; i < qs.size(); ++i) {
      const CcdHit h = point_triangle_ccd(qs[i].motion, 0.0);
      if (qs[i].truth && !h.hit) {
        ++false_negatives;
        ADD_FAILURE() << "false negative: " << file.filename() << " query " << i;
      }
      if (!qs[i].truth && h.hit) ++file_fp;
      positives += qs[i].truth;
    }
    std::cout << "[ ccd-queries ] " << file.filename().string() << ": " << qs.size() << " queries, "
              << file_fp << " false positives\n";
    queries += static_cast<int>(qs.size());
    false_positives += file_fp;
  }
  std::cout << "[ ccd-queries ] total: " << queries << " queries, " << positives << " true collisions, "
            << false_negatives << " false negatives, " << false_positives << " false positives\n";
  RecordProperty("queries", queries);
  RecordProperty("false_negatives", false_negatives);
  RecordProperty("false_positives", false_positives);
  EXPECT_GT(positives, 0) << "no true collisions: the zero-false-negative check would be empty";
  EXPECT_EQ(false_negatives, 0);
  EXPECT_LE(false_positives, 60) << "conservative is allowed, this is more than before (49)";
}

// ---------------------------------------------------------------------------------------------------------
// Hand-made cases, each named after what makes it hard.

TEST(PointTriangleCcd, point_exactly_on_shared_edge) {
  // Two triangles sharing edge (0,0,0)-(1,0,0); the point crosses it at its midpoint at t = 0.5. Each
  // closed triangle contains the contact point, so each must report it.
  const Vec3 e0(0, 0, 0), e1(1, 0, 0);
  const std::vector<std::pair<const char*, Vec3>> others = {{"flat", Vec3(0.5, -1, 0)},
                                                            {"folded", Vec3(0.5, -1, -1)}};
  const std::vector<std::pair<Vec3, Vec3>> paths = {
      {Vec3(0.5, 0, 1), Vec3(0.5, 0, -1)},                 // along the normal
      {Vec3(0.375, -0.25, 0.5), Vec3(0.625, 0.25, -0.5)},  // oblique; p(0.5) = (0.5, 0, 0) exactly
  };
  for (const auto& [name, opposite] : others)
    for (const auto& [p0, p1] : paths) {
      SCOPED_TRACE(testing::Message()
                   << name << " pair, path " << p0.transpose() << " -> " << p1.transpose());
      const CcdHit h1 = point_triangle_ccd(static_triangle(p0, p1, e0, e1, Vec3(0.5, 1, 0)), 0.0);
      const CcdHit h2 = point_triangle_ccd(static_triangle(p0, p1, e1, e0, opposite), 0.0);
      EXPECT_TRUE(h1.hit);
      EXPECT_TRUE(h2.hit);
      EXPECT_LE(h1.t, 0.5);
      EXPECT_LE(h2.t, 0.5);
    }
  // The point slides along the shared edge itself: in both triangles' planes, on both boundaries.
  const Vec3 p0(-0.5, 0, 0), p1(1.5, 0, 0);  // reaches e0 at t = 0.25
  for (const Vec3& third : {Vec3(0.5, 1, 0), Vec3(0.5, -1, -1)}) {
    const CcdHit h = point_triangle_ccd(static_triangle(p0, p1, e0, e1, third), 0.0);
    EXPECT_TRUE(h.hit);
    EXPECT_LE(h.t, 0.25);
  }
}

TEST(PointTriangleCcd, point_exactly_on_shared_vertex) {
  // A fan of six triangles around the vertex at the origin, once flat and once as a pyramid; the point
  // passes exactly through the shared vertex at t = 0.5. Every triangle of the fan contains it.
  const Vec3 p0(-0.25, 0.125, 0.5), p1(0.25, -0.125, -0.5);
  for (double rim_height : {0.0, -0.3}) {
    int hits = 0;
    for (int k = 0; k < 6; ++k) {
      const double a0 = k * std::numbers::pi / 3, a1 = (k + 1) * std::numbers::pi / 3;
      const Vec3 r0(std::cos(a0), std::sin(a0), rim_height), r1(std::cos(a1), std::sin(a1), rim_height);
      const CcdHit h = point_triangle_ccd(static_triangle(p0, p1, Vec3::Zero(), r0, r1), 0.0);
      EXPECT_TRUE(h.hit) << "triangle " << k << ", rim height " << rim_height;
      EXPECT_LE(h.t, 0.5);
      hits += h.hit;
    }
    EXPECT_GE(hits, 1) << "the point passed through the fan without touching any triangle";
  }
  // The shared vertex is the one that moves: the point waits at (0.25, 0.25, 0) and vertex c sweeps
  // through it at t = 0.5, for both triangles that share c.
  const Vec3 wait(0.25, 0.25, 0);
  const Vec3 c0(0.25, 0.25, 1), c1(0.25, 0.25, -1);
  for (const Vec3& other : {Vec3(1, 0, 0), Vec3(0, 1, 0)}) {
    const PointTriangleMotion m{wait, kA, other, c0, wait, kA, other, c1};
    const CcdHit h = point_triangle_ccd(m, 0.0);
    EXPECT_TRUE(h.hit);
    EXPECT_LE(h.t, 0.5);
  }
}

TEST(PointTriangleCcd, motion_inside_triangle_plane) {
  // The coplanarity cubic vanishes identically: only the in-plane geometry can decide.
  const CcdHit through = point_triangle_ccd(static_triangle({-1, 0.25, 0}, {2, 0.25, 0}, kA, kB, kC), 0.0);
  EXPECT_TRUE(through.hit);
  EXPECT_LE(through.t, 1.0 / 3);  // enters at x = 0

  // In the plane, parallel to edge AB at distance 0.1 outside it, and parallel to the hypotenuse.
  const double off = 0.1 / std::sqrt(2.0);
  const std::vector<std::pair<Vec3, Vec3>> beside = {
      {{-1, -0.1, 0}, {2, -0.1, 0}},
      {{1.5 + off, -0.5 + off, 0}, {-0.5 + off, 1.5 + off, 0}},
  };
  for (const auto& [p0, p1] : beside) {
    EXPECT_FALSE(point_triangle_ccd(static_triangle(p0, p1, kA, kB, kC), 0.0).hit) << p0.transpose();
    EXPECT_FALSE(point_triangle_ccd(static_triangle(p0, p1, kA, kB, kC), 0.05).hit) << p0.transpose();
    // The band is what decides: widen it past 0.1 and the same path must hit.
    EXPECT_TRUE(point_triangle_ccd(static_triangle(p0, p1, kA, kB, kC), 0.11).hit) << p0.transpose();
  }
}

TEST(PointTriangleCcd, start_coplanar) {
  // The point starts inside the triangle at t = 0, then the two separate.
  const Vec3 p(0.25, 0.25, 0);
  const PointTriangleMotion leaving{p, kA, kB, kC, Vec3(0.25, 0.25, -1), kA, kB, kC};
  const CcdHit h = point_triangle_ccd(leaving, 0.0);
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 0.0);
  // The triangle lifts off instead, tilting as it goes.
  const PointTriangleMotion lift{p, kA, kB, kC, p, Vec3(0, 0, 1), Vec3(1, 0, 2), Vec3(0, 1, 0.5)};
  const CcdHit h2 = point_triangle_ccd(lift, 0.0);
  EXPECT_TRUE(h2.hit);
  EXPECT_EQ(h2.t, 0.0);
  // Nothing moves at all.
  const CcdHit h3 = point_triangle_ccd(static_triangle(p, p, kA, kB, kC), 0.0);
  EXPECT_TRUE(h3.hit);
  EXPECT_EQ(h3.t, 0.0);
}

TEST(PointTriangleCcd, triangle_collapses_to_zero_area) {
  // In-plane collapse: vertex c sweeps from (0.5, 1, 0) to (0.5, -1, 0); at t = 0.5 the triangle is the
  // segment [0, 1] x {0} x {0}, exactly when the point crosses the plane at (0.25, 0, 0).
  const PointTriangleMotion flat{Vec3(0.25, 0, 1),  kA, kB, Vec3(0.5, 1, 0),
                                 Vec3(0.25, 0, -1), kA, kB, Vec3(0.5, -1, 0)};
  const CcdHit h = point_triangle_ccd(flat, 0.0);
  EXPECT_TRUE(h.hit);
  EXPECT_LE(h.t, 0.5);
  // Out-of-plane collapse: the triangle's plane turns about edge AB and the triangle is a segment at
  // t = 0.5. The coplanarity cubic is 3 (t - 0.5)^2: a double root that touches zero without changing
  // sign, the case root finders lose.
  const PointTriangleMotion turning{Vec3(0.25, -0.5, 0.5), kA, kB, Vec3(0.5, 0.5, 1),
                                    Vec3(0.25, 0.5, -0.5), kA, kB, Vec3(0.5, -0.5, -1)};
  const CcdHit h2 = point_triangle_ccd(turning, 0.0);
  EXPECT_TRUE(h2.hit);
  EXPECT_LE(h2.t, 0.5);
  // The collapsed triangle beside the point: at t = 0.5 the segment ends at x = 1; a point crossing at
  // (1.5, 0, 0) never touches.
  const PointTriangleMotion beside{Vec3(1.5, -0.5, 0.5), kA, kB, Vec3(0.5, 0.5, 1),
                                   Vec3(1.5, 0.5, -0.5), kA, kB, Vec3(0.5, -0.5, -1)};
  EXPECT_FALSE(point_triangle_ccd(beside, 0.0).hit);
}

TEST(PointTriangleCcd, root_exactly_at_t0) {
  // The only contact is at t = 0: the point starts on edge AB, or on vertex B, and moves away.
  for (const Vec3& start : {Vec3(0.5, 0, 0), kB}) {
    const CcdHit h = point_triangle_ccd(static_triangle(start, start + Vec3(0.5, -0.5, 1), kA, kB, kC), 0.0);
    EXPECT_TRUE(h.hit) << start.transpose();
    EXPECT_EQ(h.t, 0.0);
  }
}

TEST(PointTriangleCcd, root_exactly_at_t1) {
  // The only contact is at t = 1: the point arrives on the face, on vertex B, or the triangle arrives
  // at a resting point.
  const CcdHit face = point_triangle_ccd(static_triangle({0.25, 0.25, 1}, {0.25, 0.25, 0}, kA, kB, kC), 0.0);
  EXPECT_TRUE(face.hit);
  EXPECT_LE(face.t, 1.0);
  const CcdHit vertex = point_triangle_ccd(static_triangle({2, 1, 1}, kB, kA, kB, kC), 0.0);
  EXPECT_TRUE(vertex.hit);
  const Vec3 up(0, 0, 1), p(0.25, 0.25, 1);
  const CcdHit arriving = point_triangle_ccd({p, kA, kB, kC, p, kA + up, kB + up, kC + up}, 0.0);
  EXPECT_TRUE(arriving.hit);
  // Stopping one part in 1e9 short of the face is not a contact.
  EXPECT_FALSE(point_triangle_ccd(static_triangle({0.25, 0.25, 1}, {0.25, 0.25, 1e-9}, kA, kB, kC), 0.0).hit);
}

TEST(PointTriangleCcd, point_and_triangle_move_fast_together) {
  // Same large velocity for all four points, 0.01 apart along the normal: the relative motion is zero.
  for (const Vec3& v : {Vec3(1e3, -2e3, 5e2), Vec3(-3e6, 1e6, 2e6)}) {
    const Vec3 p(0.25, 0.25, 0.01);
    const PointTriangleMotion m{p, kA, kB, kC, p + v, kA + v, kB + v, kC + v};
    EXPECT_FALSE(point_triangle_ccd(m, 0.0).hit) << v.transpose();
    EXPECT_FALSE(point_triangle_ccd(m, 1e-3).hit) << v.transpose();
    EXPECT_TRUE(point_triangle_ccd(m, 0.02).hit) << v.transpose();  // the gap is inside this band
  }
}

TEST(PointTriangleCcd, fast_particle_10x) {
  // Thickness h = 0.01; the point moves 10 h in one window, straight through the face, crossing the
  // plane at t* = 0.5 and entering the band |z| <= h at t = 0.4.
  constexpr double kH = 0.01;
  const PointTriangleMotion m = static_triangle({0.3, 0.2, 5 * kH}, {0.3, 0.2, -5 * kH}, kA, kB, kC);
  const CcdHit plane = point_triangle_ccd(m, 0.0);
  EXPECT_TRUE(plane.hit);
  EXPECT_LE(plane.t, 0.5);
  EXPECT_GE(plane.t, 0.5 - 1e-6);
  const CcdHit band = point_triangle_ccd(m, kH);
  EXPECT_TRUE(band.hit);
  EXPECT_LE(band.t, 0.4);
  EXPECT_GE(band.t, 0.4 - 1e-6);
  // The same with the triangle moving up to meet the point: relative motion 10 h, t* = 0.5 again.
  const Vec3 up(0, 0, 4 * kH);
  const PointTriangleMotion meet{Vec3(0.3, 0.2, 5 * kH),  kA,      kB,      kC,
                                 Vec3(0.3, 0.2, -1 * kH), kA + up, kB + up, kC + up};
  const CcdHit h = point_triangle_ccd(meet, 0.0);
  EXPECT_TRUE(h.hit);
  EXPECT_LE(h.t, 0.5);
  EXPECT_GE(h.t, 0.5 - 1e-6);
}

TEST(PointTriangleCcd, near_miss_by_1e_3) {
  // The point crosses the plane 1e-3 outside edge AB (and, separately, outside vertex B).
  for (const Vec3& at : {Vec3(0.5, -1e-3, 0), Vec3(1 + 1e-3, 0, 0)}) {
    const PointTriangleMotion m = static_triangle(at + Vec3(0, 0, 1), at - Vec3(0, 0, 1), kA, kB, kC);
    EXPECT_FALSE(point_triangle_ccd(m, 0.0).hit) << at.transpose();
    EXPECT_FALSE(point_triangle_ccd(m, 1e-4).hit) << at.transpose();
    EXPECT_TRUE(point_triangle_ccd(m, 1e-2).hit) << at.transpose();
  }
}

TEST(PointTriangleCcd, eta_band) {
  // The point comes down onto the face (from either side) and stops 0.5 eta or 2 eta short of it.
  constexpr double kEta = 1e-3;
  for (double side : {1.0, -1.0}) {
    const Vec3 start(0.25, 0.25, side);
    EXPECT_TRUE(
        point_triangle_ccd(static_triangle(start, {0.25, 0.25, side * 0.5 * kEta}, kA, kB, kC), kEta).hit)
        << "side " << side;
    EXPECT_FALSE(
        point_triangle_ccd(static_triangle(start, {0.25, 0.25, side * 2 * kEta}, kA, kB, kC), kEta).hit)
        << "side " << side;
  }
  // The band is around the closed triangle, not only its plane: stopping 0.5 eta outside vertex B.
  EXPECT_TRUE(point_triangle_ccd(static_triangle({3, 0, 0}, {1 + 0.5 * kEta, 0, 0}, kA, kB, kC), kEta).hit);
  EXPECT_FALSE(point_triangle_ccd(static_triangle({3, 0, 0}, {1 + 2 * kEta, 0, 0}, kA, kB, kC), kEta).hit);
}

TEST(PointTriangleCcd, translated_far_from_origin) {
  const PointTriangleMotion crossing = static_triangle({0.3, 0.2, 1}, {0.3, 0.2, -1}, kA, kB, kC);
  const PointTriangleMotion beside = static_triangle({0.5, -0.1, 1}, {0.5, -0.1, -1}, kA, kB, kC);
  const PointTriangleMotion moving{Vec3(0.3, 0.2, 1),  kA, kB, kC, Vec3(0.5, 0.1, -0.5),
                                   Vec3(0.1, 0, 0.25), kB, kC};
  ASSERT_TRUE(point_triangle_ccd(crossing, 0.0).hit);
  ASSERT_TRUE(point_triangle_ccd(moving, 0.0).hit);
  ASSERT_FALSE(point_triangle_ccd(beside, 0.0).hit);
  for (double shift : {1e3, -1e3, 1e5}) {
    const Vec3 d = Vec3::Constant(shift);
    EXPECT_TRUE(point_triangle_ccd(translated(crossing, d), 0.0).hit) << shift;
    EXPECT_TRUE(point_triangle_ccd(translated(moving, d), 0.0).hit) << shift;
    EXPECT_FALSE(point_triangle_ccd(translated(beside, d), 0.0).hit) << shift;
    EXPECT_FALSE(point_triangle_ccd(translated(beside, d), 0.05).hit) << shift;
  }
}

// ---------------------------------------------------------------------------------------------------------
// Randomized properties, fixed seeds.

// A random triangle motion and a point that passes through a known interior point of it at a known t*,
// crossing transversally. Triangles stay reasonably shaped (sine of the sharpest angle >= 0.05 at t*):
// thin ones have their own test below.
struct Crossing {
  PointTriangleMotion m;
  double t_star;
};

Crossing random_crossing(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  for (;;) {
    const Vec3 a0 = random_vec(rng, -1, 1), b0 = random_vec(rng, -1, 1), c0 = random_vec(rng, -1, 1);
    const Vec3 a1 = a0 + random_vec(rng, -0.5, 0.5), b1 = b0 + random_vec(rng, -0.5, 0.5),
               c1 = c0 + random_vec(rng, -0.5, 0.5);
    const double t = u(rng);
    const Vec3 a = a0 + t * (a1 - a0), b = b0 + t * (b1 - b0), c = c0 + t * (c1 - c0);
    if (min_sine(a, b, c) < 0.05) continue;
    // Weights at least 0.05 each: the contact point is well inside.
    double w1 = u(rng), w2 = u(rng);
    if (w1 + w2 > 1) w1 = 1 - w1, w2 = 1 - w2;
    w1 = 0.05 + 0.85 * w1, w2 = 0.05 + 0.85 * w2;
    if (w1 + w2 > 0.95) continue;
    const double w0 = 1 - w1 - w2;
    const Vec3 q = w0 * a + w1 * b + w2 * c;
    const Vec3 q_velocity = w0 * (a1 - a0) + w1 * (b1 - b0) + w2 * (c1 - c0);
    const Vec3 n = (b - a).cross(c - a).normalized();
    const Vec3 v = random_vec(rng, -2, 2);
    if (std::abs((v - q_velocity).dot(n)) < 0.1) continue;  // transversal: no grazing contact
    return {{q - t * v, a0, b0, c0, q + (1 - t) * v, a1, b1, c1}, t};
  }
}

TEST(PointTriangleCcdProperty, random_crossings_of_the_interior_all_hit_no_later_than_t_star) {
  std::mt19937_64 rng(271828);
  int late = 0, missed = 0;
  for (int k = 0; k < 4000; ++k) {
    const Crossing c = random_crossing(rng);
    const CcdHit h = point_triangle_ccd(c.m, 0.0);
    if (!h.hit) ++missed;
    if (h.hit && h.t > c.t_star + 1e-12) ++late;
    ASSERT_TRUE(h.hit && h.t <= c.t_star + 1e-12)
        << "case " << k << ": hit " << h.hit << " t " << h.t << " t* " << c.t_star;
    EXPECT_GE(h.t, 0.0);
  }
  EXPECT_EQ(missed, 0);
  EXPECT_EQ(late, 0);
}

// point_triangle_boxes_apart against the test point_triangle_ccd makes first, written out as it is there
// (boxes of the motion relative to a, inflated by eta + 8 u times the largest relative coordinate).
bool boxes_apart_reference(const PointTriangleMotion& m, double eta) {
  const Vec3 P0 = m.p0 - m.a0, B0 = m.b0 - m.a0, C0 = m.c0 - m.a0;
  const Vec3 P1 = m.p1 - m.a1, B1 = m.b1 - m.a1, C1 = m.c1 - m.a1;
  const double scale =
      std::max({P0.lpNorm<Eigen::Infinity>(), P1.lpNorm<Eigen::Infinity>(), B0.lpNorm<Eigen::Infinity>(),
                B1.lpNorm<Eigen::Infinity>(), C0.lpNorm<Eigen::Infinity>(), C1.lpNorm<Eigen::Infinity>()});
  Aabb tri;
  for (const Vec3& v : {Vec3(Vec3::Zero()), B0, B1, C0, C1}) tri.add(v);
  tri.inflate(eta + 8 * kUnitRoundoff * scale);
  return !tri.overlaps(swept_box(P0, P1));
}

TEST(PointTriangleBoxesApart, answers_as_the_ccds_own_first_test_on_random_and_touching_motions) {
  std::mt19937_64 rng(314159);
  std::uniform_real_distribution<double> eta(0, 0.3);
  std::uniform_int_distribution<int> grid(-8, 8);
  auto on_grid = [&]() -> Vec3 {
    return Vec3(grid(rng), grid(rng), grid(rng)) / 8;
  };  // exact ties are common
  int apart = 0, overlap = 0;
  for (int k = 0; k < 20000; ++k) {
    PointTriangleMotion m;
    Vec3* v[8] = {&m.p0, &m.a0, &m.b0, &m.c0, &m.p1, &m.a1, &m.b1, &m.c1};
    for (Vec3* x : v) *x = k % 2 ? on_grid() : Vec3(random_vec(rng, -1, 1) + Vec3::Constant(k % 3 ? 0 : 1e6));
    const double e = k % 4 == 1 ? 0.0 : eta(rng);
    const bool want = boxes_apart_reference(m, e);
    ASSERT_EQ(point_triangle_boxes_apart(m, e), want) << "case " << k;
    (want ? apart : overlap)++;
    if (want) {
      EXPECT_FALSE(point_triangle_ccd(m, e).hit) << "case " << k;
    }
  }
  EXPECT_GT(apart, 2000);
  EXPECT_GT(overlap, 2000);
}

TEST(PointTriangleBoxesApart, a_nan_or_infinite_coordinate_never_gives_apart_where_the_ccd_test_does_not) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const PointTriangleMotion far = static_triangle(Vec3(5, 5, 5), Vec3(5, 5, 6), kA, kB, kC);
  ASSERT_TRUE(point_triangle_boxes_apart(far, 0.1));
  for (double bad : {nan, inf, -inf})
    for (int which = 0; which < 8; ++which)
      for (int k = 0; k < 3; ++k) {
        PointTriangleMotion m = far;
        Vec3* v[8] = {&m.p0, &m.a0, &m.b0, &m.c0, &m.p1, &m.a1, &m.b1, &m.c1};
        (*v[which])[k] = bad;
        if (point_triangle_boxes_apart(m, 0.1)) {
          EXPECT_TRUE(boxes_apart_reference(m, 0.1)) << which << " " << k;
        }
      }
}

TEST(PointTriangleCcdProperty, random_trajectories_parallel_to_the_plane_at_height_d_never_hit) {
  // The triangle translates rigidly; relative to it the point moves parallel to its plane at height d,
  // so it never comes closer than d. Any eta < d must give no hit.
  std::mt19937_64 rng(314159);
  std::uniform_real_distribution<double> u(0, 1);
  int hits = 0;
  for (int k = 0; k < 4000;) {
    const Vec3 a0 = random_vec(rng, -1, 1), b0 = random_vec(rng, -1, 1), c0 = random_vec(rng, -1, 1);
    if (min_sine(a0, b0, c0) < 0.05) continue;
    ++k;
    const Vec3 n = (b0 - a0).cross(c0 - a0).normalized();
    const Vec3 shift = random_vec(rng, -3, 3);
    auto in_plane = [&](const Vec3& v) -> Vec3 { return v - v.dot(n) * n; };
    const Vec3 r0 = in_plane(random_vec(rng, -2, 2)), r1 = in_plane(random_vec(rng, -2, 2));
    const double d = (k % 2 ? 1 : -1) * (0.02 + 0.5 * u(rng));
    const double eta = std::abs(d) * 0.5 * u(rng);
    const PointTriangleMotion m{a0 + r0 + d * n,         a0,         b0,         c0,
                                a0 + shift + r1 + d * n, a0 + shift, b0 + shift, c0 + shift};
    const CcdHit h = point_triangle_ccd(m, eta);
    hits += h.hit;
    EXPECT_FALSE(h.hit) << "case " << k << ": height " << d << ", eta " << eta;
  }
  EXPECT_EQ(hits, 0);
}

TEST(PointTriangleCcdProperty, distance_lower_bound_is_below_the_distance_and_close_to_it) {
  // Points at a known distance |h| from well-shaped triangles: over the face (p = q + h n).
  std::mt19937_64 rng(1618);
  std::uniform_real_distribution<double> u(0, 1);
  int checked = 0;
  while (checked < 5000) {
    const Vec3 a = random_vec(rng, -1, 1), b = random_vec(rng, -1, 1), c = random_vec(rng, -1, 1);
    if (min_sine(a, b, c) < 0.05) continue;
    double w1 = u(rng), w2 = u(rng);
    if (w1 + w2 > 1) w1 = 1 - w1, w2 = 1 - w2;
    const Vec3 n = (b - a).cross(c - a).normalized();
    const double h = (checked % 3 == 0) ? 0.0 : 2 * u(rng) - 1;
    const Vec3 p = a + w1 * (b - a) + w2 * (c - a) + h * n;
    const double lb = point_triangle_distance_lower_bound(p, a, b, c);
    // The constructed point carries a few units of roundoff, hence 1e-15 of slack above |h|.
    ASSERT_LE(lb, std::abs(h) + 1e-15) << "case " << checked;
    ASSERT_GE(lb, std::abs(h) - 1e-9) << "case " << checked;  // and it is a useful bound
    ++checked;
  }
  // Degenerate triangles: a segment and a point.
  EXPECT_LE(point_triangle_distance_lower_bound({0.5, 1, 0}, kA, kB, Vec3(0.5, 0, 0)), 1.0);
  EXPECT_GE(point_triangle_distance_lower_bound({0.5, 1, 0}, kA, kB, Vec3(0.5, 0, 0)), 1.0 - 1e-12);
  EXPECT_LE(point_triangle_distance_lower_bound({3, 4, 0}, kA, kA, kA), 5.0);
  EXPECT_GE(point_triangle_distance_lower_bound({3, 4, 0}, kA, kA, kA), 5.0 - 1e-12);
}

// ---------------------------------------------------------------------------------------------------------
// Thin triangles (regression): point_triangle_distance_lower_bound was once derived from the closest
// point's distance with a margin growing like 1/sine, while that distance's error grows like 1/sine^2 on
// thin triangles; the CCD then pruned intervals that held a contact. Reproduction: triangle
// a = (0,0,0), b = (1,0,0), c = (0.5, 1e-5, 0); point p = (0.7, 1e-6, 0) inside it got a lower bound of
// 1.66e-8, and the point moving (0.7, 1e-6, 1) -> (0.7, 1e-6, -1) was missed at eta = 0.
// ---------------------------------------------------------------------------------------------------------
TEST(PointTriangleCcdThin, lower_bound_exceeds_true_distance_on_thin_triangle) {
  const Vec3 c(0.5, 1e-5, 0), p(0.7, 1e-6, 0);  // p is inside: at x = 0.7 the triangle spans y <= 6e-6
  EXPECT_LE(point_triangle_distance_lower_bound(p, kA, kB, c), 0.0);
}

TEST(PointTriangleCcdThin, thin_triangle_crossing_is_missed) {
  const Vec3 c(0.5, 1e-5, 0);
  const CcdHit crossing =
      point_triangle_ccd(static_triangle({0.7, 1e-6, 1}, {0.7, 1e-6, -1}, kA, kB, c), 0.0);
  EXPECT_TRUE(crossing.hit);
  EXPECT_LE(crossing.t, 0.5);
  const Vec3 p(0.7, 1e-6, 0);  // at rest inside the triangle
  EXPECT_TRUE(point_triangle_ccd(static_triangle(p, p, kA, kB, c), 0.0).hit);
}

TEST(PointTriangleCcdThin, random_crossings_of_thin_triangles_all_hit) {
  // Slivers: c sits at height eps over a random point of edge ab. The point crosses the interior
  // transversally at a known t*. About half of the crossings are missed at eps = 1e-4.
  std::mt19937_64 rng(8675309);
  std::uniform_real_distribution<double> u(0, 1);
  for (double eps : {1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8}) {
    int missed = 0;
    constexpr int kTrials = 500;
    for (int k = 0; k < kTrials; ++k) {
      const Vec3 a = random_vec(rng, 0, 1), b = random_vec(rng, 0, 1);
      const Vec3 side = (b - a).cross(random_vec(rng, -1, 1)).normalized();
      const Vec3 c = a + (0.1 + 0.8 * u(rng)) * (b - a) + eps * side;
      const double w1 = 0.1 + 0.4 * u(rng), w2 = 0.1 + 0.4 * u(rng);  // weights >= 0.1 each
      const Vec3 q = a + w1 * (b - a) + w2 * (c - a);
      const Vec3 n = (b - a).cross(c - a).normalized();
      const Vec3 v = (0.5 + u(rng)) * n + 0.3 * random_vec(rng, -0.5, 0.5);
      const double t = u(rng);
      const CcdHit h = point_triangle_ccd(static_triangle(q - t * v, q + (1 - t) * v, a, b, c), 0.0);
      missed += !(h.hit && h.t <= t + 1e-12);
    }
    EXPECT_EQ(missed, 0) << "sliver height " << eps << ": " << missed << " of " << kTrials
                         << " crossings missed";
  }
}

// ---------------------------------------------------------------------------------------------------------
// read_ccd_queries: malformed input throws std::runtime_error naming the file.

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + "drench_ccd_" + name + ".csv";
  std::ofstream(path) << text;
  return path;
}

// One well-formed query: eight rows of exact rationals, truth 1.
std::string good_rows(int count = 8) {
  std::string s;
  for (int r = 0; r < count; ++r) s += std::to_string(r) + ",1,-3,4,5,2,1\n";
  return s;
}

void expect_throw_naming(const std::string& path, const std::string& also = "") {
  try {
    read_ccd_queries(path);
    ADD_FAILURE() << "no exception for " << path;
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << "message does not name the file: " << what;
    if (!also.empty()) {
      EXPECT_NE(what.find(also), std::string::npos) << "message lacks '" << also << "': " << what;
    }
  }
}

TEST(ReadCcdQueries, well_formed_file_parses_exactly) {
  const std::string path = write_temp("good", "# comment line\n" + good_rows());
  const std::vector<CcdQuery> qs = read_ccd_queries(path);
  ASSERT_EQ(qs.size(), 1u);
  EXPECT_TRUE(qs[0].truth);
  EXPECT_EQ(qs[0].motion.p0, Vec3(0, -0.75, 2.5));
  EXPECT_EQ(qs[0].motion.c0, Vec3(3, -0.75, 2.5));
  EXPECT_EQ(qs[0].motion.p1, Vec3(4, -0.75, 2.5));
  EXPECT_EQ(qs[0].motion.c1, Vec3(7, -0.75, 2.5));
}

TEST(ReadCcdQueries, wrong_field_count_throws_naming_the_file) {
  std::string rows = good_rows();
  rows.replace(rows.find("2,1,-3,4,5,2,1"), 14, "2,1,-3,4,5,2");  // row 3 (line 3): 6 fields
  expect_throw_naming(write_temp("six_fields", rows), ":3");
  std::string eight = good_rows();
  eight.replace(eight.find("5,1,-3,4,5,2,1"), 14, "5,1,-3,4,5,2,1,1");  // line 6: 8 fields
  expect_throw_naming(write_temp("eight_fields", eight), ":6");
}

TEST(ReadCcdQueries, row_count_not_a_multiple_of_8_throws_naming_the_file) {
  expect_throw_naming(write_temp("nine_rows", good_rows(9)));
  expect_throw_naming(write_temp("seven_rows", good_rows(7)));
  expect_throw_naming(write_temp("fifteen_rows", good_rows(15)));
}

TEST(ReadCcdQueries, other_malformed_input_throws_naming_the_file) {
  std::string third = good_rows();
  third.replace(third.find("1,1,-3,4,5,2,1"), 14, "1,3,-3,4,5,2,1");  // 1/3 is not a double
  expect_throw_naming(write_temp("one_third", third), ":2");
  std::string word = good_rows();
  word.replace(word.find("4,1,-3,4,5,2,1"), 14, "x,1,-3,4,5,2,1");
  expect_throw_naming(write_temp("not_a_number", word), ":5");
  std::string truth = good_rows();
  truth.replace(truth.find("7,1,-3,4,5,2,1"), 14, "7,1,-3,4,5,2,0");  // truth differs within a query
  expect_throw_naming(write_temp("mixed_truth", truth));
  expect_throw_naming(testing::TempDir() + "drench_ccd_no_such_file.csv");
}

}  // namespace
}  // namespace drench

namespace {
// A point that slides through the triangle's plane region just outside an edge for the whole window:
// bisection cannot settle it quickly, and with a small interval budget the CCD must give up on the safe
// side (report a hit), never claim separation it did not prove.
TEST(PointTriangleCcdBudget, point_grazing_an_edge_all_window_is_reported_as_hit_when_the_budget_runs_out) {
  drench::PointTriangleMotion m;
  m.a0 = m.a1 = drench::Vec3(0, 0, 0);
  m.b0 = m.b1 = drench::Vec3(1, 0, 0);
  m.c0 = m.c1 = drench::Vec3(0, 1, 0);
  const double eta = 1e-3;
  // In the plane, `gap` beyond the hypotenuse (x + y = 1), moving along it: inside the triangle's box.
  auto graze = [&](double gap) {
    const double off = gap / std::sqrt(2.0);
    m.p0 = drench::Vec3(0.5 + off - 0.4, 0.5 + off + 0.4, 0);
    m.p1 = drench::Vec3(0.5 + off + 0.4, 0.5 + off - 0.4, 0);
  };
  graze(1.001 * eta);
  EXPECT_TRUE(drench::point_triangle_ccd(m, eta, 40, 8).hit);
  // Given the intervals it needs, the exact answer: it stays 4 eta away, beyond the tolerance.
  graze(4 * eta);
  EXPECT_FALSE(drench::point_triangle_ccd(m, eta, 40, 1 << 16).hit);
  EXPECT_TRUE(drench::point_triangle_ccd(m, eta, 40, 4).hit);
}
}  // namespace
