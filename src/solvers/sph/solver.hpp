#pragma once
// drench's reference fluid solver: DFSPH (Bender & Koschier 2015/2017, the default) or PCISPH (Solenthaler &
// Pajarola 2009) with a cubic spline kernel, boundary particles after Akinci et al. 2012, blocks, jet emitters
// and a kill plane. A plain library: it knows
// nothing of drench's transports or coupling library. See README.md in this folder for the choices it makes.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <vector>

#include "solvers/sph/cell_grid.hpp"
#include "solvers/sph/kernel_cubic_spline.hpp"

namespace drench::sph {

/// The pressure solver of a step: DFSPH (divergence-free and constant-density solves on velocities, Bender &
/// Koschier 2015, pressure_DFSPH_Bender2015.cpp) or PCISPH (predictor-corrector on positions, Solenthaler &
/// Pajarola 2009, pressure_PCISPH_Solenthaler2009.cpp).
enum class PressureSolver { dfsph, pcisph };

/// Solver settings, SI units. Bad values make the Solver constructor throw std::invalid_argument naming the
/// key.
struct Params {
  double spacing = 0.005;  ///< particle rest distance (m); particles of blocks and jets lie on this lattice
  double density = 1000;   ///< rest density rho0 (kg/m^3)
  double viscosity = 0;    ///< kinematic viscosity nu (m^2/s), laminar term (Morris et al. 1997); 0 skips it
  double xsph = 0;         ///< XSPH velocity smoothing epsilon (Monaghan 1989), in [0, 1]; 0 skips it
  Eigen::Vector3d gravity{0, -9.81, 0};  ///< (m/s^2)
  PressureSolver pressure_solver = PressureSolver::dfsph;
  double tolerance = 0.01;  ///< PCISPH stops when the mean relative compression is below this (0.01 = 1 %)
  double max_tolerance =
      1.0;  ///< ... and the largest relative compression of any particle below this (1: off; both solvers)
  double warm_start = 0.0;  ///< PCISPH: a step starts from this fraction of the last step's pressures (0: from 0)
  int min_iterations = 3;   ///< PCISPH iterations done even when converged earlier (the paper uses 3)
  int max_iterations = 50;  ///< iterations (of each solve) after which a step is reported as not converged
  /// DFSPH constant-density solve: stops when the mean relative compression predicted for the step's end is
  /// below this (0.001 = 0.1 %), after at least dfsph_min_iterations (at most max_iterations) iterations.
  double dfsph_tolerance = 0.001;
  int dfsph_min_iterations = 2;  ///< (SPlisHSPlasH's value; capped at max_iterations)
  /// DFSPH divergence-free solve: stops when the mean relative density growth rate times dt is below this.
  double divergence_tolerance = 0.001;
  /// DFSPH: the divergence-free solve starts from this fraction of the last step's divergence pressures (the
  /// constant-density solve from all of its last pressures). 1 re-applies last step's impulse in full and
  /// kicked spray at impact (README.md).
  double divergence_warm_start = 0.5;
  /// DFSPH: each Jacobi iteration takes this fraction of the full step rho0^2 e / (dt^2 alpha-factor); 1 (the
  /// paper) oscillated and blew up at a jet's impact, with pressures that may decrease again (README.md).
  double dfsph_relaxation = 0.5;
  /// DFSPH: the fraction of a compression already present at the step's start (rho_i > rho0 at x(t): left by
  /// a coupler's correction, by emission or by the last step's residual) that one step removes; the
  /// compression the step's own velocities would add is always removed fully. 1 is the paper; less spreads
  /// the correction over steps so that it does not turn into a velocity kick (README.md).
  double compression_relaxation = 1.0;
  /// DFSPH: a compression at the step's start larger than this (relative) is removed by displacing the
  /// particles instead of by their velocities (README.md); only the part below it is the velocities' to
  /// remove. Bulk flow stays far below it; >= 1 turns it off.
  double shift_threshold = 0.001;
  double cfl = 0.4;         ///< sub-step dt <= cfl * spacing / (largest particle speed)
  double max_dt = 0.001;    ///< largest sub-step (s), also for fluid at rest
  double min_dt = 1e-6;     ///< smallest sub-step (s); a step that would need less is reported (cfl_limited)
  double support_factor = 2.0;  ///< kernel support radius H = support_factor * spacing
  /// Wall pressure p_b = max(p_i + rho0 g . (x_b - x_i), 0) (Adami et al. 2012) instead of the mirror
  /// p_b = p_i: walls then carry the hydrostatic pressure gradient like the fluid they stand in for.
  bool hydrostatic_walls = true;
  /// The container's faces are also a constraint on positions: a step never carries a particle closer to a
  /// face than spacing / 4 (halfway to the fluid lattice's first layer, which lies spacing / 2 inside; the
  /// walls' first layer lies spacing / 2 outside), nor closer than it already was, and the particle keeps
  /// none of its velocity into that face. Without it, a lone particle (a spray droplet, a sheet one particle
  /// thick) reaches into the wall particles, where the density solve throws it out (README.md).
  bool hard_walls = true;
  bool reorder = true;  ///< sort the particle arrays by cell in begin_window (cache locality); see ids()
};

/// An axis-aligned box of water: particles at min + (i + 1/2) spacing for every lattice point inside.
struct Block {
  Eigen::Vector3d min, max;                            ///< corners (m)
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< initial velocity (m/s)
};

/// A disc emitter: layers of particles (square lattice of `spacing` in the disc) leave the disc at `speed`
/// along `direction`, one layer every spacing / speed seconds, for emission times in [start, end).
struct Jet {
  Eigen::Vector3d center, direction;  ///< disc centre (m) and normal (any length > 0)
  double radius, speed, start, end;   ///< (m), (m/s), (s), (s)
};

/// The fluid domain of a container: walls of boundary particles (Akinci et al. 2012) on every face of the box
/// (not the top face, y = max.y, unless closed_top). Fluid may fill the box exactly: the walls continue the
/// fluid's lattice outwards, the first wall layer spacing / 2 outside the faces, `layers` layers deep.
struct Container {
  Eigen::Vector3d min, max;  ///< (m)
  bool closed_top = false;
  int layers = 1;  ///< wall layers; at least as many as the kernel support needs (ceil(support_factor) - 1)
};

/// What one step did.
struct StepReport {
  double dt = 0;                 ///< sub-step length (s)
  int iterations = 0;            ///< PCISPH correction iterations / DFSPH constant-density iterations
  double density_error = 0;      ///< mean over particles of max(rho* - rho0, 0) / rho0 at the last prediction
  double max_density_error = 0;  ///< largest (rho* - rho0) / rho0 of a particle at the last prediction
  int divergence_iterations = 0;  ///< DFSPH divergence-free iterations (0 for PCISPH)
  int shift_iterations = -1;      ///< DFSPH compression-shift iterations; -1: no shift this step
  double divergence_error = 0;    ///< DFSPH: mean of max(D rho / Dt, 0) dt / rho0 after the divergence solve
  bool converged = true;  ///< all errors below their tolerances within max_iterations (each solve)
  bool cfl_limited = false;      ///< the CFL step would have been below min_dt; min_dt was taken anyway
  double max_speed = 0;          ///< largest particle speed after the step (m/s)
  double seconds = 0;            ///< wall time of the step (s)
};

/// What advance() did over one coupling window: the sub-steps and their worst figures.
struct WindowReport {
  int substeps = 0;
  int iterations = 0;         ///< sum over sub-steps (PCISPH / DFSPH constant-density iterations)
  int max_iterations = 0;     ///< largest per sub-step
  int divergence_iterations = 0;      ///< DFSPH divergence-free iterations, sum over sub-steps
  int max_divergence_iterations = 0;  ///< largest per sub-step
  double density_error = 0;   ///< largest StepReport::density_error of the window
  bool converged = true;      ///< every sub-step converged
  bool cfl_limited = false;   ///< some sub-step was limited by min_dt
  double max_speed = 0;       ///< largest particle speed at the window end (m/s)
  std::size_t particles = 0;  ///< fluid particles during the window
  std::vector<StepReport> steps;
};

class Solver {
 public:
  explicit Solver(Params params);

