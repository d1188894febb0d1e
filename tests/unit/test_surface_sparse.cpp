// The sparse reconstruction (field and marching cubes over the occupied blocks only) against the dense one
// it replaces, on a frame like the benchmark's: fluid resting on a sagging sheet, drops hanging under it and
// a few stray drops far away (so most of the grid is empty). The sparse field must equal the dense one at
// every node, the surfaces must be the same triangles, and neither may depend on the thread count.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "drench/geometry/triangle_triangle.hpp"
#include "drench/surface/reconstruct.hpp"
#include "drench/surface/scalar_field.hpp"
#include "drench/surface/visibility.hpp"
#include "test_surface_support.hpp"

namespace drench {
namespace {

constexpr double kRadius = 0.0025, kSpacing = 0.005, kGap = 0.001;

double sag(double x, double z) {
  return -0.02 * (1 - 100 * x * x) * (1 - 100 * z * z);
}

struct Frame {
  std::vector<Vec3> particles;
  test::TriMesh cloth;
};

// Jittered particles on and under a sheet sagging by 2 cm over [-0.1, 0.1]^2, plus stray drops 0.2 m off.
Frame sagging_sheet_frame() {
  Frame f;
  f.cloth = test::grid_sheet(40, Vec3::Zero(), Vec3::UnitX(), Vec3::UnitZ(), 0.2, 0.2);
  for (Vec3& v : f.cloth.vertices) v[1] = sag(v[0], v[2]);
  std::mt19937_64 rng(15);
  std::uniform_real_distribution<double> jitter(-0.2 * kSpacing, 0.2 * kSpacing);
  const auto on_sheet = test::lattice(Vec3(-0.06, -0.03, -0.06), Vec3(0.06, 0.03, 0.06), kSpacing,
                                      [](const Vec3&) { return true; });
  for (Vec3 x : on_sheet) {
    x += Vec3(jitter(rng), jitter(rng), jitter(rng));
    const double above = x[1] - sag(x[0], x[2]);
    // A layer resting on the sheet, and a drop hanging under its middle; both keep the gap h.
    const bool rests = above > 2 * kGap && above < 0.02;
    const bool hangs = above < -2 * kGap && (x - Vec3(0, -0.03, 0)).norm() < 0.018;
    if (rests || hangs) f.particles.push_back(x);
  }
  for (int d = 0; d < 5; ++d) f.particles.push_back(Vec3(0.2, 0.2 + 0.004 * d, -0.2 + 0.1 * d));
  return f;
}

ReconstructParams bench_params(bool sparse) {
  ReconstructParams p;
  p.particle_radius = kRadius;
  p.cube_size = 1.6;
  p.smoothing_length = 2;
  p.sparse = sparse;
  return p;
}

// Every triangle as its three corner positions, starting at the smallest corner (orientation kept), sorted:
// equal for two meshes with the same triangles, whatever their numbering.
std::vector<std::array<double, 9>> canonical(const SurfaceMesh& m) {
  std::vector<std::array<double, 9>> out;
  for (const Tri& t : m.triangles) {
    std::array<Vec3, 3> v = {m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]};
    auto less = [](const Vec3& a, const Vec3& b) {
      return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
    };
    const int first = int(std::min_element(v.begin(), v.end(), less) - v.begin());
    std::rotate(v.begin(), v.begin() + first, v.end());
    std::array<double, 9> key;
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a) key[std::size_t(3 * c + a)] = v[std::size_t(c)][a];
    out.push_back(key);
  }
  std::sort(out.begin(), out.end());
  return out;
}

Reconstruction run(const Frame& f, ReconstructParams p, bool contact, int threads) {
  p.contact_aware = contact;
  const int before = omp_get_max_threads();
  omp_set_num_threads(threads);
  Reconstruction r = reconstruct(f.particles, p, f.cloth.vertices, f.cloth.triangles);
  omp_set_num_threads(before);
  return r;
}

// The sparse field against the dense one at every node of a grid around the particles, plain and
// contact-aware, with the same counts of nodes and contributions.
void expect_field_equals_the_dense_field(const Frame& f) {
  FieldParams fp;
  fp.particle_radius = kRadius;
  fp.support = 4 * kRadius;
  const double cell = 1.6 * kRadius;
  NodeGrid g;
  g.cell = cell;
  Aabb box;
  for (const Vec3& x : f.particles) box.add(x);
  g.origin = box.lo - Vec3::Constant(fp.support + 2 * cell);
  const Vec3 n = ((box.hi - box.lo).array() + 2 * (fp.support + 2 * cell)) / cell;
  g.nx = int(std::ceil(n[0])) + 1;
  g.ny = int(std::ceil(n[1])) + 1;
  g.nz = int(std::ceil(n[2])) + 1;
  const ClothVisibility cloth(f.cloth.vertices, f.cloth.triangles, fp.support);
  for (const ClothVisibility* seen : {static_cast<const ClothVisibility*>(nullptr), &cloth}) {
    FieldStats ds, ss;
    const std::vector<float> dense = scalar_field(f.particles, fp, g, seen, 0.5 * cell, &ds);
    const BlockField sparse = scalar_field_sparse(f.particles, fp, g, seen, 0.5 * cell, &ss);
    const std::vector<float> filled = sparse.dense();
    ASSERT_EQ(filled.size(), dense.size());
    std::size_t differ = 0, inside = 0;
    for (std::size_t i = 0; i < dense.size(); ++i) {
      differ += filled[i] != dense[i];
      inside += dense[i] < 0;
    }
    const char* what = seen ? "contact-aware" : "plain";
    EXPECT_EQ(differ, 0u) << what;
    EXPECT_GT(inside, 1000u) << what;
    EXPECT_EQ(ss.computed_nodes, ds.computed_nodes) << what;
    EXPECT_EQ(ss.near_cloth_nodes, ds.near_cloth_nodes) << what;
    EXPECT_EQ(ss.delta_reset_nodes, ds.delta_reset_nodes) << what;
    EXPECT_EQ(ss.tested_contributions, ds.tested_contributions) << what;
    EXPECT_EQ(ss.occluded_contributions, ds.occluded_contributions) << what;
    if (seen) {
      EXPECT_GT(ds.occluded_contributions, 0u);
      EXPECT_GT(ds.delta_reset_nodes, 0u);
    }
    // The stray drops leave most of the grid empty: the blocks hold a small part of it.
    EXPECT_LT(sparse.phi.size(), dense.size() / 4) << what;
  }
}

