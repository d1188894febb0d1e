#include "solvers/sph/solver.hpp"

#include "solvers/sph/density_sum.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif
#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace drench::sph {
namespace {

void require(bool ok, const char* key, double value, const char* what) {
  if (!ok)
    throw std::invalid_argument(std::string("sph: ") + key + " = " + std::to_string(value) + ": " + what);
}

void validate(const Params& p) {
  require(p.spacing > 0 && std::isfinite(p.spacing), "spacing", p.spacing, "must be > 0");
  require(p.density > 0 && std::isfinite(p.density), "density", p.density, "must be > 0");
  require(p.viscosity >= 0 && std::isfinite(p.viscosity), "viscosity", p.viscosity, "must be >= 0");
  require(p.xsph >= 0 && p.xsph <= 1, "xsph", p.xsph, "must lie in [0, 1]");
  require(p.gravity.allFinite(), "gravity", p.gravity.norm(), "must be finite");
  require(p.tolerance > 0 && std::isfinite(p.tolerance), "tolerance", p.tolerance, "must be > 0");
  require(p.max_tolerance >= p.tolerance, "max_tolerance", p.max_tolerance, "must be >= tolerance");
  require(p.warm_start >= 0 && p.warm_start <= 1, "warm_start", p.warm_start, "must lie in [0, 1]");
  require(p.min_iterations >= 1, "min_iterations", p.min_iterations, "must be >= 1");
  require(p.max_iterations >= p.min_iterations, "max_iterations", p.max_iterations,
          "must be >= min_iterations");
  require(p.cfl > 0 && p.cfl <= 1, "cfl", p.cfl, "must lie in (0, 1]");
  require(p.max_dt > 0 && std::isfinite(p.max_dt), "max_dt", p.max_dt, "must be > 0");
  require(p.min_dt > 0 && p.min_dt <= p.max_dt, "min_dt", p.min_dt, "must lie in (0, max_dt]");
  require(p.support_factor > 1 && p.support_factor <= 4, "support_factor", p.support_factor,
          "must lie in (1, 4]");
  require(p.pressure_solver == PressureSolver::dfsph || p.pressure_solver == PressureSolver::pcisph,
          "pressure_solver", static_cast<double>(p.pressure_solver), "must be dfsph or pcisph");
  require(p.dfsph_tolerance > 0 && std::isfinite(p.dfsph_tolerance), "dfsph_tolerance", p.dfsph_tolerance,
          "must be > 0");
  require(p.max_tolerance >= p.dfsph_tolerance, "max_tolerance", p.max_tolerance, "must be >= dfsph_tolerance");
  require(p.dfsph_min_iterations >= 0, "dfsph_min_iterations", p.dfsph_min_iterations, "must be >= 0");
  require(p.divergence_tolerance > 0 && std::isfinite(p.divergence_tolerance), "divergence_tolerance",
          p.divergence_tolerance, "must be > 0");
  require(p.divergence_warm_start >= 0 && p.divergence_warm_start <= 1, "divergence_warm_start",
          p.divergence_warm_start, "must lie in [0, 1]");
  require(p.dfsph_relaxation > 0 && p.dfsph_relaxation <= 1, "dfsph_relaxation", p.dfsph_relaxation,
          "must lie in (0, 1]");
  require(p.shift_threshold > 0 && std::isfinite(p.shift_threshold), "shift_threshold", p.shift_threshold,
          "must be > 0");
  require(p.compression_relaxation > 0 && p.compression_relaxation <= 1, "compression_relaxation",
          p.compression_relaxation, "must lie in (0, 1]");
}

// Sums of W and |grad W|^2 over the lattice neighbourhood of a particle (itself included), and of W over the
// plane through it: the prototype particle of PCISPH (paper section 4) and the flat wall of Akinci et al.
struct LatticeSums {
  double w = 0, grad2 = 0;
  std::vector<double> plane_w;  // plane_w[k]: sum of W over the lattice plane at distance k spacings
};

LatticeSums lattice_sums(const CubicSpline& kernel, double spacing) {
  LatticeSums s;
  const int m = static_cast<int>(std::ceil(kernel.support() / spacing));
  s.plane_w.assign(m + 1, 0.0);
  for (int i = -m; i <= m; ++i)
    for (int j = -m; j <= m; ++j)
      for (int k = -m; k <= m; ++k) {
        const Eigen::Vector3d r = spacing * Eigen::Vector3d(i, j, k);
        s.w += kernel.W(r);
        s.grad2 += kernel.gradW(r).squaredNorm();
        if (k >= 0) s.plane_w[k] += kernel.W(r);
      }
  return s;
}

template <class T>
void keep(std::vector<T>& a, const std::vector<std::uint32_t>& order) {
  std::vector<T> b(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) b[k] = a[order[k]];
  a.swap(b);
}

// Akinci et al. 2012, eq. 4: out[b] = scale / sum_k W_bk over the boundary points (scale = gamma rho0), the
// sum over `grid`, built over exactly these points.
void akinci_pseudo_masses(const CubicSpline& kernel, const CellGrid& grid, std::span<const Eigen::Vector3d> points,
                          double scale, double* out) {
  const auto sorted = grid.sorted_positions();
  const double H2 = kernel.support() * kernel.support();
  const std::int64_t n = static_cast<std::int64_t>(points.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t b = 0; b < n; ++b) {
    double sum = 0;
    grid.for_each_candidate(points[b], [&](std::uint32_t c) {
      const double d2 = (sorted[c] - points[b]).squaredNorm();
      if (d2 < H2) sum += kernel.W(std::sqrt(d2));
    });
    out[b] = scale / sum;
  }
}

}  // namespace

