#pragma once
// Reference implicit cloth solver: backward Euler with one Newton step per time step (Baraff & Witkin,
// "Large steps in cloth simulation", SIGGRAPH 1998), membrane after Volino et al. 2009
// (membrane_Volino2009.hpp), isometric bending after Bergou et al. 2006 (bending_Bergou2006.hpp), the linear
// system assembled in 3×3 blocks (block_matrix.hpp) and solved by preconditioned CG (pcg.hpp) with a
// smoothed-aggregation multigrid preconditioner (multigrid.hpp). Knows nothing of drench: Eigen, OpenMP and
// the standard library.
//
// Shapes: #V vertices, #F triangles; positions, velocities and forces are #V lists of 3-vectors; the global
// DOF ordering of matrices is vertex-major (3 i + axis).
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "solvers/cloth/bending_Bergou2006.hpp"
#include "solvers/cloth/block_matrix.hpp"
#include "solvers/cloth/membrane_Volino2009.hpp"
#include "solvers/cloth/multigrid.hpp"
#include "solvers/cloth/pcg.hpp"

namespace drench::cloth {

enum class Preconditioner {
  multigrid,     // aggregation multigrid V-cycle (multigrid.hpp): few iterations, mesh-size independent-ish
  block_jacobi,  // inverse 3×3 vertex blocks: cheap, but the iteration count grows with dt² k / m
};

struct Params {
  double areal_density = 0.1;  // kg/m²; lumped node mass = Σ (incident triangle rest area / 3) · density
  double stretch = 1e3;        // Y, membrane stretch stiffness (Young's modulus × thickness), N/m
  double bend = 1e-4;          // k_b, bending stiffness, N·m
  double damping = 0.0;        // mass-proportional damping c, force -c m v, 1/s
  Eigen::Vector3d gravity{0, -9.81, 0};  // m/s²
  double cg_tolerance = 1e-6;            // CG stops at |b - A Δv| ≤ tol |b|
  int cg_max_iterations = 200;
  double poisson = 0.3;            // ν, Poisson ratio of the membrane, dimensionless in [0, 0.5)
  double shear = -1.0;             // G, in-plane shear stiffness, N/m; < 0: isotropic Y / (2 (1 + ν))
  double stiffness_damping = 0.0;  // β, Rayleigh stiffness-proportional damping, force -β K v, s
  Eigen::Vector3d warp{1, 0, 0};   // material u axis, projected onto each rest triangle (matters if G is set)
  bool project_hessian = true;     // clamp compressive stress in the Newton matrix so that it stays SPD
  Preconditioner preconditioner = Preconditioner::multigrid;  // of the CG
};

enum class StepStatus {
  converged,      // CG reached cg_tolerance
  not_converged,  // CG hit cg_max_iterations; its last iterate was applied
  non_finite,     // the system or its solution had NaN/Inf; the state was left unchanged
};

// The mass a contact impulse sees at a vertex (Solver::contact_inverse_masses), between the lumped mass m
// and the diagonal block A_ii; the exact one is 1 / (A⁻¹)_ii.
enum class ContactMass {
  lumped,    // m (1 + dt c)
  diagonal,  // nᵀ A_ii n: the neighbours held where they are
  one_ring,  // nᵀ (A_ii - Σ_j A_ij A_jj⁻¹ A_ji) n: the neighbours give way as if their own neighbours held
};

struct StepReport {
  StepStatus status = StepStatus::converged;
  int cg_iterations = 0;
  double cg_residual = 0.0;  // |b - A Δv| / |b| after the solve
  bool converged() const { return status == StepStatus::converged; }
};

struct WindowReport {
  int steps = 0;
  int cg_iterations = 0;      // summed over the steps
  int cg_iterations_max = 0;  // largest of one step
  double cg_residual_max = 0.0;
  int not_converged_steps = 0;                // steps whose status was not `converged`
  StepStatus status = StepStatus::converged;  // the worst status of its steps
  bool converged() const { return status == StepStatus::converged; }
};

class Solver {
 public:
  // vertices: #V rest positions (also the initial state, at rest); triangles: #F vertex-index triples.
  // Throws std::invalid_argument for an index out of range, a degenerate triangle or a bad parameter.
  Solver(std::vector<Eigen::Vector3d> vertices, std::vector<std::array<int, 3>> triangles, Params params);

  // Pinned vertices keep their position bit for bit and have velocity 0 and inverse mass 0.
  void pin(std::span<const int> vertices);
  bool pinned(int i) const { return pinned_[i] != 0; }

  // One backward-Euler step, one Newton iteration (Baraff & Witkin eq. 16):
  //   (M (1 + dt c) + (dt β + dt²) K) Δv = dt (f(x, v) - dt K v),  v += Δv,  x += dt v,
  // f = elastic + M g - c M v - β K v. Never throws on numerical trouble: see StepReport.
  StepReport step(double dt);
  // `substeps` equal steps over one coupling window; positions() is then the candidate end state.
  WindowReport advance(double window_dt, int substeps = 1);

  size_t size() const { return x_.size(); }
  std::span<Eigen::Vector3d> positions() { return x_; }   // #V, mutable (coupler corrections)
  std::span<Eigen::Vector3d> velocities() { return v_; }  // #V, mutable (coupler corrections)
  std::span<const Eigen::Vector3d> positions() const { return x_; }
  std::span<const Eigen::Vector3d> velocities() const { return v_; }
  std::span<const std::array<int, 3>> triangles() const { return triangles_; }
  const Params& params() const { return params_; }