  /// Adds the particles of a block now (n grows by the lattice points inside it).
  void add_block(const Block& block);
  /// Registers a jet; its particles appear in begin_window.
  void add_jet(const Jet& jet);
  /// begin_window removes particles with y < y_min (default: none removed).
  void set_kill_below(double y_min) { kill_below_ = y_min; }
  /// Builds the container's wall particles (replaces a previous container and removes the external
  /// boundary below).
  void set_container(const Container& box);
  /// Moving boundary particles given from outside (a coupled mesh's samples, the boundary-particle baseline
  /// of drench's `coupling.method: boundary_particles`), for the next advance(): #m positions (m) at the
  /// current time() and velocities (m/s). During advance they move with their velocities and count in the
  /// density and in both pressure solves like the container's walls (Akinci et al. 2012, Psi from their own
  /// sampling density, the walls' p_b, free slip); D rho / Dt sees their velocity. Replaces the last call's
  /// set (an empty one removes it) and sets external_boundary_impulses() to 0. PCISPH's predicted density
  /// takes them where they stand at the sub-step's start.
  void set_external_boundary(std::span<const Eigen::Vector3d> x, std::span<const Eigen::Vector3d> v);
  /// #m impulses (N s) the fluid put on the external boundary particles since set_external_boundary: the
  /// reaction to the pressure impulse each gave the fluid, summed over the sub-steps, so that the fluid's
  /// momentum change from them is exactly minus their sum.
  std::span<const Eigen::Vector3d> external_boundary_impulses() const { return impulse_ext_; }