Solver::Solver(Params params)
    : params_((validate(params), params)), kernel_(params.support_factor * params.spacing) {
  const LatticeSums s = lattice_sums(kernel_, params_.spacing);
  // The mass that gives a particle in a full lattice neighbourhood exactly the rest density.
  mass_ = params_.density / s.w;
}

std::uint64_t Solver::add_particle(const Eigen::Vector3d& x, const Eigen::Vector3d& v, double mass) {
  if (!(mass > 0) || !std::isfinite(mass))
    throw std::invalid_argument("sph: add_particle: mass = " + std::to_string(mass) + ": must be > 0");
  x_.push_back(x);
  v_.push_back(v);
  ids_.push_back(next_id_);
  m_.push_back(mass);
  rho_.push_back(params_.density);
  p_.push_back(0.0);
  if (!p_div_.empty()) p_div_.push_back(0.0);
  return next_id_++;
}

void Solver::apply_order(const std::vector<std::uint32_t>& order) {
  keep(x_, order), keep(v_, order), keep(ids_, order), keep(m_, order), keep(rho_, order), keep(p_, order);
  if (!p_div_.empty()) keep(p_div_, order);
}

void Solver::remove_particles(std::span<const std::size_t> indices) {
  const std::size_t n = x_.size();
  std::vector<char> gone(n, 0);
  for (const std::size_t i : indices) {
    if (i >= n)
      throw std::out_of_range("sph: remove_particles: index " + std::to_string(i) + " >= size " +
                              std::to_string(n));
    gone[i] = 1;
  }
  std::vector<std::uint32_t> kept;
  kept.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    if (!gone[i]) kept.push_back(static_cast<std::uint32_t>(i));
  if (kept.size() != n) apply_order(kept);
}

void Solver::add_block(const Block& block) {
  const double s = params_.spacing;
  const Eigen::Vector3d extent = block.max - block.min;
  if (!(extent.minCoeff() > 0)) throw std::invalid_argument("sph: block: max must exceed min on every axis");
  const auto count = [&](int a) { return static_cast<int>(std::floor(extent[a] / s + 1e-6)); };
  const int nx = count(0), ny = count(1), nz = count(2);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        add_particle(block.min + s * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5), block.velocity, mass_);
}

