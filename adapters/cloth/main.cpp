// drench-cloth: the reference implicit cloth solver as a participant. Per window: x0, backward-Euler
// steps to the candidate x1, then the coupler's corrections applied in place.
#include <drench/participant.hpp>

#include <chrono>
#include <cstring>
#include <span>
#include <vector>

#include "adapter_support.hpp"
#include "drench/energy/ledger.hpp"
#include "drench/scene/mesh_source.hpp"
#include "solvers/cloth/solver.hpp"

namespace {

// What the published contact masses are against the node masses, and the momentum of the coupler's
// impulses that the cloth did not take, per window: |Σ J - Σ m Δv| / Σ |J| with J = m_published Δv the
// impulses the coupler applied with the published masses and Δv the change of each node's velocity from
// its candidate (0 for "lumped"; in a repeated window J is what the cloth took through its implicit step,
// and the deficit what went into its pins).
class ResponseFigures {
 public:
  explicit ResponseFigures(size_t n) : v_candidate_(n), published_(n) {}

  // After the candidate step, with the inverse masses the cloth published for the window.
  void before(const drench::cloth::Solver& cloth, std::span<const double> inv) {
    std::copy(cloth.velocities().begin(), cloth.velocities().end(), v_candidate_.begin());
    for (size_t i = 0; i < inv.size(); ++i) {
      published_[i] = inv[i] > 0 ? 1.0 / inv[i] : 0.0;
      if (!(inv[i] > 0)) continue;
      const double ratio = published_[i] / cloth.node_masses()[i];
      ratio_max_ = std::max(ratio_max_, ratio);
      ratio_sum_ += ratio;
      ++ratio_samples_;
    }
  }

  // After the corrections: the coupler's impulse on node i is published_i times the velocity change it
  // asked for, which equals the node's change where it was applied as a velocity; in a repeated window
  // the cloth's own change differs and `applied` holds the impulses.
  void after(const drench::cloth::Solver& cloth, std::span<const Eigen::Vector3d> applied = {}) {
    Eigen::Vector3d deficit = Eigen::Vector3d::Zero();
    double impulses = 0;
    for (size_t i = 0; i < v_candidate_.size(); ++i) {
      const Eigen::Vector3d dv = cloth.velocities()[i] - v_candidate_[i];
      const Eigen::Vector3d j = applied.empty() ? Eigen::Vector3d(published_[i] * dv) : applied[i];
      deficit += j - cloth.node_masses()[i] * dv;
      impulses += j.norm();
    }
    if (impulses > 0) deficit_max_ = std::max(deficit_max_, deficit.norm() / impulses);
    deficit_sum_ += deficit.norm();
    impulse_sum_ += impulses;
  }

  void write(nlohmann::json& j) const {
    j["contact_mass_ratio_max"] = ratio_max_;  // the published contact masses over the node masses
    j["contact_mass_ratio_mean"] = ratio_samples_ ? ratio_sum_ / double(ratio_samples_) : 1.0;
    j["momentum_deficit_max"] = deficit_max_;
    j["momentum_deficit_mean"] = impulse_sum_ > 0 ? deficit_sum_ / impulse_sum_ : 0.0;
  }

 private:
  std::vector<Eigen::Vector3d> v_candidate_;
  std::vector<double> published_;
  double ratio_max_ = 1, ratio_sum_ = 0;
  long ratio_samples_ = 0;
  double deficit_max_ = 0, deficit_sum_ = 0, impulse_sum_ = 0;
};

// Implicit coupling: what a repeat of the window restores (the window's start and the step's candidate x1,
// v1 with the masses published for it), and the repeat itself: the daemon's impulses taken through the
// step's implicit system (Solver::respond: with one step per window exactly the step that had them as
// external impulses).
class Checkpoint {
 public:
  explicit Checkpoint(size_t n) : x_start_(n), x_(n), v_(n), inv_(n), impulse_(n) {}

