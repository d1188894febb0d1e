// The independent leak verifier: its exact point-triangle decision against the exact truth of the CCD
// benchmark queries, hand-made touches and near misses, and the per-particle counting of
// verify_no_leaks over scenes of several bodies.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "drench/coupling/leak_verifier.hpp"
#include "drench/io/ccd_queries.hpp"
#include "test_support.hpp"

namespace drench {
namespace {

using test::static_triangle;

bool touch(const PointTriangleMotion& m) {
  return exact_point_triangle_touch(m.p0, m.a0, m.b0, m.c0, m.p1, m.a1, m.b1, m.c1);
}

// The unit right triangle in the plane z = 0.
const Vec3 kA(0, 0, 0), kB(1, 0, 0), kC(0, 1, 0);

// ---------------------------------------------------------------------------------------------------------
// Benchmark queries with exact ground truth (Wang et al. 2021, handcrafted vertex-face set).

TEST(ExactPointTriangleTouch, agrees_with_exact_truth_of_every_ccd_query) {
  const std::filesystem::path folder = test::ccd_query_folder();
  if (!std::filesystem::is_directory(folder))
    GTEST_SKIP() << "CCD query folder " << folder << " is absent; nothing to check";
  const std::vector<std::filesystem::path> files = test::ccd_query_files();
  ASSERT_FALSE(files.empty()) << "no .csv files in " << folder;

  int queries = 0, positives = 0, missed = 0, conservative = 0;
  const auto start = std::chrono::steady_clock::now();
  for (const auto& file : files) {
    const std::vector<CcdQuery> qs = read_ccd_queries(file.string());
    EXPECT_FALSE(qs.empty()) << file;
    int file_conservative = 0;
    for (std::size_t i = 0; i < qs.size(); ++i) {
      const bool t = touch(qs[i].motion);
      if (qs[i].truth && !t) {
        ++missed;
        ADD_FAILURE() << "exact verifier missed a true touch: " << file.filename() << " query " << i;
      }
      if (!qs[i].truth && t) ++file_conservative;
      positives += qs[i].truth;
    }
    if (file_conservative > 0)
      std::cout << "[ leak-verifier ] " << file.filename().string() << ": " << file_conservative
                << " conservative answers (touch on a truth=0 query)\n";
    queries += static_cast<int>(qs.size());
    conservative += file_conservative;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << "[ leak-verifier ] " << queries << " queries, " << positives << " true touches, " << missed
            << " missed, " << conservative << " conservative, " << 1e6 * seconds / std::max(queries, 1)
            << " us per query\n";
  RecordProperty("queries", queries);
  RecordProperty("conservative", conservative);
  EXPECT_GT(positives, 0) << "no true touches: the no-miss check would be empty";
  EXPECT_EQ(missed, 0);
  // Conservative answers are allowed only where the subdivision depth runs out (contact closer than
  // about 2^-30 of the window); on these files that must stay rare.
  EXPECT_LE(conservative, 10) << "the exact verifier answered 'touch' on " << conservative
                              << " queries whose exact truth is 0";
}

// ---------------------------------------------------------------------------------------------------------
// Hand-made decisions.

TEST(ExactPointTriangleTouch, crossing_the_face_is_a_touch) {
  EXPECT_TRUE(touch(static_triangle(Vec3(0.25, 0.25, 1), Vec3(0.25, 0.25, -1), kA, kB, kC)));
  // Oblique, and with the triangle moving through a waiting point.
  EXPECT_TRUE(touch(static_triangle(Vec3(0.1, 0.2, 0.5), Vec3(0.3, 0.1, -0.25), kA, kB, kC)));
  const Vec3 up(0, 0, 2);
  const Vec3 p(0.2, 0.3, 1);
  EXPECT_TRUE(touch({p, kA, kB, kC, p, kA + up, kB + up, kC + up}));
}

TEST(ExactPointTriangleTouch, near_miss_at_1e_minus_12_is_not_a_touch) {
  const double gap = 1e-12;
  // Beyond edge x = 0 by 1e-12, straight down through the plane.
  EXPECT_FALSE(touch(static_triangle(Vec3(-gap, 0.25, 1), Vec3(-gap, 0.25, -1), kA, kB, kC)));
  // Beyond the hypotenuse x + y = 1.
  EXPECT_FALSE(
      touch(static_triangle(Vec3(0.5 + gap, 0.5 + gap, 1), Vec3(0.5 + gap, 0.5 + gap, -1), kA, kB, kC)));
  // Beyond the vertex at the origin.
  EXPECT_FALSE(touch(static_triangle(Vec3(-gap, -gap, 1), Vec3(-gap, -gap, -1), kA, kB, kC)));
  // Passing 1e-12 above the face, parallel to it.
  EXPECT_FALSE(touch(static_triangle(Vec3(-1, 0.25, gap), Vec3(2, 0.25, gap), kA, kB, kC)));
  // Ending 1e-12 short of the face.
  EXPECT_FALSE(touch(static_triangle(Vec3(0.25, 0.25, 1), Vec3(0.25, 0.25, gap), kA, kB, kC)));
  // The same without the gap: touches.
  EXPECT_TRUE(touch(static_triangle(Vec3(0, 0.25, 1), Vec3(0, 0.25, -1), kA, kB, kC)));
  EXPECT_TRUE(touch(static_triangle(Vec3(0.5, 0.5, 1), Vec3(0.5, 0.5, -1), kA, kB, kC)));
  EXPECT_TRUE(touch(static_triangle(Vec3(0, 0, 1), Vec3(0, 0, -1), kA, kB, kC)));
  EXPECT_TRUE(touch(static_triangle(Vec3(-1, 0.25, 0), Vec3(2, 0.25, 0), kA, kB, kC)));
}

TEST(ExactPointTriangleTouch, touch_exactly_at_t1_is_a_touch) {
  // The point arrives on the face, on an edge and on a vertex exactly at the end of the window.
  EXPECT_TRUE(touch(static_triangle(Vec3(0.25, 0.25, 1), Vec3(0.25, 0.25, 0), kA, kB, kC)));
  EXPECT_TRUE(touch(static_triangle(Vec3(0.5, 0, 1), Vec3(0.5, 0, 0), kA, kB, kC)));
  EXPECT_TRUE(touch(static_triangle(Vec3(1, 0, 1), Vec3(1, 0, 0), kA, kB, kC)));
  // The triangle arrives at a resting point exactly at t = 1.
  const Vec3 up(0, 0, 0.5);
  const Vec3 p(0.25, 0.25, 0.5);
  EXPECT_TRUE(touch({p, kA, kB, kC, p, kA + up, kB + up, kC + up}));
  // And at t = 0: a point that starts on the face touches.
  EXPECT_TRUE(touch(static_triangle(Vec3(0.25, 0.25, 0), Vec3(0.25, 0.25, 1), kA, kB, kC)));
}

TEST(ExactPointTriangleTouch, degenerate_triangles_and_coplanar_motion) {
  // A zero-area triangle (a segment) crossed through its middle, and missed beside it.
  const Vec3 a(0, 0, 0), b(1, 0, 0), mid(0.5, 0, 0);
  EXPECT_TRUE(touch(static_triangle(Vec3(0.25, 0, 1), Vec3(0.25, 0, -1), a, b, mid)));
  EXPECT_FALSE(touch(static_triangle(Vec3(0.25, 0.125, 1), Vec3(0.25, 0.125, -1), a, b, mid)));
  // Motion inside the triangle's plane, into the triangle and beside it.
  EXPECT_TRUE(touch(static_triangle(Vec3(-1, 0.25, 0), Vec3(0.25, 0.25, 0), kA, kB, kC)));
  EXPECT_FALSE(touch(static_triangle(Vec3(-1, 0.25, 0), Vec3(-0.25, 0.25, 0), kA, kB, kC)));
  EXPECT_FALSE(touch(static_triangle(Vec3(-0.5, -0.5, 0), Vec3(2, -0.5, 0), kA, kB, kC)));
  // A triangle that collapses to a segment at t = 1/2 exactly while the point crosses that segment.
  const Vec3 c0(0.25, 1, 0), c1(0.25, -1, 0);
  const Vec3 p0(0.75, 0, 0.5), p1(0.75, 0, -0.5);
  EXPECT_TRUE(touch({p0, a, b, c0, p1, a, b, c1}));
  const Vec3 q0(0.75, 0.25, 0.5), q1(0.75, 0.25, -0.5);  // the triangle has shrunk away from it
  EXPECT_FALSE(touch({q0, a, b, c0, q1, a, b, c1}));
}

TEST(ExactPointTriangleTouch, invariant_under_swapping_triangle_vertices_and_translation) {
  const PointTriangleMotion m = static_triangle(Vec3(0.5, 0.5, 1), Vec3(0.5, 0.5, -1), kA, kB, kC);
  EXPECT_TRUE(touch(m));
  EXPECT_TRUE(exact_point_triangle_touch(m.p0, m.c0, m.a0, m.b0, m.p1, m.c1, m.a1, m.b1));
  EXPECT_TRUE(exact_point_triangle_touch(m.p0, m.b0, m.a0, m.c0, m.p1, m.b1, m.a1, m.c1));
  const Vec3 d(1024, -3, 0.125);
  EXPECT_TRUE(exact_point_triangle_touch(m.p0 + d, m.a0 + d, m.b0 + d, m.c0 + d, m.p1 + d, m.a1 + d, m.b1 + d,
                                         m.c1 + d));
  // A near miss beyond the hypotenuse stays a miss in every vertex order.
  const double gap = std::ldexp(1.0, -40);
  const Vec3 q0(0.5 + gap, 0.5, 1), q1(0.5 + gap, 0.5, -1);
  EXPECT_FALSE(exact_point_triangle_touch(q0, kA, kB, kC, q1, kA, kB, kC));
  EXPECT_FALSE(exact_point_triangle_touch(q0, kC, kA, kB, q1, kC, kA, kB));
  EXPECT_FALSE(exact_point_triangle_touch(q0, kB, kA, kC, q1, kB, kA, kC));
}

// ---------------------------------------------------------------------------------------------------------
// verify_no_leaks over scenes.

struct Body {
  std::vector<Vec3> x0, x1;
  std::vector<double> w;
  std::vector<Tri> tris;
  BodyView view() const { return {x0, x1, w, tris}; }
};

Body particles(const std::vector<std::pair<Vec3, Vec3>>& paths) {
  Body b;
  for (const auto& [p0, p1] : paths) b.x0.push_back(p0), b.x1.push_back(p1), b.w.push_back(1.0);
  return b;
}

// A static 2 by 2 grid of unit quads (8 triangles) in the plane z = height, from (x, y) = origin.
Body static_grid(double height, double ox = 0, double oy = 0) {
  Body b;
  for (int j = 0; j <= 2; ++j)
    for (int i = 0; i <= 2; ++i) b.x0.push_back(Vec3(ox + i, oy + j, height));
  b.x1 = b.x0;
  b.w.assign(b.x0.size(), 0.0);
  auto v = [](int i, int j) { return j * 3 + i; };
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 2; ++i) {
      b.tris.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
      b.tris.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
    }
  return b;
}

LeakReport verify(const std::vector<Body>& bodies) {
  std::vector<BodyView> views;
  for (const Body& b : bodies) views.push_back(b.view());
  return verify_no_leaks(views);
}

TEST(VerifyNoLeaks, counts_each_leaking_particle_once_over_several_bodies) {
  // Two particle bodies, two meshes stacked at z = 0 and z = -1 (and one beside them).
  std::vector<Body> bodies;
  bodies.push_back(particles({
      {Vec3(0.5, 0.25, 1), Vec3(0.5, 0.25, -2)},  // 0: through both meshes, inside a triangle
      {Vec3(1, 1, 1), Vec3(1, 1, -0.5)},          // 1: through the shared centre vertex of mesh 0 only
      {Vec3(0.5, 1.5, 1), Vec3(0.5, 1.5, 0.5)},   // 2: stops above
      {Vec3(1, 0.5, 0.5), Vec3(1, 0.5, -1)},      // 3: through a shared edge, ends exactly on mesh 1
  }));
  bodies.push_back(static_grid(0.0));
  bodies.push_back(particles({
      {Vec3(0.25, 0.75, 0.5), Vec3(0.25, 0.75, 0.25)},  // 0: stops above
      {Vec3(1.5, 0.5, -0.5), Vec3(1.5, 0.5, 0.5)},      // 1: up through mesh 0
      {Vec3(-1, -1, 1), Vec3(3, 3, 1)},                 // 2: far above
      {Vec3(5.5, 0.5, 1), Vec3(5.5, 0.5, -1)},          // 3: through the mesh beside
  }));
  bodies.push_back(static_grid(-1.0));
  bodies.push_back(static_grid(0.0, 5.0, 0.0));

  const LeakReport r = verify(bodies);
  EXPECT_EQ(r.leaks, 5);
  std::vector<std::pair<int, int>> leaking = r.leaking;
  std::sort(leaking.begin(), leaking.end());
  const std::vector<std::pair<int, int>> expected = {{0, 0}, {0, 1}, {0, 3}, {2, 1}, {2, 3}};
  EXPECT_EQ(leaking, expected);
  EXPECT_EQ(static_cast<long>(r.leaking.size()), r.leaks);
  EXPECT_GE(r.pairs_tested, r.leaks);
}

// Regression: the verifier's floating-point filter once took the plane distance |n . P| / |n| at face
// value. On a thin triangle (small |n|) its rounding error exceeds a tiny crossing's motion, and the
// filter cleared particles that pass straight through the face. Each crossing here goes through the
// interior of a randomly oriented sliver (sine of its sharpest angle about 1e-8) by 1e-12 either side.
TEST(VerifyNoLeaks, tiny_crossings_of_thin_triangles_are_leaks) {
  std::mt19937_64 rng(2718);
  std::uniform_real_distribution<double> u(0.2, 0.8);
  int missed = 0, total = 0;
  for (int k = 0; k < 400; ++k) {
    const Vec3 a = test::random_vec(rng, -1, 1), b = test::random_vec(rng, -1, 1);
    const Vec3 side = (b - a).cross(test::random_vec(rng, -1, 1)).normalized();
    const Vec3 c = a + u(rng) * (b - a) + 1e-8 * (b - a).norm() * side;
    const Vec3 n = (b - a).cross(c - a).normalized();
    const Vec3 q = a + 0.3 * (b - a) + 0.4 * (c - a);  // inside, up to rounding
    Body tri;
    tri.x0 = tri.x1 = {a, b, c};
    tri.w = {0, 0, 0};
    tri.tris = {{0, 1, 2}};
    const Body p = particles({{q + 1e-12 * n, q - 1e-12 * n}});
    ++total;
    // Only cases the exact test confirms as crossings count (rounding may put q just off the sliver).
    if (!exact_point_triangle_touch(p.x0[0], a, b, c, p.x1[0], a, b, c)) continue;
    missed += verify({p, tri}).leaks == 0;
  }
  EXPECT_EQ(missed, 0) << "of " << total << " crossings";
}

TEST(VerifyNoLeaks, no_leak_when_nothing_crosses_and_order_does_not_matter) {
  std::vector<Body> bodies;
  bodies.push_back(static_grid(0.0));
  bodies.push_back(particles({{Vec3(0.5, 0.5, 1), Vec3(0.5, 0.5, 1e-12)},
                              {Vec3(-1e-12, 0.5, 1), Vec3(-1e-12, 0.5, -1)},
                              {Vec3(1.5, 1.5, -1), Vec3(1.5, 1.5, -0.5)}}));
  LeakReport r = verify(bodies);
  EXPECT_EQ(r.leaks, 0);
  EXPECT_TRUE(r.leaking.empty());
  // A leak appears when the first particle goes on to the plane.
  bodies[1].x1[0] = Vec3(0.5, 0.5, 0);
  r = verify(bodies);
  EXPECT_EQ(r.leaks, 1);
  ASSERT_EQ(r.leaking.size(), 1u);
  EXPECT_EQ(r.leaking[0], std::make_pair(1, 0));
  // Bodies in the other order: the same particle, now in body 0.
  std::swap(bodies[0], bodies[1]);
  r = verify(bodies);
  EXPECT_EQ(r.leaks, 1);
  ASSERT_EQ(r.leaking.size(), 1u);
  EXPECT_EQ(r.leaking[0], std::make_pair(0, 0));
}

TEST(VerifyNoLeaks, moving_meshes_and_empty_scenes) {
  // A mesh that moves up through resting particles leaks each of them once.
  Body mesh = static_grid(-0.5);
  for (Vec3& x : mesh.x1) x.z() = 0.5;
  std::vector<std::pair<Vec3, Vec3>> paths;
  for (int k = 0; k < 10; ++k) {
    const Vec3 p(0.1 + 0.18 * k, 0.1 + 0.17 * k, 0.0);
    paths.push_back({p, p});
  }
  paths.push_back({Vec3(0.5, 0.5, 0.75), Vec3(0.5, 0.5, 0.75)});  // above the end: no leak
  std::vector<Body> bodies = {particles(paths), mesh};
  const LeakReport r = verify(bodies);
  EXPECT_EQ(r.leaks, 10);
  // No triangles, or no particles: nothing to count.
  EXPECT_EQ(verify({particles(paths)}).leaks, 0);
  EXPECT_EQ(verify({mesh}).leaks, 0);
  EXPECT_EQ(verify({}).leaks, 0);
}

}  // namespace
}  // namespace drench