  std::span<const double> node_masses() const { return mass_; }  // #V, kg
  // Takes effect in the next step's mass matrix (wetting adds mass to nodes). m > 0.
  void set_node_mass(int i, double m);
  std::vector<double> inverse_masses() const;  // #V, 1/kg; 0 for pinned vertices
  // Inverse masses for a contact impulse along each vertex's normal n within one window of length
  // window_dt: 1 / nᵀ B n with B the mass the backward-Euler step gives the vertex against its neighbours,
  // from the last step's Newton matrix A = M (1 + dt c) + window_dt² K (ContactMass). A coupler that moves
  // the vertex by window_dt Δv with this mass charges the elastic energy of that move to the impulse (with
  // the lumped mass the move stores about (ω dt)² times the kinetic energy the impulse gave: the added-mass
  // instability of a light cloth under heavy water). 0 for pinned vertices; inverse_masses() before the
  // first step and for ContactMass::lumped.
  std::vector<double> contact_inverse_masses(double window_dt,
                                             ContactMass model = ContactMass::one_ring) const;
  // Takes impulses J (#V, N·s; those of pinned vertices are ignored) through the window's backward-Euler
  // matrix A = M (1 + dt c) + (dt β + dt²) K of the last step (window_dt in place of its dt): solves
  // A δv = J, then v += δv, x += window_dt δv. Every node answers as the implicit step would have answered
  // the impulse as an external force: the touched node about as its contact mass above says, its
  // neighbours giving way, and Σ m δv = Σ J / (1 + dt c) (no momentum lost but to damping and the pins).
  // Before the first step, δv = J / m. On a non-finite J or solve, the state is left unchanged.
  StepReport respond(std::span<const Eigen::Vector3d> impulse, double window_dt);

  double kinetic_energy() const;    // J
  double potential_energy() const;  // elastic (membrane + bending) + gravity (-Σ m g·x), J
  double elastic_energy() const;    // membrane + bending, J
  // Total force at the current state (#V): elastic + gravity + damping at the current velocities.
  std::vector<Eigen::Vector3d> forces() const;
  // K = ∂²E_elastic/∂x² as the Newton step uses it (projected when params.project_hessian), 3#V × 3#V,
  // pins not applied. For tests.
  Eigen::SparseMatrix<double> stiffness() const;
  // The matrix of the last step's linear system (rows and columns of pinned DOFs are identity). For tests.
  const Eigen::SparseMatrix<double, Eigen::RowMajor>& system_matrix() const;

  // Rows of the multigrid levels (level 0 = vertices), fixed at the first step after construction or pin();
  // empty before it or with the block-Jacobi preconditioner.
  std::vector<int> multigrid_level_sizes() const;

 private:
  using Matrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  void build_pattern();
  double window_mass(size_t i, double window_dt) const { return (1.0 + window_dt * params_.damping) * mass_[i]; }
  // The last step's system matrix for a window of length window_dt (needs a step).
  void window_system(double window_dt, BlockMatrix3& out) const;
  void fill_bending_values();
  // out += scale (K_bend ⊗ I₃) y, pins not applied.
  void add_bending(const std::vector<Eigen::Vector3d>& y, double scale, Eigen::VectorXd& out) const;
  // Adds membrane forces to f, K v to kv and h K into the system blocks (outputs may be null).
  void membrane_pass(Eigen::VectorXd& f, Eigen::VectorXd* kv, double* values, double h) const;

  std::vector<Eigen::Vector3d> x_, v_;
  std::vector<std::array<int, 3>> triangles_;
  Params params_;
  MembraneMaterial material_;
  std::vector<TriangleRest> rest_;
  std::vector<Hinge> hinges_;
  std::vector<double> mass_;
  std::vector<char> pinned_;

  // Assembly: system_ holds the system matrix in a fixed pattern (vertex 1-ring plus bending hinges, 3×3
  // blocks), refilled in place every step.
  BlockMatrix3 system_;
  mutable Matrix system_eigen_;  // system_ as an Eigen matrix, built when system_matrix() asks
  mutable bool system_eigen_valid_ = false;
  Matrix bend_vertex_;                              // #V × #V: the bending Hessian is bend_vertex_ ⊗ I₃
  std::vector<double> bend_block_;                  // the same per block of system_, pinned rows/columns 0
  std::vector<std::array<int, 9>> triangle_block_;  // #F: block (a, b) of system_ at [3 a + b]
  std::vector<std::vector<int>> colors_;            // triangles grouped so that no two share a vertex
  std::vector<std::vector<int>> vertex_graph_;      // #V: neighbours through triangle edges
  std::vector<int> part_start_;                     // vertex parts of the multigrid's parallel smoother

  Multigrid multigrid_;
  bool multigrid_stale_ = true;  // the hierarchy depends on the pins
  double multigrid_h_ = 0.0;     // h of the last multigrid update
  double last_h_ = 0.0;          // h of the last step's system matrix (0: none yet)
  double last_dt_ = 0.0;         // dt of the last step
  bool masses_changed_ = false;  // set_node_mass since the last multigrid update
  BlockJacobi jacobi_;
  PcgWorkspace workspace_;

  // The last steps' Δv, newest first, at most kHistory: the next solve starts from their
  // polynomial extrapolation (cubic once there are four), which CG scales to its A-norm optimum.
  static constexpr int kHistory = 4;
  std::vector<Eigen::VectorXd> history_;
};

}  // namespace drench::cloth
