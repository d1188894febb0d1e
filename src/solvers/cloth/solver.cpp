#include "solvers/cloth/solver.hpp"

#include <omp.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace drench::cloth {

static_assert(sizeof(Eigen::Vector3d) == 3 * sizeof(double), "positions are viewed as one flat vector");

namespace {

// Rows per part of the multigrid's parallel Gauss–Seidel, at least.
constexpr int kMinPartRows = 1024;

Eigen::Map<Eigen::VectorXd> flat(std::vector<Eigen::Vector3d>& v) {
  return {v.data()->data(), static_cast<Eigen::Index>(3 * v.size())};
}

void require(bool ok, const char* key, double value, const char* what) {
  if (!ok) {
    throw std::invalid_argument(std::string("cloth: parameter '") + key + "' = " + std::to_string(value) +
                                " " + what);
  }
}

void check_params(const Params& p) {
  require(std::isfinite(p.areal_density) && p.areal_density > 0.0, "areal_density", p.areal_density,
          "must be > 0 (kg/m^2)");
  require(std::isfinite(p.stretch) && p.stretch >= 0.0, "stretch", p.stretch, "must be >= 0 (N/m)");
  require(std::isfinite(p.bend) && p.bend >= 0.0, "bend", p.bend, "must be >= 0 (N m)");
  require(std::isfinite(p.damping) && p.damping >= 0.0, "damping", p.damping, "must be >= 0 (1/s)");
  require(std::isfinite(p.stiffness_damping) && p.stiffness_damping >= 0.0, "stiffness_damping",
          p.stiffness_damping, "must be >= 0 (s)");
  require(std::isfinite(p.poisson) && p.poisson >= 0.0 && p.poisson < 0.5, "poisson", p.poisson,
          "must be in [0, 0.5)");
  require(std::isfinite(p.shear), "shear", p.shear, "must be finite (N/m; < 0 for isotropic)");
  require(p.gravity.allFinite(), "gravity", p.gravity.norm(), "must be finite (m/s^2)");
  require(std::isfinite(p.cg_tolerance) && p.cg_tolerance > 0.0, "cg_tolerance", p.cg_tolerance,
          "must be > 0");
  require(p.cg_max_iterations > 0, "cg_max_iterations", p.cg_max_iterations, "must be > 0");
}

}  // namespace

