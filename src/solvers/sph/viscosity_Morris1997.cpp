// Laminar viscosity, Morris, Fox & Zhu 1997 ("Modeling low Reynolds number incompressible flows using SPH"),
// in the form of Monaghan 2005.
#include "solvers/sph/solver.hpp"

namespace drench::sph {

void Solver::add_viscosity() {
  // 2 (d + 2) nu sum_j (m_j / rho_ij) (v_ij . x_ij) / (|x_ij|^2 + 0.01 H^2) grad W_ij, with rho_ij = (rho_i +
  // rho_j) / 2 so that the pair forces m_i a_i and m_j a_j cancel for unequal masses. Walls are free-slip (no
  // wall term).
  const double c = 20.0 * params_.viscosity, eps = 0.01 * kernel_.support() * kernel_.support();
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    for_each_neighbour(i, [&](std::uint32_t j, const Eigen::Vector3d& g, double) {
      const Eigen::Vector3d xij = x_[i] - x_[j];
      a += (m_[j] * (v_[i] - v_[j]).dot(xij) / ((rho_[i] + rho_[j]) * (xij.squaredNorm() + eps))) * g;
    });
    a_other_[i] += c * a;
  }
}

}  // namespace drench::sph
