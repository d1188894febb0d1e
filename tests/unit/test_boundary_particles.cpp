// The boundary-particle baseline's mesh side (src/drench/coupling/boundary_particles.*): the sampling
// lattice, samples that follow the mesh, impulses distributed by weights that sum to one, and corrections
// only for vertices with mass.
#include <gtest/gtest.h>

#include <vector>

#include "drench/coupling/boundary_particles.hpp"

namespace drench {
namespace {

// A unit square in the plane z = 0 as two triangles (diagonal 0-2).
const std::vector<Vec3> kSquare = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
const std::vector<Tri> kTris = {{0, 1, 2}, {0, 2, 3}};

TEST(MeshSamples, lattice_has_vertices_edge_points_and_inner_points_no_coarser_than_the_spacing) {
  // Sides of 1 in 2 segments (1 point each), the diagonal of 1.41 in 3 (2 points), each triangle's inner
  // lattice of 3 steps (1 point): 4 + 4 + 2 + 2.
  const MeshSamples s(kSquare, kTris, 0.5);
  EXPECT_EQ(s.size(), 12u);
  // Spacing 2: the vertices alone (positive control of the count).
  EXPECT_EQ(MeshSamples(kSquare, kTris, 2.0).size(), 4u);
  // No point of the square farther than the spacing from a sample (on a fine probe grid).
  std::vector<double> out;
  const std::vector<Vec3> v(4, Vec3::Zero());
  const MeshSamples fine(kSquare, kTris, 0.1);
  fine.evaluate(kSquare, v, out);
  double worst = 0;
  for (int i = 0; i <= 50; ++i)
    for (int j = 0; j <= 50; ++j) {
      const Vec3 p(i / 50.0, j / 50.0, 0);
      double nearest = 1e9;
      for (size_t k = 0; k < fine.size(); ++k)
        nearest = std::min(nearest, (Vec3(out[6 * k], out[6 * k + 1], out[6 * k + 2]) - p).norm());
      worst = std::max(worst, nearest);
    }
  EXPECT_LT(worst, 0.1);
}

TEST(MeshSamples, samples_follow_the_mesh_and_distribute_every_impulse) {
  const MeshSamples s(kSquare, kTris, 0.5);
  std::vector<Vec3> moved = kSquare, v(4, Vec3(0, 0, 2));
  for (Vec3& x : moved) x += Vec3(0, 0, 3);
  std::vector<double> out;
  s.evaluate(moved, v, out);
  ASSERT_EQ(out.size(), 6 * s.size());
  for (size_t k = 0; k < s.size(); ++k) {
    EXPECT_DOUBLE_EQ(out[6 * k + 2], 3.0);
    EXPECT_DOUBLE_EQ(out[6 * k + 5], 2.0);
  }
  std::vector<double> J(3 * s.size());
  Vec3 total = Vec3::Zero();
  for (size_t k = 0; k < s.size(); ++k) {
    const Vec3 j(0.1 * k, -1.0, 0.5 - 0.05 * k);
    for (int a = 0; a < 3; ++a) J[3 * k + a] = j[a];
    total += j;
  }
  std::vector<Vec3> I(4, Vec3::Zero());
  s.distribute(J, I);
  EXPECT_LT((I[0] + I[1] + I[2] + I[3] - total).norm(), 1e-12);
}

TEST(BoundaryParticleCoupling, impulses_change_free_vertices_only_and_momentum_balances) {
  // Body 0: a fluid (no triangles, no corrections); body 1: the square, vertex 0 pinned.
  const std::vector<Vec3> fluid = {{0.5, 0.5, 0.1}};
  const std::vector<double> fluid_w = {1000.0};
  const std::vector<double> w = {0.0, 10.0, 10.0, 10.0};
  const std::vector<BodyView> bodies = {BodyView{fluid, fluid, fluid_w, {}},
                                        BodyView{kSquare, kSquare, w, kTris}};
  BoundaryParticleCoupling c(2.0);  // the vertices alone: sample k is vertex k
  c.sample_meshes(bodies);
  ASSERT_EQ(c.size(), 4u);
  const std::vector<double> J = {0, 0, -1, 0, 0, -2, 0, 0, 0, 0, 0, -4};
  const std::vector<std::span<const double>> reactions = {J, {}};
  const CouplingResult r = c.couple(bodies, reactions, 0.01);
  EXPECT_TRUE(r.corrections[0].empty());
  ASSERT_EQ(r.corrections[1].size(), 2u);  // vertices 1 and 3; 0 is pinned, 2 got nothing
  EXPECT_EQ(r.corrections[1][0].index, 1);
  EXPECT_LT((r.corrections[1][0].velocity - Vec3(0, 0, -20)).norm(), 1e-12);
  EXPECT_EQ(r.corrections[1][1].index, 3);
  EXPECT_LT((r.corrections[1][1].velocity - Vec3(0, 0, -40)).norm(), 1e-12);
  EXPECT_LT(r.stats.momentum_error, 1e-12);
  const nlohmann::json s = c.summary();
  EXPECT_DOUBLE_EQ(s["fluid_impulse"][2].get<double>(), -7.0);
  EXPECT_DOUBLE_EQ(s["free_vertex_impulse"][2].get<double>(), -6.0);  // the pinned vertex took 1
  EXPECT_EQ(s["windows_with_reactions"], 1);
}

}  // namespace
}  // namespace drench