Solver::Solver(std::vector<Eigen::Vector3d> vertices, std::vector<std::array<int, 3>> triangles,
               Params params)
    : x_(std::move(vertices)), triangles_(std::move(triangles)), params_(std::move(params)) {
  check_params(params_);
  const int n = static_cast<int>(x_.size());
  if (n == 0) throw std::invalid_argument("cloth: the mesh has no vertices");
  for (const auto& x : x_) {
    if (!x.allFinite()) throw std::invalid_argument("cloth: a vertex position is not finite");
  }
  v_.assign(n, Eigen::Vector3d::Zero());
  material_ = MembraneMaterial::from_moduli(params_.stretch, params_.poisson, params_.shear);
  mass_.assign(n, 0.0);
  pinned_.assign(n, 0);
  rest_.reserve(triangles_.size());
  for (size_t t = 0; t < triangles_.size(); ++t) {
    const auto& tri = triangles_[t];
    for (int k : tri) {
      if (k < 0 || k >= n) {
        throw std::invalid_argument("cloth: triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(k) + " outside [0, " + std::to_string(n) + ")");
      }
    }
    const TriangleRest rest = membrane_rest(x_[tri[0]], x_[tri[1]], x_[tri[2]], params_.warp);
    if (!(rest.area > 0.0)) {
      throw std::invalid_argument("cloth: triangle " + std::to_string(t) + " has zero rest area");
    }
    rest_.push_back(rest);
    for (int k : tri) mass_[k] += rest.area / 3.0 * params_.areal_density;
  }
  for (int i = 0; i < n; ++i) {
    // A vertex in no triangle would have mass 0; give it a tiny one so that M stays invertible.
    if (mass_[i] == 0.0) mass_[i] = 1e-12;
  }
  hinges_ = bending_hinges(x_, triangles_);
  build_pattern();
  fill_bending_values();
}

void Solver::build_pattern() {
  const int n = static_cast<int>(size());
  std::vector<std::vector<int>> adjacency(n);
  auto connect = [&](std::span<const int> nodes) {
    for (int a : nodes)
      for (int b : nodes) adjacency[a].push_back(b);
  };
  for (int i = 0; i < n; ++i) adjacency[i].push_back(i);
  for (const auto& t : triangles_) connect(t);
  for (const auto& h : hinges_) connect(h.vertices);
  for (auto& list : adjacency) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  system_.set_pattern(adjacency);
  // The multigrid's Gauss–Seidel runs on parts of consecutive vertices in parallel: one per OpenMP thread,
  // at least kMinPartRows vertices each (mesh vertex order is usually spatially coherent, so the parts are
  // compact and few rows couple to another part).
  const int parts = std::max(1, std::min(omp_get_max_threads(), n / kMinPartRows));
  part_start_.resize(parts + 1);
  for (int p = 0; p <= parts; ++p) part_start_[p] = static_cast<int>(static_cast<long>(n) * p / parts);

  triangle_block_.resize(triangles_.size());
  vertex_graph_.assign(n, {});
  for (size_t t = 0; t < triangles_.size(); ++t) {
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) {
        triangle_block_[t][3 * a + b] = system_.find(triangles_[t][a], triangles_[t][b]);
        if (a != b) vertex_graph_[triangles_[t][a]].push_back(triangles_[t][b]);
      }
    }
  }
  for (auto& list : vertex_graph_) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }

  // Greedy colouring: triangles of one colour share no vertex, so they scatter in parallel without races.
  std::vector<std::vector<int>> vertex_colors(n);
  for (size_t t = 0; t < triangles_.size(); ++t) {
    int color = 0;
    auto used = [&](int c) {
      for (int v : triangles_[t])
        if (std::find(vertex_colors[v].begin(), vertex_colors[v].end(), c) != vertex_colors[v].end())
          return true;
      return false;
    };
    while (used(color)) ++color;
    if (color >= static_cast<int>(colors_.size())) colors_.resize(color + 1);
    colors_[color].push_back(static_cast<int>(t));
    for (int v : triangles_[t]) vertex_colors[v].push_back(color);
  }

  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(hinges_.size() * 16);
  for (const auto& h : hinges_) {
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        triplets.emplace_back(h.vertices[a], h.vertices[b],
                              params_.bend * h.scale * h.weights[a] * h.weights[b]);
  }
  bend_vertex_ = Matrix(n, n);
  bend_vertex_.setFromTriplets(triplets.begin(), triplets.end());
}

void Solver::fill_bending_values() {
  bend_block_.assign(system_.blocks(), 0.0);
  for (const auto& h : hinges_) {
    for (int a = 0; a < 4; ++a) {
      const int i = h.vertices[a];
      if (pinned_[i]) continue;
      for (int b = 0; b < 4; ++b) {
        const int j = h.vertices[b];
        if (pinned_[j]) continue;
        bend_block_[system_.find(i, j)] += params_.bend * h.scale * h.weights[a] * h.weights[b];
      }
    }
  }
}

void Solver::add_bending(const std::vector<Eigen::Vector3d>& y, double scale, Eigen::VectorXd& out) const {
  const int n = static_cast<int>(size());
  const int* outer = bend_vertex_.outerIndexPtr();
  const int* inner = bend_vertex_.innerIndexPtr();
  const double* values = bend_vertex_.valuePtr();
#pragma omp parallel for schedule(static) if (n > kParallelRows)
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for (int k = outer[i]; k < outer[i + 1]; ++k) s += values[k] * y[inner[k]];
    out.segment<3>(3 * i) += scale * s;
  }
}

void Solver::pin(std::span<const int> vertices) {
  for (int i : vertices) {
    if (i < 0 || i >= static_cast<int>(size())) {
      throw std::invalid_argument("cloth: pinned vertex " + std::to_string(i) + " outside [0, " +
                                  std::to_string(size()) + ")");
    }
    pinned_[i] = 1;
    v_[i].setZero();
    for (auto& dv : history_) dv.segment<3>(3 * i).setZero();
  }
  fill_bending_values();
  multigrid_stale_ = true;
}

void Solver::set_node_mass(int i, double m) {
  assert(i >= 0 && i < static_cast<int>(size()));
  if (!(std::isfinite(m) && m > 0.0)) {
    throw std::invalid_argument("cloth: node mass of vertex " + std::to_string(i) + " = " +
                                std::to_string(m) + " must be finite and > 0 (kg)");
  }
  mass_[i] = m;
  masses_changed_ = true;
}

