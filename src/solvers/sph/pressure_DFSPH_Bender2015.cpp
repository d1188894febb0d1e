// DFSPH, Bender & Koschier 2015 ("Divergence-free smoothed particle hydrodynamics", SCA) and 2017 (IEEE
// TVCG 23(3), Algorithms 1-3): a divergence-free solve on the velocities at the step's start and a
// constant-density solve on the predicted velocities, both Jacobi iterations with the per-particle factor
// (stiffness_, computed with the neighbour lists in solver.cpp) and warm-started from the last step.
//
// Differences from the papers (README.md): the unknown is a pressure p_i (Pa) in the symmetric term
// a_i = -sum_j m_j (p_i + p_j) / rho0^2 grad W_ij - sum_b Psi_b (p_i + p_b) / rho0^2 grad W_ib (PCISPH's eq.
// 5, Akinci 2012 walls with p_b the hydrostatic extrapolation of the constant-density solve, p_b = p_i in the
// divergence solve, capped at 2 p_i so that a wall never pushes a particle that has no pressure), whose
// exact Jacobi diagonal is the factor; each iteration sets p_i = max(p_i + omega dp_i, 0) from the unclamped
// residual (a projected, relaxed Jacobi step: pressure never pulls, a warm start that overshoots is undone,
// omega = Params::dfsph_relaxation), and the residual is evaluated before the update so that the reported
// error is that of the velocities the step ends with.
#include <algorithm>
#include <utility>

#include "solvers/sph/solver.hpp"

namespace drench::sph {
namespace {

// Fewer neighbours (fluid and walls) than this: no divergence correction (as in SPlisHSPlasH's DFSPH; a
// particle at the free surface or in spray would otherwise be pushed by its incomplete neighbourhood).
constexpr std::uint32_t kDivergenceMinNeighbours = 20;
constexpr int kDivergenceMinIterations = 1;  // (the papers' value)

}  // namespace

double Solver::density_rate(std::int64_t i) const {
  const Eigen::Vector3d vi = v_[i];
  double rate = 0;
  for_each_neighbour(
      i, [&](std::uint32_t j, const Eigen::Vector3d& g, double) { rate += m_[j] * (vi - v_[j]).dot(g); });
  Eigen::Vector3d gw = Eigen::Vector3d::Zero();
  for_each_wall(i, [&](std::uint32_t b, const Eigen::Vector3d& gb, double) { gw += psi_[b] * gb; });
  if (!vb_.empty())  // moving (external) boundary particles: (v_i - v_b) . grad W_ib
    for_each_wall(
        i, [&](std::uint32_t b, const Eigen::Vector3d& gb, double) { rate -= psi_[b] * vb_[b].dot(gb); });
  return rate + vi.dot(gw);
}

void Solver::apply_pressure(double dt, const std::vector<Eigen::Vector3d>& base, const std::vector<double>& q,
                            bool hydrostatic) {
  const double ci = 1.0 / (params_.density * params_.density);
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    const double qi = q[i];
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    for_each_neighbour(
        i, [&](std::uint32_t j, const Eigen::Vector3d& g, double) { a -= (m_[j] * (qi + q[j])) * g; });
    Eigen::Vector3d aw = Eigen::Vector3d::Zero();
    for_each_wall(i, [&](std::uint32_t b, const Eigen::Vector3d& gb, double hb) {
      const double qb = hydrostatic ? std::min(std::max(qi + hb, 0.0), 2.0 * qi) : qi;
      aw -= ((qi + qb) * psi_[b]) * gb;
    });
    v_[i] = base[i] + (dt * ci) * (a + aw);
  }
}

void Solver::divergence_solve(double dt, StepReport& r) {
  // Bender & Koschier 2017, Algorithm 2: D rho_i / Dt = sum_j m_j (v_i - v_j) . grad W_ij + sum_b Psi_b v_i .
  // grad W_ib -> 0 where it is positive (only compression is corrected, eq. 9 with the clamp of the paper's
  // implementation).
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  const double rho0 = params_.density, omega = params_.dfsph_relaxation;
  p_div_.resize(n, 0.0);
  q_next_.resize(n);
  std::vector<Eigen::Vector3d>& base = x_pred_;  // v(t) before the correction
  bool warm = false;
#pragma omp parallel for schedule(static) reduction(|| : warm)
  for (std::int64_t i = 0; i < n; ++i) {
    base[i] = v_[i];
    p_div_[i] *= params_.divergence_warm_start;
    if (count_[i] + bcount_[i] < kDivergenceMinNeighbours) p_div_[i] = 0;
    warm = warm || p_div_[i] != 0;
  }
  if (warm) apply_pressure(dt, base, p_div_, false);
  int iter = 0;
  double error = 0;
  for (;;) {
    double growth = 0;
#pragma omp parallel for schedule(static) reduction(+ : growth)
    for (std::int64_t i = 0; i < n; ++i) {
      const double rate = count_[i] + bcount_[i] >= kDivergenceMinNeighbours ? density_rate(i) : 0.0;
      growth += std::max(rate, 0.0);
      q_next_[i] = std::max(p_div_[i] + (omega * stiffness_[i] * dt) * rate, 0.0);
    }
    error = growth * dt / (static_cast<double>(n) * rho0);
    if ((iter >= kDivergenceMinIterations && error <= params_.divergence_tolerance) ||
        iter >= params_.max_iterations)
      break;
    std::swap(p_div_, q_next_);
    apply_pressure(dt, base, p_div_, false);
    ++iter;
  }
  r.divergence_iterations = iter;
  r.divergence_error = error;
  r.converged = r.converged && error <= params_.divergence_tolerance;
}