  void save_start(const drench::cloth::Solver& cloth) { copy(cloth.positions(), x_start_); }
  void save_candidate(const drench::cloth::Solver& cloth, std::span<const double> inv) {
    copy(cloth.positions(), x_);
    copy(cloth.velocities(), v_);
    std::copy(inv.begin(), inv.end(), inv_.begin());
  }
  // The impulse records of the last advance (read before state() lets them go).
  void take_impulses(std::span<const drench::CorrectionRecord> records) {
    std::fill(impulse_.begin(), impulse_.end(), Eigen::Vector3d::Zero());
    for (const drench::CorrectionRecord& c : records)
      if (c.kind == drench::CorrectionKind::impulse && c.index < impulse_.size())
        impulse_[c.index] = Eigen::Vector3d(c.value[0], c.value[1], c.value[2]);
  }
  // Restores the candidate, responds to the impulses and writes the repeat's state; its time to seconds.
  void repeat(drench::cloth::Solver& cloth, const drench::State& s, double dt, double& seconds) const {
    copy(x_, cloth.positions());
    copy(v_, cloth.velocities());
    const auto t0 = std::chrono::steady_clock::now();
    cloth.respond(impulse_, dt);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::memcpy(s.x0.data(), x_start_.data(), x_start_.size() * sizeof(Eigen::Vector3d));
    std::memcpy(s.x1.data(), cloth.positions().data(), x_start_.size() * sizeof(Eigen::Vector3d));
    std::copy(inv_.begin(), inv_.end(), s.inv_mass.begin());
  }
  std::span<const Eigen::Vector3d> impulses() const { return impulse_; }

 private:
  static void copy(std::span<const Eigen::Vector3d> from, std::span<Eigen::Vector3d> to) {
    std::copy(from.begin(), from.end(), to.begin());
  }
  std::vector<Eigen::Vector3d> x_start_, x_, v_;
  std::vector<double> inv_;
  std::vector<Eigen::Vector3d> impulse_;
};

}  // namespace