std::vector<double> Solver::inverse_masses() const {
  std::vector<double> w(size());
  for (size_t i = 0; i < size(); ++i) w[i] = pinned_[i] ? 0.0 : 1.0 / mass_[i];
  return w;
}

void Solver::window_system(double window_dt, BlockMatrix3& out) const {
  // The last step's matrix is M (1 + h_dt c) + h K with h = h_dt (β + h_dt); the window's has window_dt in
  // place of h_dt: the stiffness part (the blocks less the damped masses on the diagonal) rescaled, the
  // window's damped masses added back. With one step per window it is the last step's matrix bit for bit.
  out = system_;
  const double scale = (window_dt * params_.stiffness_damping + window_dt * window_dt) / last_h_;
  if (scale != 1.0) {
    for (double& v : out.val) v *= scale;
  }
  for (size_t i = 0; i < size(); ++i) {
    if (pinned_[i]) continue;
    const double shift = window_mass(i, window_dt) - scale * (1.0 + last_dt_ * params_.damping) * mass_[i];
    if (shift == 0.0) continue;
    double* b = out.block(out.diag[i]);
    b[0] += shift, b[4] += shift, b[8] += shift;
  }
}

std::vector<double> Solver::contact_inverse_masses(double window_dt, ContactMass model) const {
  std::vector<double> w = inverse_masses();
  if (model == ContactMass::lumped || !(last_h_ > 0.0) || !(window_dt > 0.0)) return w;
  const int n = static_cast<int>(size());
  std::vector<Eigen::Vector3d> normal(n, Eigen::Vector3d::Zero());
  for (const auto& t : triangles_) {
    const Eigen::Vector3d a = (x_[t[1]] - x_[t[0]]).cross(x_[t[2]] - x_[t[0]]);  // 2 × area × unit normal
    for (int k : t) normal[k] += a;
  }
  using RowBlock = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>;
  BlockMatrix3 a;
  window_system(window_dt, a);
  // 1 / (A⁻¹)_ii is the Schur complement of the other vertices, A_ii - A_i,rest A_rest⁻¹ A_rest,i; with the
  // rest block diagonal it is A_ii - Σ_j A_ij A_jj⁻¹ A_ji over the free neighbours j (pinned ones do not
  // give way). Measured against the exact one on a sagging sheet: 2 % low (24 cells) to 35 % high (40 cells),
  // where the diagonal block was 50 % to 3.3 times high. (Gaussian belief propagation over more rings, tried,
  // overshot to half the exact mass: the pattern's many short loops count the neighbours twice.)
  std::vector<Eigen::Matrix3d> diag_inv;
  if (model == ContactMass::one_ring) {
    diag_inv.assign(n, Eigen::Matrix3d::Zero());
    for (int j = 0; j < n; ++j) {
      if (pinned_[j]) continue;
      double inv[9];
      invert_block_or_identity(RowBlock(a.block(a.diag[j])), inv);
      diag_inv[j] = RowBlock(inv);
    }
  }
#pragma omp parallel for schedule(static) if (n > kParallelRows)
  for (int i = 0; i < n; ++i) {
    if (pinned_[i] || !(normal[i].squaredNorm() > 0.0)) continue;
    const Eigen::Vector3d u = normal[i].normalized();
    const double lumped = window_mass(i, window_dt);
    const double diagonal = u.dot(Eigen::Matrix3d(RowBlock(a.block(a.diag[i]))) * u);
    double m = diagonal;
    if (model == ContactMass::one_ring) {
      for (int k = a.row_start[i]; k < a.row_start[i + 1]; ++k) {
        const int j = a.col[k];
        if (j == i || pinned_[j]) continue;
        const Eigen::Vector3d y = RowBlock(a.block(k)).transpose() * u;  // A_ji u
        m -= y.dot(diag_inv[j] * y);
      }
    }
    m = std::clamp(m, lumped, std::max(diagonal, lumped));
    if (std::isfinite(m) && m > 0.0) w[i] = 1.0 / m;
  }
  return w;
}