void Solver::add_jet(const Jet& jet) {
  if (!(jet.direction.norm() > 0)) throw std::invalid_argument("sph: jet: direction must not be zero");
  if (!(jet.radius > 0)) throw std::invalid_argument("sph: jet: radius must be > 0");
  if (!(jet.speed > 0)) throw std::invalid_argument("sph: jet: speed must be > 0");
  if (!(jet.end >= jet.start)) throw std::invalid_argument("sph: jet: end must not precede start");
  JetState j{jet, jet.direction.normalized(), {}, {}, 0};
  // Any axis not parallel to the direction gives the disc's in-plane basis.
  Eigen::Index axis;
  j.dir.cwiseAbs().minCoeff(&axis);
  j.e1 = j.dir.cross(Eigen::Vector3d::Unit(axis)).normalized();
  j.e2 = j.dir.cross(j.e1);
  jets_.push_back(j);
}

// For a particle inside the box before the step, each face: it may not end closer to the face than
// spacing / 4, or than it was, whichever is closer; if it would, it stops there and loses its velocity into
// the face (inelastic, like the walls' boundary particles at rest). The open top (closed_top false) holds
// nothing.
void Solver::keep_off_the_walls(std::int64_t i, const Eigen::Vector3d& before) {
  const Container& c = *container_;
  const double inset = 0.25 * params_.spacing;
  Eigen::Vector3d& x = x_[i];
  Eigen::Vector3d& v = v_[i];
  if (!((before.array() >= c.min.array()).all() && (before.array() <= c.max.array()).all())) return;
  for (int k = 0; k < 3; ++k) {
    const double lo = std::min(c.min[k] + inset, before[k]);
    if (x[k] < lo) {
      x[k] = lo;
      v[k] = std::max(v[k], 0.0);
    }
    if (k == 1 && !c.closed_top) continue;
    const double hi = std::max(c.max[k] - inset, before[k]);
    if (x[k] > hi) {
      x[k] = hi;
      v[k] = std::min(v[k], 0.0);
    }
  }
}

void Solver::set_container(const Container& box) {
  const double s = params_.spacing;
  const Eigen::Vector3d extent = box.max - box.min;
  if (!(extent.minCoeff() > 0))
    throw std::invalid_argument("sph: container: max must exceed min on every axis");
  if (box.layers < 1) throw std::invalid_argument("sph: container: layers must be >= 1");
  xb_.clear();
  // Per axis: lattice lines from min - (layers - 1/2) s to max + (layers - 1/2) s, as close to `spacing`
  // apart as the extent allows; the wall is every line point outside the box (the top face stays open unless
  // closed_top).
  // A particle s / 2 inside a face sees wall layers up to the support radius: at least ceil(H / s) - 1
  // layers.
  const int L = std::max(box.layers, static_cast<int>(std::ceil(params_.support_factor - 1.0 - 1e-9)));
  int n[3];
  double step[3];
  for (int a = 0; a < 3; ++a) {
    n[a] = std::max(1, static_cast<int>(std::lround(extent[a] / s)));
    step[a] = extent[a] / n[a];
  }
  for (int k = -L; k < n[2] + L; ++k)
    for (int j = -L; j < n[1] + L; ++j)
      for (int i = -L; i < n[0] + L; ++i) {
        const bool inside = i >= 0 && i < n[0] && j >= 0 && j < n[1] && k >= 0 && k < n[2];
        if (inside || (j >= n[1] && !box.closed_top)) continue;
        xb_.push_back(box.min +
                      Eigen::Vector3d((i + 0.5) * step[0], (j + 0.5) * step[1], (k + 0.5) * step[2]));
      }
  // Akinci et al. 2012, eq. 4: Psi_b = gamma rho0 / sum_k W_bk. gamma makes a flat wall on the lattice exact
  // (Psi = particle mass), so a fluid particle next to it has the rest density: a choice of drench.
  const LatticeSums ls = lattice_sums(kernel_, s);
  double planes = 0;
  for (int k = 0; k < std::min<int>(L, static_cast<int>(ls.plane_w.size())); ++k) planes += ls.plane_w[k];
  const double gamma = planes / ls.w;
  bgrid_.build(xb_, kernel_.support());
  bgrid_.mark_near();
  psi_.assign(xb_.size(), 0.0);
  akinci_pseudo_masses(kernel_, bgrid_, xb_, gamma * params_.density, psi_.data());
  walls_ = xb_.size();
  container_ = box;
  xe0_.clear(), vb_.clear(), impulse_ext_.clear();
}