int main(int argc, char** argv) {
  return drench::adapter::run_adapter(argc, argv, "cloth", [](drench::adapter::Context& ctx) {
    const auto& spec = *ctx.spec;
    const auto& settings = *spec.cloth();
    const auto mesh = drench::scene::build_mesh(settings.mesh);
    const auto pinned = drench::scene::pinned_vertices(settings, spec.name, mesh, ctx.scene.file);
    drench::cloth::Params params;
    params.areal_density = settings.areal_density;
    params.stretch = settings.stretch;
    params.bend = settings.bend;
    params.damping = settings.damping;
    params.gravity = ctx.scene.gravity;
    params.cg_tolerance = settings.cg_tolerance;
    drench::cloth::Solver cloth(mesh.vertices, mesh.triangles, params);
    cloth.pin(pinned);
    const size_t n = cloth.size();
    const std::vector<std::array<int32_t, 3>> triangles(mesh.triangles.begin(), mesh.triangles.end());

    // Wetting: the coupler sends node masses (dry + absorbed); saturation = absorbed / (capacity * dry).
    const std::vector<double> dry(cloth.node_masses().begin(), cloth.node_masses().end());
    std::vector<double> saturation(ctx.scene.wetting ? n : 0, 0.0);
    auto write_frame = [&](int frame, double t) {
      for (size_t i = 0; i < saturation.size(); ++i)
        saturation[i] = (cloth.node_masses()[i] - dry[i]) / (ctx.scene.wetting->capacity * dry[i]);
      drench::PointScalars scalars;
      if (!saturation.empty()) scalars.emplace_back("saturation", saturation);
      ctx.frames->write_mesh(frame, t, cloth.positions(), mesh.triangles, scalars);
    };

    // The energy ledger: kinetic, gravitational and elastic (membrane + bending) energy after each window,
    // the mass wetting brings in or takes out with its energy, and the largest edge stretch.
    const Eigen::Vector3d g = ctx.scene.gravity;
    const auto edges = drench::energy::mesh_edges(mesh.triangles);
    std::vector<double> rest(edges.size());
    for (size_t k = 0; k < edges.size(); ++k) rest[k] = (mesh.vertices[edges[k][0]] - mesh.vertices[edges[k][1]]).norm();
    drench::energy::Series ledger;
    double stretch_max = 0, work_in = 0, work_out = 0, dry_mass = 0;
    for (double m : dry) dry_mass += m;
    auto sample = [&] {
      const auto e = drench::energy::point_energy(cloth.positions(), cloth.velocities(), cloth.node_masses(), g);
      ledger.add(e.kinetic, e.potential, cloth.elastic_energy(), work_in, work_out, dry_mass);
      ledger.height_min = std::min(ledger.height_min, e.height_min);
      stretch_max = std::max(stretch_max, drench::energy::stretch_max(cloth.positions(), edges, rest));
    };

    drench::Participant p(spec.name, ctx.uri);
    p.declare(drench::Role::cloth, n, cloth.inverse_masses(), triangles, /*repeats=*/true);
    if (ctx.frames) write_frame(0, 0.0);
    sample();
    long steps = 0, cg_iterations = 0, not_converged = 0, windows = 0;
    int cg_max = 0;
    double residual_max = 0, solver_seconds = 0;
    // The coupler moves a touched node by dt Δv against its neighbours. With its lumped mass that move
    // stores about (ω dt)² times the kinetic energy the impulse gave (a light cloth under heavy water
    // blows up: the added-mass instability); by default it publishes the mass the backward-Euler step gives
    // the node along its normal (Solver::contact_inverse_masses), so that the impulse pays for that energy.
    const std::string response = spec.raw.value("response", std::string("one_ring"));
    using drench::cloth::ContactMass;
    const ContactMass contact_mass = response == "lumped"     ? ContactMass::lumped
                                     : response == "diagonal" ? ContactMass::diagonal
                                                              : ContactMass::one_ring;
    ResponseFigures figures(n);
    Checkpoint checkpoint(n);
    long repeats = 0;
    drench::cloth::WindowReport r;  // of the window's first pass
    while (auto w = p.next_window()) {
      if (w->reads_checkpoint()) checkpoint.take_impulses(p.last_corrections());
      drench::State s = p.state(n);
      if (w->writes_checkpoint()) {
        checkpoint.save_start(cloth);
        r = drench::adapter::publish_window(s, cloth.positions(), solver_seconds, [&] {
          auto report = cloth.advance(w->dt, settings.substeps);
          // Node masses may change (wetting); the stiffness is the candidate step's.
          const std::vector<double> inv = cloth.contact_inverse_masses(w->dt, contact_mass);
          std::copy(inv.begin(), inv.end(), s.inv_mass.begin());
          return report;
        });
        checkpoint.save_candidate(cloth, s.inv_mass);
        figures.before(cloth, s.inv_mass);
      } else {
        ++repeats;
        checkpoint.repeat(cloth, s, w->dt, solver_seconds);
      }
      p.advance({cloth.positions().data()->data(), 3 * n}, {cloth.velocities().data()->data(), 3 * n});
      if (!p.window_complete()) continue;
      figures.after(cloth, w->reads_checkpoint() ? checkpoint.impulses() : std::span<const Eigen::Vector3d>{});
      for (const drench::MassChange& c : p.mass_changes()) {
        const int i = static_cast<int>(c.index);
        const double dm = c.mass - cloth.node_masses()[i];
        (dm > 0 ? work_in : work_out) += drench::energy::mechanical(cloth.positions()[i], cloth.velocities()[i], std::abs(dm), g);
        cloth.set_node_mass(i, c.mass);
      }
      sample();
      steps += r.steps;
      cg_iterations += r.cg_iterations;
      cg_max = std::max(cg_max, r.cg_iterations_max);
      residual_max = std::max(residual_max, r.cg_residual_max);
      not_converged += r.not_converged_steps;
      ++windows;
      if (ctx.frame_due(w->index))
        write_frame(ctx.frame_of(w->index), w->t + w->dt);
    }
    p.finalize();
    ctx.summary["windows"] = windows;
    ctx.summary["solver_seconds"] = solver_seconds;
    ctx.summary["steps"] = steps;
    ctx.summary["cg_iterations_mean"] = steps ? double(cg_iterations) / double(steps) : 0.0;
    ctx.summary["cg_iterations_max"] = cg_max;
    ctx.summary["cg_residual_max"] = residual_max;
    ctx.summary["steps_not_converged"] = not_converged;
    ctx.summary["vertices"] = n;
    ctx.summary["triangles"] = mesh.triangles.size();
    ctx.summary["energy"] = ledger.to_json();
    ctx.summary["stretch_max"] = stretch_max;
    ctx.summary["response"] = response;
    ctx.summary["repeats"] = repeats;  // windows redone for the implicit scheme
    figures.write(ctx.summary);
    if (ctx.scene.wetting) {
      double absorbed = 0;
      for (size_t i = 0; i < n; ++i) absorbed += cloth.node_masses()[i] - dry[i];
      ctx.summary["absorbed_mass"] = absorbed;  // what this solver's node masses hold beyond the dry cloth
    }
  });
}