StepReport Solver::respond(std::span<const Eigen::Vector3d> impulse, double window_dt) {
  assert(impulse.size() == size() && window_dt > 0.0);
  const int n = static_cast<int>(size());
  StepReport report;
  Eigen::VectorXd b(3 * n), dv = Eigen::VectorXd::Zero(3 * n);
  for (int i = 0; i < n; ++i)
    b.segment<3>(3 * i) = pinned_[i] ? Eigen::Vector3d::Zero() : impulse[i];
  if (!b.allFinite()) {
    report.status = StepStatus::non_finite;
    return report;
  }
  if (b.squaredNorm() == 0.0) return report;
  if (!(last_h_ > 0.0)) {  // no step yet: the masses alone
    for (int i = 0; i < n; ++i) dv.segment<3>(3 * i) = b.segment<3>(3 * i) / window_mass(i, window_dt);
  } else {
    BlockMatrix3 a;
    window_system(window_dt, a);
    // The step's preconditioner (for the step's own matrix; for another window length still SPD).
    const PcgResult cg = params_.preconditioner == Preconditioner::multigrid
                             ? pcg(a, multigrid_, b.data(), dv.data(), params_.cg_tolerance,
                                   params_.cg_max_iterations, workspace_)
                             : pcg(a, jacobi_, b.data(), dv.data(), params_.cg_tolerance,
                                   params_.cg_max_iterations, workspace_);
    report.cg_iterations = cg.iterations;
    report.cg_residual = cg.residual;
    if (!dv.allFinite() || !std::isfinite(cg.residual)) {
      report.status = StepStatus::non_finite;
      return report;
    }
    report.status = cg.converged ? StepStatus::converged : StepStatus::not_converged;
  }
  for (int i = 0; i < n; ++i) {
    if (pinned_[i]) continue;
    v_[i] += dv.segment<3>(3 * i);
    x_[i] += window_dt * dv.segment<3>(3 * i);
  }
  return report;
}

void Solver::membrane_pass(Eigen::VectorXd& f, Eigen::VectorXd* kv, double* values, double h) const {
  const bool want_k = kv != nullptr || values != nullptr;
  for (const auto& color : colors_) {
    const int count = static_cast<int>(color.size());
#pragma omp parallel for schedule(static) if (count > 256)
    for (int c = 0; c < count; ++c) {
      const int t = color[c];
      const auto& tri = triangles_[t];
      Eigen::Matrix<double, 9, 1> fe;
      std::array<Eigen::Matrix3d, 9> ke;
      membrane_force_blocks(rest_[t], material_, x_[tri[0]], x_[tri[1]], x_[tri[2]], fe,
                            want_k ? &ke : nullptr, params_.project_hessian);
      for (int a = 0; a < 3; ++a) f.segment<3>(3 * tri[a]) += fe.segment<3>(3 * a);
      if (kv != nullptr) {
        for (int a = 0; a < 3; ++a)
          kv->segment<3>(3 * tri[a]) +=
              ke[3 * a] * v_[tri[0]] + ke[3 * a + 1] * v_[tri[1]] + ke[3 * a + 2] * v_[tri[2]];
      }
      if (values != nullptr) {
        for (int a = 0; a < 3; ++a) {
          if (pinned_[tri[a]]) continue;
          for (int b = 0; b < 3; ++b) {
            if (pinned_[tri[b]]) continue;
            double* block = values + 9 * static_cast<size_t>(triangle_block_[t][3 * a + b]);
            const Eigen::Matrix3d& k = ke[3 * a + b];
            for (int r = 0; r < 3; ++r)
              for (int col = 0; col < 3; ++col) block[3 * r + col] += h * k(r, col);
          }
        }
      }
    }
  }
}

