// The masses the cloth gives the coupler for a contact impulse (Solver::contact_inverse_masses, issue 13):
// along each vertex's normal, between the lumped mass and the diagonal block of the step's matrix A, and the
// one-ring estimate closer to the exact 1 / (A⁻¹)_ii than the diagonal block, on a sagging (tensioned)
// corner-pinned sheet.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <cmath>
#include <cstdio>
#include <vector>

#include "cloth_sheet.hpp"
#include "solvers/cloth/solver.hpp"

namespace {

using drench::cloth::ContactMass;
using drench::cloth::Params;
using drench::cloth::Solver;

std::vector<Eigen::Vector3d> vertex_normals(const Solver& s) {
  std::vector<Eigen::Vector3d> n(s.size(), Eigen::Vector3d::Zero());
  for (const auto& t : s.triangles()) {
    const auto& x = s.positions();
    const Eigen::Vector3d a = (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]);
    for (int k : t) n[k] += a;
  }
  for (auto& v : n) v.normalize();
  return n;
}

}  // namespace

TEST(ClothContactMass, lumped_before_the_first_step_and_for_the_lumped_model) {
  const Sheet g = sheet(6, 0.3);
  Solver s(g.vertices, g.triangles, Params{});
  s.pin(g.corners());
  EXPECT_EQ(s.contact_inverse_masses(1e-3), s.inverse_masses()) << "no matrix yet";
  for (int k = 0; k < 5; ++k) s.step(1e-3);
  EXPECT_EQ(s.contact_inverse_masses(1e-3, ContactMass::lumped), s.inverse_masses());
  const auto w = s.contact_inverse_masses(1e-3);
  for (int i : g.corners()) EXPECT_EQ(w[i], 0.0) << "pinned vertex " << i;
}

TEST(ClothContactMass, between_lumped_and_diagonal_and_one_ring_closer_to_the_exact_inverse) {
  const Sheet g = sheet(24, 0.3);
  Params p;
  p.cg_tolerance = 1e-10;
  Solver s(g.vertices, g.triangles, p);
  s.pin(g.corners());
  const double dt = 1e-3;
  for (int k = 0; k < 200; ++k) s.step(dt);  // sagging under its own weight: in tension
  const auto lumped = s.inverse_masses();
  const auto diagonal = s.contact_inverse_masses(dt, ContactMass::diagonal);
  const auto one_ring = s.contact_inverse_masses(dt, ContactMass::one_ring);
  // The exact mass along n: 1 / nᵀ (A⁻¹)_ii n from the last step's matrix (pinned rows are identity).
  const Eigen::SparseMatrix<double> a = s.system_matrix();
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(a);
  ASSERT_EQ(ldlt.info(), Eigen::Success);
  const auto normal = vertex_normals(s);
  double err_diagonal = 0, err_one_ring = 0, stiff_share = 0, ratio_exact = 0, ratio_diagonal = 0,
         ratio_one_ring = 0;
  int free = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s.pinned(static_cast<int>(i))) continue;
    ++free;
    const double m = 1.0 / lumped[i], md = 1.0 / diagonal[i], m1 = 1.0 / one_ring[i];
    EXPECT_LE(m, m1 * (1 + 1e-12)) << "vertex " << i;
    EXPECT_LE(m1, md * (1 + 1e-12)) << "vertex " << i;
    Eigen::VectorXd e = Eigen::VectorXd::Zero(a.rows());
    e.segment<3>(3 * i) = normal[i];
    const Eigen::VectorXd z = ldlt.solve(e);
    const double exact = 1.0 / normal[i].dot(z.segment<3>(3 * i));
    EXPECT_LE(exact, md * (1 + 1e-9)) << "the diagonal block bounds the exact mass, vertex " << i;
    err_diagonal += std::abs(std::log(md / exact));
    err_one_ring += std::abs(std::log(m1 / exact));
    stiff_share += exact > 2 * m;
    ratio_exact += exact / m, ratio_diagonal += md / m, ratio_one_ring += m1 / m;
  }
  std::printf(
      "mass over lumped, mean over %d free vertices: exact %.3g, one ring %.3g, diagonal %.3g; "
      "mean |log error| one ring %.3g, diagonal %.3g\n",
      free, ratio_exact / free, ratio_one_ring / free, ratio_diagonal / free, err_one_ring / free,
      err_diagonal / free);
  EXPECT_GT(stiff_share, 0.5 * free) << "the sagging sheet's stiffness must dominate its node masses";
  EXPECT_LT(err_one_ring, 0.5 * err_diagonal)
      << "mean |log| error: one ring " << err_one_ring / free << ", diagonal " << err_diagonal / free;
}