void Solver::set_external_boundary(std::span<const Eigen::Vector3d> x, std::span<const Eigen::Vector3d> v) {
  if (x.size() != v.size())
    throw std::invalid_argument("sph: set_external_boundary: " + std::to_string(x.size()) + " positions, " +
                                std::to_string(v.size()) + " velocities");
  const std::size_t m = x.size();
  xe0_.assign(x.begin(), x.end());
  impulse_ext_.assign(m, Eigen::Vector3d::Zero());
  external_t0_ = time_;
  xb_.resize(walls_ + m);
  psi_.resize(walls_ + m);
  vb_.assign(m ? walls_ + m : 0, Eigen::Vector3d::Zero());
  for (std::size_t k = 0; k < m; ++k) vb_[walls_ + k] = v[k];
  // Akinci et al. 2012, eq. 4, over the samples alone (a mesh near a container wall is another body), with
  // the container's gamma for one layer: a flat sample plane on the fluid's lattice gives the rest density.
  const LatticeSums ls = lattice_sums(kernel_, params_.spacing);
  const double gamma = ls.plane_w[0] / ls.w;
  CellGrid grid;
  grid.build(xe0_, kernel_.support());
  akinci_pseudo_masses(kernel_, grid, xe0_, gamma * params_.density, psi_.data() + walls_);
  move_external_boundary();
}

void Solver::move_external_boundary() {
  const double elapsed = time_ - external_t0_;
  for (std::size_t k = 0; k < xe0_.size(); ++k) xb_[walls_ + k] = xe0_[k] + elapsed * vb_[walls_ + k];
  bgrid_.build(xb_, kernel_.support());
  bgrid_.mark_near();
}

void Solver::add_external_reactions(double dt) {
  // The wall terms of apply_pressure (DFSPH: the divergence solve's p_div_ with p_b = p_i, the
  // constant-density solve's p_ with the capped hydrostatic p_b) and of PCISPH's pressure accelerations,
  // each as the impulse m_i dt a_ib it gave particle i; the sample takes minus that.
  const bool dfsph = params_.pressure_solver == PressureSolver::dfsph;
  const double c = dt / (params_.density * params_.density);
  const std::size_t n = x_.size();
  for (std::size_t i = 0; i < n; ++i) {
    const double pi = p_[i], qi = dfsph ? p_div_[i] : 0.0;
    for_each_wall(i, [&](std::uint32_t b, const Eigen::Vector3d& gb, double hb) {
      if (b < walls_) return;
      const double pb = !dfsph                     ? std::max(pi + hb, 0.0)
                        : params_.hydrostatic_walls ? std::min(std::max(pi + hb, 0.0), 2.0 * pi)
                                                    : pi;
      impulse_ext_[b - walls_] += (c * m_[i] * psi_[b] * (pi + pb + 2.0 * qi)) * gb;
    });
  }
}