StepReport Solver::step(double dt) {
  assert(dt > 0.0);
  const int n = static_cast<int>(size());
  const double c = params_.damping, beta = params_.stiffness_damping;
  const double h = dt * beta + dt * dt;  // weight of K in the system matrix
  const double mass_factor = 1.0 + dt * c;

  // System blocks: h K_bend (scaled identities), the (damped) masses, then h K_membrane.
  system_eigen_valid_ = false;
  last_h_ = h;
  last_dt_ = dt;
  double* values = system_.val.data();
  const int blocks = system_.blocks();
#pragma omp parallel for schedule(static) if (blocks > 32 * kParallelRows)
  for (int k = 0; k < blocks; ++k) {
    double* b = values + 9 * static_cast<size_t>(k);
    const double s = h * bend_block_[k];
    b[0] = s, b[1] = 0.0, b[2] = 0.0, b[3] = 0.0, b[4] = s, b[5] = 0.0, b[6] = 0.0, b[7] = 0.0, b[8] = s;
  }
  for (int i = 0; i < n; ++i) {
    const double diag = pinned_[i] ? 1.0 : mass_factor * mass_[i];
    double* b = system_.block(system_.diag[i]);
    b[0] += diag;
    b[4] += diag;
    b[8] += diag;
  }

  Eigen::VectorXd f = Eigen::VectorXd::Zero(3 * n);
  add_bending(x_, -1.0, f);
  for (int i = 0; i < n; ++i) f.segment<3>(3 * i) += mass_[i] * (params_.gravity - c * v_[i]);
  membrane_pass(f, nullptr, values, h);

  // Baraff & Witkin eq. 16 with ∂f/∂v = -c M - β K: b = dt f(x, v) - h K v, h = dt (β + dt).
  // h K v comes from the assembled matrix, A v - (1 + dt c) M v on the free rows (pinned vertices have
  // v = 0 and no coupling): one block product instead of a second pass over the elements. The cancellation
  // costs ~ε |M v|, far below the ~dt |M g| of b.
  Eigen::VectorXd vs(3 * n), av(3 * n);
  for (int i = 0; i < n; ++i) vs.segment<3>(3 * i) = pinned_[i] ? Eigen::Vector3d::Zero() : v_[i];
  system_.multiply(vs.data(), av.data());
  Eigen::VectorXd rhs(3 * n);
  for (int i = 0; i < n; ++i) {
    if (pinned_[i]) {
      rhs.segment<3>(3 * i).setZero();
      for (auto& dv : history_) dv.segment<3>(3 * i).setZero();
    } else {
      rhs.segment<3>(3 * i) =
          dt * f.segment<3>(3 * i) - (av.segment<3>(3 * i) - mass_factor * mass_[i] * vs.segment<3>(3 * i));
    }
  }

  StepReport report;
  if (!rhs.allFinite()) {
    report.status = StepStatus::non_finite;
    report.cg_residual = std::numeric_limits<double>::quiet_NaN();
    history_.clear();
    return report;
  }
  // Initial guess: the polynomial through the last Δv, extrapolated one step (constant, linear, quadratic,
  // cubic as the history grows); cubic instead of linear saved ~20% of the iterations on the bench sheets.
  static constexpr double kExtrapolation[kHistory][kHistory] = {
      {1, 0, 0, 0}, {2, -1, 0, 0}, {3, -3, 1, 0}, {4, -6, 4, -1}};
  Eigen::VectorXd dv = Eigen::VectorXd::Zero(3 * n);
  const int order = static_cast<int>(history_.size());
  for (int k = 0; k < order; ++k) dv += kExtrapolation[order - 1][k] * history_[k];
  PcgResult cg;
  if (params_.preconditioner == Preconditioner::multigrid) {
    if (multigrid_stale_) {
      std::vector<char> excluded(n);
      for (int i = 0; i < n; ++i) excluded[i] = pinned_[i] || vertex_graph_[i].empty();
      multigrid_.setup(system_, part_start_, vertex_graph_, excluded);
      multigrid_stale_ = false;
    }
    // Coarse levels from the current matrix when it jumped: other h, other masses.
    multigrid_.update(system_, h != multigrid_h_ || masses_changed_);
    multigrid_h_ = h;
    masses_changed_ = false;
    cg = pcg(system_, multigrid_, rhs.data(), dv.data(), params_.cg_tolerance, params_.cg_max_iterations,
             workspace_);
  } else {
    jacobi_.update(system_);
    cg = pcg(system_, jacobi_, rhs.data(), dv.data(), params_.cg_tolerance, params_.cg_max_iterations,
             workspace_);
  }
  report.cg_iterations = cg.iterations;
  report.cg_residual = cg.residual;
  if (!dv.allFinite() || !std::isfinite(report.cg_residual)) {
    report.status = StepStatus::non_finite;
    history_.clear();
    return report;
  }
  report.status = cg.converged ? StepStatus::converged : StepStatus::not_converged;

  for (int i = 0; i < n; ++i) {
    if (pinned_[i]) continue;
    v_[i] += dv.segment<3>(3 * i);
    x_[i] += dt * v_[i];
  }
  if (static_cast<int>(history_.size()) == kHistory) history_.pop_back();
  history_.insert(history_.begin(), std::move(dv));
  return report;
}