TEST(SurfaceSparse, field_equals_the_dense_field_at_every_node) {
  expect_field_equals_the_dense_field(sagging_sheet_frame());
}

// A sheet folded along x = 0 into a steep V (two halves of separate meshes, so a walk over the mesh from
// one half cannot reach the other), with fluid inside the fold and under both halves: the hidden particles
// are hidden by a triangle of either half, often one far from the last that hid.
TEST(SurfaceSparse, field_equals_the_dense_field_in_a_fold) {
  Frame f;
  for (const double side : {-1.0, 1.0}) {
    test::TriMesh half =
        test::grid_sheet(20, Vec3(0.05 * side, 0, 0), Vec3::UnitX(), Vec3::UnitZ(), 0.1, 0.2);
    const int offset = int(f.cloth.vertices.size());
    for (Vec3 v : half.vertices) f.cloth.vertices.push_back(Vec3(v[0], 1.5 * std::abs(v[0]) - 0.05, v[2]));
    for (Tri t : half.triangles) f.cloth.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  }
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> jitter(-0.2 * kSpacing, 0.2 * kSpacing);
  for (Vec3 x : test::lattice(Vec3(-0.05, -0.06, -0.04), Vec3(0.05, 0.04, 0.04), kSpacing,
                              [](const Vec3&) { return true; })) {
    x += Vec3(jitter(rng), jitter(rng), jitter(rng));
    // Vertical distance from the fold, which is at least the distance from it.
    const double above = x[1] - (1.5 * std::abs(x[0]) - 0.05);
    if (std::abs(above) > 2 * kGap && above < 0.03 && above > -0.012) f.particles.push_back(x);
  }
  for (int d = 0; d < 5; ++d) f.particles.push_back(Vec3(0.2, 0.2 + 0.004 * d, -0.2 + 0.1 * d));
  expect_field_equals_the_dense_field(f);
}

TEST(SurfaceSparse, surface_is_the_dense_surface) {
  const Frame f = sagging_sheet_frame();
  for (bool contact : {false, true}) {
    const Reconstruction dense = run(f, bench_params(false), contact, 2);
    const Reconstruction sparse = run(f, bench_params(true), contact, 2);
    const char* what = contact ? "contact-aware" : "plain";
    ASSERT_GT(dense.mesh.triangles.size(), 4000u) << what;
    EXPECT_EQ(sparse.mesh.vertices.size(), dense.mesh.vertices.size()) << what;
    EXPECT_EQ(sparse.mesh.triangles.size(), dense.mesh.triangles.size()) << what;
    EXPECT_TRUE(canonical(sparse.mesh) == canonical(dense.mesh)) << what;
    EXPECT_EQ(sparse.stats.repair_passes, dense.stats.repair_passes) << what;
    EXPECT_EQ(sparse.stats.repair_reset_nodes, dense.stats.repair_reset_nodes) << what;
    const test::MeshCheck c = test::check_mesh(sparse.mesh);
    EXPECT_TRUE(c.closed_oriented) << what;
    EXPECT_GT(c.volume, 0) << what;
    EXPECT_GT(sparse.stats.blocks, 0u);
    EXPECT_LT(sparse.stats.stored_nodes, sparse.stats.grid_nodes / 4);
    const std::size_t cuts = count_intersecting_pairs(sparse.mesh.vertices, sparse.mesh.triangles,
                                                      f.cloth.vertices, f.cloth.triangles);
    if (contact) {
      EXPECT_EQ(cuts, 0u);
      EXPECT_EQ(sparse.stats.touching_triangles, 0u);
    } else {
      EXPECT_GT(cuts, 0u) << "the plain surface should cut the sheet on this frame";
    }
  }
}

TEST(SurfaceSparse, mesh_does_not_depend_on_the_thread_count) {
  const Frame f = sagging_sheet_frame();
  for (bool sparse : {true, false})
    for (bool contact : {false, true}) {
      const Reconstruction one = run(f, bench_params(sparse), contact, 1);
      ASSERT_GT(one.mesh.triangles.size(), 4000u);
      for (int threads : {2, 3}) {
        const Reconstruction many = run(f, bench_params(sparse), contact, threads);
        EXPECT_TRUE(many.mesh.vertices == one.mesh.vertices)
            << (sparse ? "sparse" : "dense") << (contact ? " contact-aware, " : " plain, ") << threads;
        EXPECT_TRUE(many.mesh.triangles == one.mesh.triangles)
            << (sparse ? "sparse" : "dense") << (contact ? " contact-aware, " : " plain, ") << threads;
      }
    }
}

}  // namespace
}  // namespace drench