void Solver::begin_window(double t, double window_dt) {
  time_ = t;
  if (kill_below_ > -std::numeric_limits<double>::infinity()) {
    std::vector<std::uint32_t> kept;
    kept.reserve(x_.size());
    for (std::size_t i = 0; i < x_.size(); ++i)
      if (!(x_[i].y() < kill_below_)) kept.push_back(static_cast<std::uint32_t>(i));
    if (kept.size() != x_.size()) apply_order(kept);
  }

  const double s = params_.spacing;
  const double window_end = t + window_dt;
  for (JetState& js : jets_) {
    const Jet& jet = js.jet;
    const double layer_dt = s / jet.speed;
    // Layers whose emission time lies before this window were not emitted then and are not emitted now.
    const auto first = static_cast<std::int64_t>(std::ceil((t - jet.start) / layer_dt - 1e-9));
    std::int64_t k = std::max(js.next_layer, first);
    const int m = static_cast<int>(std::floor(jet.radius / s + 1e-9));
    for (;; ++k) {
      const double t_emit = jet.start + static_cast<double>(k) * layer_dt;
      if (!(t_emit < window_end && t_emit < jet.end)) break;
      const Eigen::Vector3d c = jet.center + js.dir * (jet.speed * (t - t_emit));
      for (int a = -m; a <= m; ++a)
        for (int b = -m; b <= m; ++b)
          if ((a * a + b * b) * s * s <= jet.radius * jet.radius * (1 + 1e-9))
            add_particle(c + s * (a * js.e1 + b * js.e2), jet.speed * js.dir, mass_);
    }
    js.next_layer = k;
  }

  if (params_.reorder && !x_.empty()) {
    grid_.build(x_, kernel_.support());
    apply_order(std::vector<std::uint32_t>(grid_.sorted().begin(), grid_.sorted().end()));
  }
}

double Solver::largest_speed() const {
  double m2 = 0;
  const std::int64_t n = static_cast<std::int64_t>(v_.size());
#pragma omp parallel for schedule(static) reduction(max : m2)
  for (std::int64_t i = 0; i < n; ++i) m2 = std::max(m2, v_[i].squaredNorm());
  return std::sqrt(m2);
}

WindowReport Solver::advance(double window_dt) {
  WindowReport w;
  w.particles = size();
  double remaining = window_dt;
  while (remaining > 1e-12 * window_dt) {
    const double vmax = w.steps.empty() ? largest_speed() : w.steps.back().max_speed;
    double dt = std::min(params_.max_dt, vmax > 0 ? params_.cfl * params_.spacing / vmax : params_.max_dt);
    bool limited = false;
    if (!(dt >= params_.min_dt)) dt = params_.min_dt, limited = true;
    // Equal sub-steps up to the window end, so that none is a sliver.
    if (dt < remaining)
      dt = remaining / std::ceil(remaining / dt - 1e-9);
    else
      dt = remaining;
    StepReport r = step(dt);
    r.cfl_limited = limited;
    remaining -= dt;
    w.iterations += r.iterations;
    w.max_iterations = std::max(w.max_iterations, r.iterations);
    w.divergence_iterations += r.divergence_iterations;
    w.max_divergence_iterations = std::max(w.max_divergence_iterations, r.divergence_iterations);
    w.density_error = std::max(w.density_error, r.density_error);
    w.converged = w.converged && r.converged;
    w.cfl_limited = w.cfl_limited || r.cfl_limited;
    w.max_speed = r.max_speed;
    w.steps.push_back(r);
  }
  w.substeps = static_cast<int>(w.steps.size());
  return w;
}