WindowReport Solver::advance(double window_dt, int substeps) {
  assert(window_dt > 0.0 && substeps > 0);
  WindowReport window;
  const double dt = window_dt / substeps;
  for (int s = 0; s < substeps; ++s) {
    const StepReport r = step(dt);
    ++window.steps;
    window.cg_iterations += r.cg_iterations;
    window.cg_iterations_max = std::max(window.cg_iterations_max, r.cg_iterations);
    if (!(r.cg_residual <= window.cg_residual_max)) window.cg_residual_max = r.cg_residual;
    if (!r.converged()) ++window.not_converged_steps;
    if (static_cast<int>(r.status) > static_cast<int>(window.status)) window.status = r.status;
  }
  return window;
}

double Solver::kinetic_energy() const {
  double e = 0.0;
  for (size_t i = 0; i < size(); ++i) e += 0.5 * mass_[i] * v_[i].squaredNorm();
  return e;
}

double Solver::elastic_energy() const {
  double e = 0.0;
  for (size_t t = 0; t < triangles_.size(); ++t) {
    const auto& tri = triangles_[t];
    e += membrane_energy(rest_[t], material_, x_[tri[0]], x_[tri[1]], x_[tri[2]]);
  }
  for (const auto& h : hinges_) e += hinge_energy(h, params_.bend, x_);
  return e;
}

double Solver::potential_energy() const {
  double e = elastic_energy();
  for (size_t i = 0; i < size(); ++i) e -= mass_[i] * params_.gravity.dot(x_[i]);
  return e;
}

std::vector<Eigen::Vector3d> Solver::forces() const {
  const int n = static_cast<int>(size());
  Eigen::VectorXd f = Eigen::VectorXd::Zero(3 * n);
  add_bending(x_, -1.0, f);
  const bool rayleigh = params_.stiffness_damping > 0.0;
  Eigen::VectorXd kv;
  if (rayleigh) {
    kv = Eigen::VectorXd::Zero(3 * n);
    add_bending(v_, 1.0, kv);
  }
  for (int i = 0; i < n; ++i) f.segment<3>(3 * i) += mass_[i] * (params_.gravity - params_.damping * v_[i]);
  membrane_pass(f, rayleigh ? &kv : nullptr, nullptr, 0.0);
  if (rayleigh) f -= params_.stiffness_damping * kv;
  std::vector<Eigen::Vector3d> out(n);
  flat(out) = f;
  return out;
}

Eigen::SparseMatrix<double> Solver::stiffness() const {
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(triangles_.size() * 81);
  for (size_t t = 0; t < triangles_.size(); ++t) {
    const auto& tri = triangles_[t];
    Eigen::Matrix<double, 9, 1> fe;
    Eigen::Matrix<double, 9, 9> ke;
    membrane_forces(rest_[t], material_, x_[tri[0]], x_[tri[1]], x_[tri[2]], fe, &ke,
                    params_.project_hessian);
    for (int r = 0; r < 9; ++r)
      for (int c = 0; c < 9; ++c)
        triplets.emplace_back(3 * tri[r / 3] + r % 3, 3 * tri[c / 3] + c % 3, ke(r, c));
  }
  for (int i = 0; i < bend_vertex_.outerSize(); ++i)
    for (Matrix::InnerIterator it(bend_vertex_, i); it; ++it)
      for (int d = 0; d < 3; ++d) triplets.emplace_back(3 * i + d, 3 * it.col() + d, it.value());
  Eigen::SparseMatrix<double> k(3 * size(), 3 * size());
  k.setFromTriplets(triplets.begin(), triplets.end());
  return k;
}

const Eigen::SparseMatrix<double, Eigen::RowMajor>& Solver::system_matrix() const {
  if (!system_eigen_valid_) {
    system_eigen_ = system_.to_eigen();
    system_eigen_valid_ = true;
  }
  return system_eigen_;
}

std::vector<int> Solver::multigrid_level_sizes() const {
  std::vector<int> sizes;
  if (params_.preconditioner != Preconditioner::multigrid || multigrid_stale_) return sizes;
  for (int l = 0; l < multigrid_.levels(); ++l) sizes.push_back(multigrid_.level_size(l));
  return sizes;
}

}  // namespace drench::cloth
