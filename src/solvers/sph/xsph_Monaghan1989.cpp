// XSPH velocity smoothing, Monaghan 1989 ("On the problem of penetration in particle methods").
#include "solvers/sph/solver.hpp"

namespace drench::sph {

void Solver::apply_xsph() {
  // v_i += eps sum_j (m_j / rho_ij) (v_j - v_i) W_ij with rho_ij = (rho_i + rho_j) / 2 (momentum-conserving
  // for unequal masses), Jacobi-style via x_pred_.
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    Eigen::Vector3d dv = Eigen::Vector3d::Zero();
    for_each_neighbour(i, [&](std::uint32_t j, const Eigen::Vector3d&, double w) {
      dv += (m_[j] * w / (rho_[i] + rho_[j])) * (v_[j] - v_[i]);
    });
    x_pred_[i] = (2.0 * params_.xsph) * dv;
  }
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) v_[i] += x_pred_[i];
}

}  // namespace drench::sph