void Solver::build_neighbours(double dt) {
  // PCISPH eq. 8 evaluated for each particle's own neighbourhood instead of the prototype's, always with the
  // rest mass (particle_mass(), not the per-particle masses: delta is a step-size estimate of the Jacobi
  // iteration, and a wetting particle that lost mass must not get a stiffer or softer response). The density
  // change of i per unit of its own pressure is dt^2 / rho0^2 (D_i . E_i + m^2 sum_j |grad W_ij|^2), with D_i
  // the gradient of rho_i and E_i the direction of i's pressure force (walls count twice, see below). Both
  // vanish in a full lattice neighbourhood, where delta_i equals the paper's prototype delta (the factor 1/2
  // of its beta). Near walls D_i . E_i dominates: the prototype delta would overshoot there and the iteration
  // diverge.
  // DFSPH (Bender & Koschier 2017, eq. 8, its factor alpha_i, here for the symmetric pressure term below and
  // the particles' own masses): the same derivative with m_j for the rest mass, d_i = sum_j m_j grad W_ij +
  // sum_b Psi_b grad W_ib, and the full step, rho0^2 / (dt^2 (d_i . e_i + m_i sum_j m_j |grad W_ij|^2)).
  const bool dfsph = params_.pressure_solver == PressureSolver::dfsph;
  const double H = kernel_.support(), H2 = H * H;
  const double c = params_.density * params_.density / ((dfsph ? 1.0 : 2.0) * dt * dt);
  const bool need_w = params_.xsph > 0 || params_.viscosity > 0;
  const Eigen::Vector3d rho_g = params_.hydrostatic_walls ? Eigen::Vector3d(params_.density * params_.gravity)
                                                          : Eigen::Vector3d::Zero();
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  // Cells of edge H, visited cell by cell in cell order: the 9 rows of the 27 cells around a cell are looked
  // up once for all its particles, and the candidates (contiguous in cell order) are tested four at a time
  // in floats with a radius a little larger than H, then exactly in doubles.
  grid_.set_soa(true);
  grid_.build(x_, H, 1);
  const auto sx = grid_.sorted_positions();
  const auto sid = grid_.sorted();
  const auto skey = grid_.sorted_keys();
  const double* SX = grid_.sorted_x().data();
  const double* SY = grid_.sorted_y().data();
  const double* SZ = grid_.sorted_z().data();
  const bool dense = !grid_.hashed();
  const float* FX = grid_.sorted_fx().data();
  const float* FY = grid_.sorted_fy().data();
  const float* FZ = grid_.sorted_fz().data();
  const float H2f = static_cast<float>((H + grid_.float_slack()) * (H + grid_.float_slack()) * (1 + 1e-5));
  const bool use_floats = grid_.float_slack() < 0.01 * H;  // else (a huge domain) doubles only
  const auto bx = bgrid_.sorted_positions();
  const auto bid = bgrid_.sorted();
  const bool walls = !xb_.empty();
  owner_.resize(n), off_.resize(n), count_.resize(n), boff_.resize(n), bcount_.resize(n);
#ifdef _OPENMP
  pairs_.resize(static_cast<std::size_t>(omp_get_max_threads()));
#else
  pairs_.resize(1);
#endif
#pragma omp parallel
  {
#ifdef _OPENMP
    const auto t = static_cast<std::uint32_t>(omp_get_thread_num());
#else
    const std::uint32_t t = 0;
#endif
    PairBuffer& B = pairs_[t];
    B.b.clear(), B.bg.clear(), B.bh.clear();
    std::size_t used = 0;  // B.j, B.g, B.w are written up to here (their size is only the capacity)
    std::array<std::array<std::uint32_t, 2>, 9> ranges;
    int nranges = 0;
    std::uint32_t ranges_key = std::numeric_limits<std::uint32_t>::max(), candidates = 0;
    std::vector<std::uint32_t> hits;  // cell-order indices closer than H (self included)
#pragma omp for schedule(static)
    for (std::int64_t s = 0; s < n; ++s) {
      const std::uint32_t i = sid[s];
      const Eigen::Vector3d xi = sx[s];  // == x_[i]
      const double xx = xi.x(), xy = xi.y(), xz = xi.z();
      const Eigen::Vector3f fxi = (xi - grid_.origin()).cast<float>();  // as the grid's floats
      owner_[i] = t;
      off_[i] = static_cast<std::uint32_t>(used);
      // Scan: candidates closer than H. The distance is computed the same way for every pair (also below),
      // so that a pair is found from both ends or from neither.
      std::size_t nh = 0;
      if (dense) {
        if (skey[s] != ranges_key) {
          ranges_key = skey[s], nranges = grid_.cell_ranges(ranges_key, ranges), candidates = 0;
          for (int q = 0; q < nranges; ++q) candidates += ranges[q][1] - ranges[q][0];
          if (hits.size() < candidates) hits.resize(2 * candidates);
        }
        std::uint32_t* h = hits.data();
        for (int q = 0; q < nranges; ++q) {
          std::uint32_t k = ranges[q][0];
          const std::uint32_t end = ranges[q][1];
#ifdef __SSE2__
          if (use_floats) {
            // Four at a time in floats, against a slightly larger radius; the exact test follows below.
            const __m128 vx = _mm_set1_ps(fxi.x()), vy = _mm_set1_ps(fxi.y()), vz = _mm_set1_ps(fxi.z());
            const __m128 vH2 = _mm_set1_ps(H2f);
            for (; k + 3 < end; k += 4) {
              const __m128 dx = _mm_sub_ps(vx, _mm_loadu_ps(FX + k));
              const __m128 dy = _mm_sub_ps(vy, _mm_loadu_ps(FY + k));
              const __m128 dz = _mm_sub_ps(vz, _mm_loadu_ps(FZ + k));
              const __m128 r2 =
                  _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
              const int mask = _mm_movemask_ps(_mm_cmplt_ps(r2, vH2));
              h[nh] = k, nh += mask & 1;
              h[nh] = k + 1, nh += (mask >> 1) & 1;
              h[nh] = k + 2, nh += (mask >> 2) & 1;
              h[nh] = k + 3, nh += mask >> 3;
            }
          }
#endif
          for (; k < end; ++k) {
            const double dx = xx - SX[k], dy = xy - SY[k], dz = xz - SZ[k];
            h[nh] = k, nh += dx * dx + dy * dy + dz * dz < H2 ? 1 : 0;
          }
        }
      } else {
        grid_.for_each_candidate(xi, [&](std::uint32_t k) {
          const double dx = xx - SX[k], dy = xy - SY[k], dz = xz - SZ[k];
          if (dx * dx + dy * dy + dz * dz < H2) {
            if (nh == hits.size()) hits.resize(2 * nh + 64);
            hits[nh++] = k;
          }
        });
      }
      // Pair terms of the neighbours found.
      if (B.j.size() < used + nh) {
        const std::size_t size = 2 * (used + nh) + 1024;
        B.j.resize(size), B.g.resize(size);
        if (need_w) B.w.resize(size);
      }
      std::uint32_t* Jw = B.j.data() + used;
      Eigen::Vector3d* Gw = B.g.data() + used;
      double* Ww = need_w ? B.w.data() + used : nullptr;
      Eigen::Vector3d d = Eigen::Vector3d::Zero(), e, dm = Eigen::Vector3d::Zero();
      double g2 = 0, g2m = 0;
      std::uint32_t count = 0;
      for (std::size_t q = 0; q < nh; ++q) {
        const std::uint32_t k = hits[q];
        const double dx = xx - SX[k], dy = xy - SY[k], dz = xz - SZ[k];
        const double r2 = dx * dx + dy * dy + dz * dz;
        if (!(r2 < H2) || k == static_cast<std::uint32_t>(s)) continue;  // the exact test; not i itself
        const double dist = std::sqrt(r2);
        const Eigen::Vector3d g = kernel_.gradW(Eigen::Vector3d(dx, dy, dz), dist);
        Jw[count] = sid[k];
        Gw[count] = g;
        if (need_w) Ww[count] = kernel_.W(dist);
        ++count;
        d += g;
        g2 += g.squaredNorm();
        if (dfsph) {
          const double mj = m_[sid[k]];
          dm += mj * g;
          g2m += mj * g.squaredNorm();
        }
      }
      used += count;
      count_[i] = count;
      d *= mass_;
      e = d;
      Eigen::Vector3d em = dm;
      boff_[i] = static_cast<std::uint32_t>(B.b.size());
      if (walls && bgrid_.maybe_near(xi)) {
        bgrid_.for_each_candidate(xi, [&](std::uint32_t k) {
          const Eigen::Vector3d r = xi - bx[k];
          const double r2 = r.squaredNorm();
          if (r2 < H2) {
            const std::uint32_t b = bid[k];
            const Eigen::Vector3d gb = kernel_.gradW(r, std::sqrt(r2));
            B.b.push_back(b);
            B.bg.push_back(gb);
            B.bh.push_back(rho_g.dot(xb_[b] - xi));
            const Eigen::Vector3d g = psi_[b] * gb;
            d += g;
            e += 2.0 * g;
            dm += g;
            em += 2.0 * g;
          }
        });
      }
      bcount_[i] = static_cast<std::uint32_t>(B.b.size()) - boff_[i];
      const double response = dfsph ? dm.dot(em) + m_[i] * g2m : d.dot(e) + mass_ * mass_ * g2;
      stiffness_[i] = response > 0 ? c / response : 0.0;
    }
  }
}