  /// Starts the window [t, t + window_dt): sets time() = t, removes particles below the kill plane, emits the
  /// jets' layers for emission times in the window (placed upstream of the disc by speed * (t_emit - t), so
  /// that at the window end they lie where a continuous jet would be) and, with Params::reorder, sorts the
  /// arrays by cell. After this call the particle set, and index i of every span, is fixed until the next
  /// one.
  void begin_window(double t, double window_dt);
  /// Advances by window_dt in CFL-limited sub-steps (equal lengths, each <= max_dt): afterwards positions()
  /// are the candidate end state x1 of the window and velocities() the velocities that go with it.
  WindowReport advance(double window_dt);
  /// One step of length dt with Params::pressure_solver (what advance repeats); rebuilds the neighbour lists.
  StepReport step(double dt);

  std::size_t size() const { return x_.size(); }
  /// n positions (m) / velocities (m/s); the caller may overwrite them between windows (a coupler's x0 + dt
  /// v').
  std::span<Eigen::Vector3d> positions() { return x_; }
  std::span<Eigen::Vector3d> velocities() { return v_; }
  std::span<const Eigen::Vector3d> positions() const { return x_; }
  std::span<const Eigen::Vector3d> velocities() const { return v_; }
  /// n particle ids, unique over the solver's life; they follow the particles when arrays are reordered.
  std::span<const std::uint64_t> ids() const { return ids_; }
  /// n per-particle masses (kg), particle_mass() for every particle that blocks and jets create. The caller
  /// may change them (wetting: a particle gives up mass to cloth); they follow the particles like ids(). The
  /// density is rho_i = sum_j m_j W_ij (+ walls), and the pressure and viscosity forces use m_j in their
  /// symmetric forms, so that sum_i m_i a_i = 0 between fluid particles. A mass should stay > 0 (a
  /// particle of mass 0 no longer pushes its neighbours; remove it instead).
  std::span<double> masses() { return m_; }
  std::span<const double> masses() const { return m_; }

  /// Removes the particles at these indices of the current arrays (any order; duplicates are ignored; an
  /// index >= size() throws std::out_of_range and removes nothing). The other particles keep their relative
  /// order; every per-particle array (positions, velocities, ids, masses, pressures, densities) shrinks with
  /// them.
  void remove_particles(std::span<const std::size_t> indices);
  /// Appends one particle (position m, velocity m/s, mass kg > 0) at index size(); returns its new id. Its
  /// pressure starts at 0 and its density at rho0 until the next step.
  std::uint64_t add_particle(const Eigen::Vector3d& x, const Eigen::Vector3d& v, double mass);
  /// n pressures (Pa) and densities (kg/m^3) of the last step: PCISPH: the last prediction's; DFSPH: the
  /// constant-density solve's pressures and the densities at the step's start x(t).
  std::span<const double> pressures() const { return p_; }
  std::span<const double> densities() const { return rho_; }
  /// Wall particles (m): positions and pseudo-masses Psi (kg) of Akinci et al. 2012, eq. 4.
  std::span<const Eigen::Vector3d> boundary_positions() const { return xb_; }
  std::span<const double> boundary_masses() const { return psi_; }