Solver::JacobiResult Solver::constant_density_jacobi(double dt, const std::vector<Eigen::Vector3d>& base,
                                                     std::vector<double>& q, const std::vector<double>& start,
                                                     int min_iterations) {
  // rho*_i = start_i + dt D rho_i / Dt (with the velocities base + dt a(q), in v_) -> rho0 where it is
  // larger.
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  const double rho0 = params_.density, omega = params_.dfsph_relaxation;
  q_next_.resize(n);
  apply_pressure(dt, base, q, params_.hydrostatic_walls);
  JacobiResult res;
  for (;;) {
    double compression = 0, worst = 0;
#pragma omp parallel for schedule(static) reduction(+ : compression) reduction(max : worst)
    for (std::int64_t i = 0; i < n; ++i) {
      const double e = start[i] + dt * density_rate(i) - rho0;
      compression += std::max(e, 0.0);
      worst = std::max(worst, e);
      q_next_[i] = std::max(q[i] + omega * stiffness_[i] * e, 0.0);
    }
    res.error = compression / (static_cast<double>(n) * rho0);
    res.worst = worst / rho0;
    const bool met = res.error <= params_.dfsph_tolerance && res.worst <= params_.max_tolerance;
    if ((res.iterations >= min_iterations && met) || res.iterations >= params_.max_iterations) break;
    std::swap(q, q_next_);
    apply_pressure(dt, base, q, params_.hydrostatic_walls);
    ++res.iterations;
  }
  return res;
}

void Solver::compression_shift(double dt, std::vector<double>& start, StepReport& r) {
  // A compression at x(t) above shift_threshold (left by a coupler's correction that stopped fluid layers
  // against a mesh, by emission) is removed by displacing the particles: the velocity field u that would
  // remove it within dt (the constant-density solve from rest, on that part of the compression only) moves
  // them by dt u, and u is not kept. Removing it through the velocities instead gives the particles the
  // speed dt u for good: the kick that threw spray faster than the energy bound allows.
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  const double rho0 = params_.density, limit = rho0 * (1.0 + params_.shift_threshold);
  bool any = false;
  for (std::int64_t i = 0; i < n && !any; ++i) any = rho_[i] > limit;
  shift_.assign(any ? n : 0, Eigen::Vector3d::Zero());
  if (!any) return;
  std::vector<double> excess(n);
  for (std::int64_t i = 0; i < n; ++i) {
    excess[i] = rho_[i] > limit ? rho0 + (rho_[i] - limit) : rho0;
    start[i] = std::min(start[i], limit);  // the rest is the velocities' to remove
  }
  const std::vector<Eigen::Vector3d> saved = v_, rest(n, Eigen::Vector3d::Zero());
  p_shift_.assign(n, 0.0);
  const JacobiResult s = constant_density_jacobi(dt, rest, p_shift_, excess, 1);
  for (std::int64_t i = 0; i < n; ++i) shift_[i] = dt * v_[i];
  v_ = saved;
  r.shift_iterations = s.iterations;
}

void Solver::density_solve(double dt, StepReport& r) {
  // Bender & Koschier 2017, Algorithm 3: the density predicted for the step's end, rho*_i = rho_i + dt
  // D rho_i / Dt (with the velocities v* + dt a_pressure), -> rho0 where it is larger. A compression present
  // at x(t) counts with the fraction compression_relaxation (Params); above shift_threshold it is removed by
  // compression_shift instead.
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  const double rho0 = params_.density, beta = params_.compression_relaxation;
  std::vector<double> start(n);
  std::vector<Eigen::Vector3d>& base = x_pred_;  // v* = v + dt a_other
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    base[i] = v_[i] + dt * a_other_[i];
    start[i] = rho_[i];
  }
  compression_shift(dt, start, r);
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i)
    if (start[i] > rho0) start[i] = rho0 + beta * (start[i] - rho0);
  const JacobiResult res = constant_density_jacobi(
      dt, base, p_, start, std::min(params_.dfsph_min_iterations, params_.max_iterations));
  r.iterations = res.iterations;
  r.density_error = res.error;
  r.max_density_error = res.worst;
  r.converged = r.converged && res.error <= params_.dfsph_tolerance && res.worst <= params_.max_tolerance;
}

}  // namespace drench::sph