void Solver::compute_densities_at_x() {
  // rho_i = sum_j m_j W_ij (j = i included) + sum_b Psi_b W_ib
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  const bool stored_w = params_.xsph > 0 || params_.viscosity > 0;
  const double* xp = x_.data()->data();  // x_ as 3 n doubles
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    double sum = m_[i] * kernel_.W0();
    if (stored_w) {
      for_each_neighbour(i, [&](std::uint32_t j, const Eigen::Vector3d&, double w) { sum += m_[j] * w; });
    } else {
      const auto J = neighbour_indices(i);
      sum += density_sum(kernel_, xp, m_.data(), J.data(), static_cast<std::uint32_t>(J.size()), x_[i]);
    }
    double wall = 0;
    for_each_wall(i, [&](std::uint32_t b, const Eigen::Vector3d&, double) {
      wall += psi_[b] * kernel_.W((x_[i] - xb_[b]).norm());
    });
    rho_[i] = sum + wall;
  }
}

StepReport Solver::step(double dt) {
  const auto t0 = std::chrono::steady_clock::now();
  StepReport r;
  r.dt = dt;
  const std::int64_t n = static_cast<std::int64_t>(x_.size());
  if (n == 0) {
    time_ += dt;
    return r;
  }
  const bool dfsph = params_.pressure_solver == PressureSolver::dfsph;
  x_pred_.resize(n);
  a_other_.assign(n, params_.gravity);
  a_pressure_.assign(n, Eigen::Vector3d::Zero());
  rho_.resize(n);
  p_.resize(n, 0.0);
  stiffness_.resize(n);
  if (!xe0_.empty()) move_external_boundary();
  build_neighbours(dt);

  // DFSPH (Bender & Koschier 2017, Algorithm 1): densities and factors at x(t), the divergence-free solve on
  // v(t), then the non-pressure forces and the constant-density solve. PCISPH: the non-pressure forces, then
  // its iterations.
  if (dfsph) {
    compute_densities_at_x();
    divergence_solve(dt, r);
  } else if (params_.xsph > 0 || params_.viscosity > 0) {
    compute_densities_at_x();
  }
  if (params_.xsph > 0) apply_xsph();
  if (params_.viscosity > 0) add_viscosity();
  if (dfsph)
    density_solve(dt, r);
  else
    pcisph_solve(dt, r);
  if (!xe0_.empty()) add_external_reactions(dt);

  // Symplectic Euler: PCISPH with its corrected pressure accelerations; DFSPH's v_ already holds v(t + dt).
  const bool hard_walls = params_.hard_walls && container_.has_value();
  double speed2 = 0;
#pragma omp parallel for schedule(static) reduction(max : speed2)
  for (std::int64_t i = 0; i < n; ++i) {
    if (!dfsph) v_[i] += dt * (a_other_[i] + a_pressure_[i]);
    const Eigen::Vector3d before = x_[i];
    x_[i] += dt * v_[i];
    if (!shift_.empty()) x_[i] += shift_[i];
    if (hard_walls) keep_off_the_walls(i, before);
    speed2 = std::max(speed2, v_[i].squaredNorm());
  }
  time_ += dt;
  r.max_speed = std::sqrt(speed2);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace drench::sph