// Solver::respond (implicit coupling's repeat): impulses J through the window's matrix A give
// δv = A⁻¹ J exactly (against a direct solve), x moves by dt δv, pinned vertices stay, and the momentum the
// free vertices gain is J less what flows into the pins: Σ_free m δv = Σ J - Σ_free (dt² K δv) with K's
// rows summing to zero over all vertices (an unpinned sheet takes all of J).
TEST(ClothRespond, impulses_through_the_implicit_matrix_keep_their_momentum) {
  const Sheet g = sheet(16, 0.3);
  Params p;
  p.cg_tolerance = 1e-12;
  p.cg_max_iterations = 2000;
  for (bool pinned : {false, true}) {
    SCOPED_TRACE(pinned ? "corner-pinned" : "free");
    Solver s(g.vertices, g.triangles, p);
    if (pinned) s.pin(g.corners());
    const double dt = 1e-3;
    for (int k = 0; k < 50; ++k) s.step(dt);
    const std::vector<Eigen::Vector3d> x_before(s.positions().begin(), s.positions().end());
    const std::vector<Eigen::Vector3d> v_before(s.velocities().begin(), s.velocities().end());
    std::vector<Eigen::Vector3d> j(s.size(), Eigen::Vector3d::Zero());
    Eigen::Vector3d total = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < s.size(); i += 7) {  // a scattered load, as drops give it
      j[i] = Eigen::Vector3d(0.1 * std::sin(double(i)), -1.0, 0.05) * 1e-6;
      if (!s.pinned(static_cast<int>(i))) total += j[i];
    }
    const auto report = s.respond(j, dt);
    ASSERT_TRUE(report.converged());
    EXPECT_GT(report.cg_iterations, 0);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(3 * s.size());
    for (size_t i = 0; i < s.size(); ++i)
      if (!s.pinned(static_cast<int>(i))) b.segment<3>(3 * i) = j[i];
    const Eigen::SparseMatrix<double> a = s.system_matrix();
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(a);
    ASSERT_EQ(ldlt.info(), Eigen::Success);
    const Eigen::VectorXd exact = ldlt.solve(b);
    Eigen::Vector3d gained = Eigen::Vector3d::Zero();
    double err = 0, size = 0;
    for (size_t i = 0; i < s.size(); ++i) {
      const Eigen::Vector3d dv = s.velocities()[i] - v_before[i];
      if (s.pinned(static_cast<int>(i))) {
        EXPECT_EQ(dv.norm(), 0.0);
        EXPECT_EQ((s.positions()[i] - x_before[i]).norm(), 0.0);
        continue;
      }
      err = std::max(err, (dv - exact.segment<3>(3 * i)).norm());
      size = std::max(size, exact.segment<3>(3 * i).norm());
      EXPECT_NEAR((s.positions()[i] - x_before[i] - dt * dv).norm(), 0.0, 1e-15);
      gained += s.node_masses()[i] * dv;
    }
    EXPECT_LE(err, 1e-8 * size) << "δv = A⁻¹ J";
    if (!pinned) {
      EXPECT_LE((gained - total).norm(), 1e-9 * total.norm()) << "a free sheet takes all of J";
    } else {
      // Pinned corners hold part of it (the sheet hangs from them): less than J gets in, never more.
      EXPECT_LT(gained.norm(), total.norm());
      EXPECT_GT(gained.norm(), 0.5 * total.norm());
    }
  }
}