  /// Rest mass of a particle (kg): rho0 / (sum of W over a full lattice neighbourhood), within 1 % of
  /// rho0 spacing^3, so that a lattice block starts at exactly the rest density. New particles of blocks and
  /// jets get this mass; the PCISPH stiffness (delta, eq. 8) is always computed with it (DFSPH's factors use
  /// the particles' own masses).
  double particle_mass() const { return mass_; }
  double time() const { return time_; }
  const Params& params() const { return params_; }
  const CubicSpline& kernel() const { return kernel_; }

 private:
  struct JetState {
    Jet jet;
    Eigen::Vector3d dir, e1, e2;
    std::int64_t next_layer = 0;
  };

  // Keeps the particles order[k], in that order, in every per-particle array.
  void apply_order(const std::vector<std::uint32_t>& order);
  // Cell list and neighbour lists at x_, with the pair terms that stay fixed during a step: grad W, W (when
  // XSPH or viscosity need it), the walls' hydrostatic offsets; and the step size of the pressure iteration
  // per particle (stiffness_: PCISPH's delta, eq. 8, or the inverse DFSPH factor, with dt).
  void build_neighbours(double dt);
  void compute_densities_at_x();  // rho_ at x_ (fluid + walls), from the stored W or with density_sum
  void apply_xsph();              // xsph_Monaghan1989.cpp; needs rho_ at x_
  void add_viscosity();           // viscosity_Morris1997.cpp; needs rho_ at x_
  // pressure_PCISPH_Solenthaler2009.cpp: the PCISPH iterations of a step.
  void pcisph_solve(double dt, StepReport& r);
  // Pressure accelerations at x_, and the next prediction x* = x + dt (v + dt (a_other + a_pressure)).
  void pressure_accelerations_and_predict(double dt);
  void predict(double dt);
  // pressure_DFSPH_Bender2015.cpp: the divergence-free solve on v_ (before the non-pressure forces) and the
  // constant-density solve on v_ (after them).
  void divergence_solve(double dt, StepReport& r);
  void density_solve(double dt, StepReport& r);
  // D rho_i / Dt at the velocities v_: sum_j m_j (v_i - v_j) . grad W_ij + v_i . sum_b Psi_b grad W_ib.
  double density_rate(std::int64_t i) const;
  struct JacobiResult {
    int iterations = 0;
    double error = 0, worst = 0;  // mean and largest relative compression of the last residual
  };
  // The constant-density Jacobi iteration: pressures q (warm on entry) such that start_i + dt D rho_i / Dt
  // <= rho0 with the velocities base + dt a(q), which it leaves in v_.
  JacobiResult constant_density_jacobi(double dt, const std::vector<Eigen::Vector3d>& base, std::vector<double>& q,
                                       const std::vector<double>& start, int min_iterations);
  // The displacement shift_ that removes a start compression above Params::shift_threshold without velocity;
  // caps start (the start densities of the constant-density solve) at the threshold.
  void compression_shift(double dt, std::vector<double>& start, StepReport& r);
  // v_ = base + dt a(q) with the symmetric pressure accelerations of the pressures q (see pcisph's
  // pressure_accelerations_and_predict); hydrostatic: with the walls' rho0 g offsets.
  void apply_pressure(double dt, const std::vector<Eigen::Vector3d>& base, const std::vector<double>& q,
                      bool hydrostatic);
  double largest_speed() const;
  // Params::hard_walls for particle i after its position update from `before`.
  void keep_off_the_walls(std::int64_t i, const Eigen::Vector3d& before);
  // The external boundary particles at time_ (x at the window's start + elapsed time * v) in xb_, and the
  // wall grid rebuilt; after build_neighbours, the impulses the step's pressure solves gave the fluid
  // against them go to impulse_ext_ (negated).
  void move_external_boundary();
  void add_external_reactions(double dt);

