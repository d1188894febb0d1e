// PCISPH, Solenthaler & Pajarola 2009 ("Predictive-corrective incompressible SPH"), Algorithm 1; the
// stiffness delta (eq. 8) per particle is computed with the neighbour lists (solver.cpp, build_neighbours).
#include <algorithm>

#include "solvers/sph/density_sum.hpp"
#include "solvers/sph/solver.hpp"

namespace drench::sph {

void Solver::predict(double dt) {
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i)
    x_pred_[i] = x_[i] + dt * (v_[i] + dt * (a_other_[i] + a_pressure_[i]));
}

void Solver::pressure_accelerations_and_predict(double dt) {
  // Eq. 5 (symmetric, with rho0 for the densities as in its derivation), at the positions x(t):
  // a_i = -sum_j m_j (p_i + p_j) / rho0^2 grad W_ij, so m_i a_i = -m_j a_j pair by pair (momentum is
  // conserved for unequal masses). Walls: the same symmetric term with Psi_b for m_j (Akinci et al. 2012,
  // eq. 10, in the (p_i + p_b) form) and the wall pressure extrapolated from the particle's own one,
  // p_b = max(p_i + rho0 g . (x_b - x_i), 0) (Adami et al. 2012, for a wall at rest and one fluid particle).
  // With the mirror p_b = p_i (Params::hydrostatic_walls = false) a side wall carries no weight: its wall
  // particles above and below x_i push equally hard, where fluid there would push harder from below by
  // rho0 g (2 s); a column between walls then needs a steeper pressure gradient in the rest of its
  // cross-section (+7.6 % at the bottom of an 8 x 8 column, test_sph_resting_column.cpp).
  const double ci = 1.0 / (params_.density * params_.density);  // fluid and wall terms alike
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    const double pi = p_[i];
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    for_each_neighbour(i, [&](std::uint32_t j, const Eigen::Vector3d& g, double) {
      const double pij = pi + p_[j];
      if (pij != 0) a -= (ci * m_[j] * pij) * g;
    });
    for_each_wall(i, [&](std::uint32_t b, const Eigen::Vector3d& gb, double hb) {
      const double pb = std::max(pi + hb, 0.0);
      if (pi + pb != 0) a -= (ci * (pi + pb) * psi_[b]) * gb;
    });
    a_pressure_[i] = a;
    x_pred_[i] = x_[i] + dt * (v_[i] + dt * (a_other_[i] + a));
  }
}

void Solver::pcisph_solve(double dt, StepReport& r) {
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  // Warm start from the last step's pressures (as IISPH and DFSPH do; the paper starts from 0): the
  // hydrostatic part of the pressure is then not rebuilt from nothing every step, which 3 iterations cannot
  // do in a deep pool.
  if (params_.warm_start > 0) {
#pragma omp parallel for schedule(static)
    for (std::int64_t i = 0; i < n; ++i) p_[i] *= params_.warm_start;
    pressure_accelerations_and_predict(dt);
  } else {
    std::fill(p_.begin(), p_.end(), 0.0);
    predict(dt);
  }

  // Each iteration is two passes: density at x* and the pressure update, then the pressure accelerations and
  // the next x*.
  const double rho0 = params_.density;
  const double W0 = kernel_.W0();
  const double* xp = x_pred_.data()->data();  // x_pred_ as 3 n doubles
  const double* m = m_.data();
  int iter = 0;
  double error = 0, worst_error = 0;
  while (iter < params_.max_iterations) {
    double compression = 0, worst = 0;
#pragma omp parallel for schedule(static) reduction(+ : compression) reduction(max : worst)
    for (std::int64_t i = 0; i < n; ++i) {
      const Eigen::Vector3d xi = x_pred_[i];
      const auto J = neighbour_indices(i);
      // rho_i = sum_j m_j W_ij, j = i included
      const double sum =
          density_sum(kernel_, xp, m, J.data(), static_cast<std::uint32_t>(J.size()), xi) + m_[i] * W0;
      double wall = 0;
      for_each_wall(i, [&](std::uint32_t b, const Eigen::Vector3d&, double) {
        wall += psi_[b] * kernel_.W((xi - xb_[b]).norm());
      });
      rho_[i] = sum + wall;
      const double e = rho_[i] - rho0;
      compression += std::max(e, 0.0);
      worst = std::max(worst, e);
      p_[i] = std::max(p_[i] + stiffness_[i] * e, 0.0);  // eq. 8; no tension at the free surface
    }
    pressure_accelerations_and_predict(dt);
    ++iter;
    error = compression / (static_cast<double>(n) * rho0);
    worst_error = worst / rho0;
    if (iter >= params_.min_iterations && error <= params_.tolerance && worst_error <= params_.max_tolerance)
      break;
  }
  r.iterations = iter;
  r.density_error = error;
  r.max_density_error = worst_error;
  r.converged = error <= params_.tolerance && worst_error <= params_.max_tolerance;
}

}  // namespace drench::sph