  // Particle i's neighbours (set by build_neighbours): f(j, grad_i W_ij, W_ij) for each fluid neighbour
  // j != i (W_ij only when XSPH or viscosity made the search store it, else 0), in list order.
  template <class F>
  void for_each_neighbour(std::size_t i, F&& f) const {
    const PairBuffer& B = pairs_[owner_[i]];
    const std::uint32_t* J = B.j.data() + off_[i];
    const Eigen::Vector3d* G = B.g.data() + off_[i];
    const double* w = B.w.empty() ? nullptr : B.w.data() + off_[i];
    for (std::uint32_t k = 0; k < count_[i]; ++k) f(J[k], G[k], w ? w[k] : 0.0);
  }
  // f(b, grad_i W_ib, rho0 g . (x_b - x_i)) for each wall particle b within the support of i.
  template <class F>
  void for_each_wall(std::size_t i, F&& f) const {
    const PairBuffer& B = pairs_[owner_[i]];
    const std::uint32_t* Jb = B.b.data() + boff_[i];
    const Eigen::Vector3d* Gb = B.bg.data() + boff_[i];
    const double* hb = B.bh.data() + boff_[i];
    for (std::uint32_t k = 0; k < bcount_[i]; ++k) f(Jb[k], Gb[k], hb[k]);
  }
  // Particle i's fluid neighbour indices (what the SSE density sum takes).
  std::span<const std::uint32_t> neighbour_indices(std::size_t i) const {
    return {pairs_[owner_[i]].j.data() + off_[i], count_[i]};
  }

  Params params_;
  CubicSpline kernel_;
  double mass_ = 0;
  double time_ = 0;
  double kill_below_ = -std::numeric_limits<double>::infinity();
  std::uint64_t next_id_ = 0;
  std::vector<JetState> jets_;

  std::vector<Eigen::Vector3d> x_, v_, x_pred_, a_other_, a_pressure_;
  std::vector<double> m_;                    // per-particle masses (kg)
  std::vector<double> rho_, p_, stiffness_;  // stiffness_: pressure per unit of density error, see above
  std::vector<double> p_div_;                // DFSPH divergence-free pressures (Pa), warm start of the next step
  std::vector<double> p_shift_;              // DFSPH: pressures of the compression shift (from 0 every step)
  std::vector<Eigen::Vector3d> shift_;       // DFSPH: displacement of this step's compression shift (empty: none)
  std::vector<double> q_next_;               // DFSPH: the pressures of the next iteration
  std::vector<std::uint64_t> ids_;

  // Neighbour lists, rebuilt every step at x_. Each thread appends the lists of the particles it searched to
  // its own PairBuffer (no second pass, no capacity limit); particle i's fluid neighbours are
  // pairs_[owner_[i]].j[off_[i] + k], k < count_[i], with grad_i W(x_i - x_j) in .g and W_ij in .w; its wall
  // neighbours .b[boff_[i] + k], k < bcount_[i], with grad_i W(x_i - x_b) in .bg and rho0 g . (x_b - x_i)
  // in .bh. The values do not depend on the number of threads.
  struct PairBuffer {
    std::vector<std::uint32_t> j, b;
    std::vector<Eigen::Vector3d> g, bg;
    std::vector<double> w, bh;
  };
  CellGrid grid_;
  std::vector<PairBuffer> pairs_;
  std::vector<std::uint32_t> owner_, off_, count_, boff_, bcount_;

  std::vector<Eigen::Vector3d> xb_;
  std::vector<double> psi_;
  CellGrid bgrid_;
  // External boundary particles, xb_[walls_ + k] (after the container's walls_ particles): start positions,
  // velocities (vb_: every wall particle's, 0 for the container's; empty without external ones), impulses.
  std::size_t walls_ = 0;
  std::optional<Container> container_;  // the last set_container's box
  double external_t0_ = 0;
  std::vector<Eigen::Vector3d> xe0_, vb_, impulse_ext_;
};

}  // namespace drench::sph
