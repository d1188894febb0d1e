// drench-sph: the reference PCISPH solver as a participant. Per window: emission and removal, x0, the
// solver's sub-steps to the candidate x1, then the coupler's corrections applied in place. With
// coupling.method boundary_particles the meshes' boundary samples of the last corrections are the solver's
// moving boundary for the window, and the impulses it put on them go back with the state.
#include <drench/participant.hpp>

#include <cmath>
#include <limits>

#include "adapter_support.hpp"
#include "drench/energy/ledger.hpp"
#include "solvers/sph/solver.hpp"

int main(int argc, char** argv) {
  return drench::adapter::run_adapter(argc, argv, "sph", [](drench::adapter::Context& ctx) {
    const auto& spec = *ctx.spec;
    const auto& fluid = *spec.sph();
    drench::sph::Params params;
    params.spacing = fluid.spacing;
    params.density = fluid.density;
    params.viscosity = fluid.viscosity;
    params.gravity = ctx.scene.gravity;
    params.pressure_solver = fluid.pressure_solver == "pcisph" ? drench::sph::PressureSolver::pcisph : drench::sph::PressureSolver::dfsph;
    drench::sph::Solver sph(params);
    for (const auto& b : fluid.blocks) sph.add_block({b.min, b.max, b.velocity});
    for (const auto& j : fluid.emitters)
      sph.add_jet({j.center, j.direction, j.radius, j.speed, j.start, j.end});
    if (std::isfinite(fluid.kill_below)) sph.set_kill_below(fluid.kill_below);
    if (fluid.container) sph.set_container({fluid.container->lo, fluid.container->hi});

    // The energy ledger: what the fluid holds after each window, what emitters brought in and what the kill
    // plane and absorption took out, and every particle's speed against its energy bound.
    const Eigen::Vector3d g = ctx.scene.gravity;
    drench::energy::Series ledger;
    // v_in: the largest speed a block, an emitter or a moving mesh gives; y_top: the highest point fluid
    // starts from (the block particles, the emitters' discs).
    double v_in = 0, y_top = -std::numeric_limits<double>::infinity();
    for (const auto& b : fluid.blocks) v_in = std::max(v_in, b.velocity.norm());
    for (const auto& j : fluid.emitters) {
      v_in = std::max(v_in, j.speed);
      const double c = g.norm() > 0 ? std::abs(j.direction.normalized().dot(g.normalized())) : 1.0;
      y_top = std::max(y_top, drench::energy::height(j.center, g) + j.radius * std::sqrt(std::max(1.0 - c * c, 0.0)));
    }
    for (const auto& q : ctx.scene.participants)
      if (const auto* mesh = q.kinematic()) v_in = std::max(v_in, mesh->motion_velocity.norm());
    for (const Eigen::Vector3d& x : sph.positions()) y_top = std::max(y_top, drench::energy::height(x, g));
    drench::energy::SpeedBound speed_bound(v_in, y_top, g);
    double work_in = 0, work_out = 0;
    auto fluid_energy = [&] { return drench::energy::point_energy(sph.positions(), sph.velocities(), sph.masses(), g); };
    auto sample = [&](const drench::energy::PointEnergy& e, double mass_in) {
      ledger.add(e.kinetic, e.potential, 0.0, work_in, work_out, mass_in);
      ledger.height_min = std::min(ledger.height_min, e.height_min);
      speed_bound.add(sph.positions(), sph.velocities());
    };

    auto total_mass = [&] {
      double m = 0;
      for (double x : sph.masses()) m += x;
      return m;
    };
    // The fluid's mass ledger (wetting moves mass into the cloth; drench run checks the books).
    const double mass_initial = total_mass();
    double mass_emitted = 0, mass_killed = 0, mass_absorbed = 0;
    std::vector<size_t> absorbed;
    auto write_frame = [&](int frame, double t) {
      drench::PointScalars scalars;
      if (ctx.scene.wetting) scalars.emplace_back("mass", sph.masses());
      ctx.frames->write_particles(frame, t, sph.positions(), sph.velocities(), scalars, sph.ids());
    };

    if (ctx.frames) {  // particle frames in the scene's output.particles formats
      const std::string& f = ctx.scene.output_particles;
      ctx.frames = std::make_unique<drench::FrameSeries>(ctx.out / "frames", spec.name,
                                                         f == "ply"    ? drench::ParticleFormat::ply
                                                         : f == "both" ? drench::ParticleFormat::both
                                                                       : drench::ParticleFormat::vtk);
    }
    drench::Participant p(spec.name, ctx.uri);
    std::vector<double> inv_mass(sph.size());
    for (size_t i = 0; i < sph.size(); ++i) inv_mass[i] = 1.0 / sph.masses()[i];
    p.declare(drench::Role::fluid, sph.size(), inv_mass);
    if (ctx.frames) write_frame(0, 0.0);
    sample(fluid_energy(), mass_initial);
    // The boundary-particle baseline: the samples of the last corrections (#m x 6) and what the fluid put on
    // them over the run (N s), for the momentum books (summary "boundary_particles").
    const bool baseline = ctx.scene.method == drench::scene::CouplingMethod::boundary_particles;
    std::vector<Eigen::Vector3d> bx, bv;
    Eigen::Vector3d boundary_impulse = Eigen::Vector3d::Zero();
    auto momentum = [&] {
      Eigen::Vector3d P = Eigen::Vector3d::Zero();
      for (size_t i = 0; i < sph.size(); ++i) P += sph.masses()[i] * sph.velocities()[i];
      return P;
    };
    const Eigen::Vector3d momentum_initial = momentum();
    size_t samples_max = 0;
    auto take_boundary = [&] {
      const auto b = p.boundary_samples();
      const size_t m = b.size() / 6;
      bx.resize(m), bv.resize(m);
      for (size_t k = 0; k < m; ++k) {
        bx[k] = {b[6 * k], b[6 * k + 1], b[6 * k + 2]};
        bv[k] = {b[6 * k + 3], b[6 * k + 4], b[6 * k + 5]};
      }
      samples_max = std::max(samples_max, m);
      sph.set_external_boundary(bx, bv);
    };
    auto report_reactions = [&] {
      const auto J = sph.external_boundary_impulses();
      drench::span<double> r = p.reactions(J.size());
      for (size_t k = 0; k < J.size(); ++k) {
        for (int a = 0; a < 3; ++a) r[3 * k + a] = J[k][a];
        boundary_impulse += J[k];
      }
    };
    long substeps = 0, iterations = 0, divergence_iterations = 0, not_converged = 0, windows = 0;
    size_t particles_max = 0;
    double density_error_max = 0, density_error_sum = 0, solver_seconds = 0;
    while (auto w = p.next_window()) {
      const double before = total_mass();
      const drench::energy::PointEnergy e_before = fluid_energy();
      double killed = 0, killed_energy = 0;
      for (size_t i = 0; i < sph.size(); ++i)
        if (sph.positions()[i].y() < fluid.kill_below) {  // begin_window's kill plane
          killed += sph.masses()[i];
          killed_energy += drench::energy::mechanical(sph.positions()[i], sph.velocities()[i], sph.masses()[i], g);
        }
      sph.begin_window(w->t, w->dt);
      mass_killed += killed;
      mass_emitted += total_mass() - before + killed;
      work_out += killed_energy;
      work_in += fluid_energy().total() - e_before.total() + killed_energy;  // the emitters' layers
      const size_t n = sph.size();
      drench::State s = p.state(n);
      for (size_t i = 0; i < n; ++i) s.inv_mass[i] = 1.0 / sph.masses()[i];
      if (baseline) take_boundary();
      const drench::sph::WindowReport r = drench::adapter::publish_window(
          s, sph.positions(), solver_seconds, [&] { return sph.advance(w->dt); });
      if (baseline) report_reactions();
      p.advance({sph.positions().data()->data(), 3 * n}, {sph.velocities().data()->data(), 3 * n});
      // Wetting: particles that gave mass to the cloth get their new mass; fully absorbed ones go; drips come.
      absorbed.clear();
      for (const drench::MassChange& c : p.mass_changes()) {
        const double dm = sph.masses()[c.index] - c.mass;
        mass_absorbed += dm;
        work_out += drench::energy::mechanical(sph.positions()[c.index], sph.velocities()[c.index], dm, g);
        if (c.mass == 0) absorbed.push_back(c.index);
        sph.masses()[c.index] = c.mass;
      }
      if (!absorbed.empty()) sph.remove_particles(absorbed);
      for (const drench::Emission& e : p.emitted()) {  // drips from a wet cloth
        sph.add_particle({e.position[0], e.position[1], e.position[2]}, {e.velocity[0], e.velocity[1], e.velocity[2]}, e.mass);
        mass_absorbed -= e.mass;
        work_in += drench::energy::mechanical(sph.positions().back(), sph.velocities().back(), e.mass, g);
      }
      sample(fluid_energy(), mass_initial + mass_emitted);
      substeps += r.substeps;
      iterations += r.iterations;
      divergence_iterations += r.divergence_iterations;
      not_converged += r.converged ? 0 : 1;
      density_error_max = std::max(density_error_max, r.density_error);
      density_error_sum += r.density_error;
      particles_max = std::max(particles_max, n);
      ++windows;
      if (ctx.frame_due(w->index))
        write_frame(ctx.frame_of(w->index), w->t + w->dt);
    }
    p.finalize();
    ctx.summary["windows"] = windows;
    ctx.summary["solver_seconds"] = solver_seconds;
    ctx.summary["substeps"] = substeps;
    ctx.summary["pressure_solver"] = fluid.pressure_solver;
    // Per sub-step: the constant-density (DFSPH) or PCISPH iterations, and DFSPH's divergence-free ones.
    ctx.summary["pressure_iterations_mean"] = substeps ? double(iterations) / double(substeps) : 0.0;
    ctx.summary["divergence_iterations_mean"] = substeps ? double(divergence_iterations) / double(substeps) : 0.0;
    ctx.summary["density_error_max"] = density_error_max;
    ctx.summary["density_error_mean"] = windows ? density_error_sum / double(windows) : 0.0;
    ctx.summary["windows_not_converged"] = not_converged;
    ctx.summary["particles_max"] = particles_max;
    ctx.summary["particle_mass"] = sph.particle_mass();
    ctx.summary["mass"] = {{"initial", mass_initial}, {"emitted", mass_emitted}, {"killed", mass_killed},
                           {"absorbed", mass_absorbed}, {"final", total_mass()}};
    ctx.summary["energy"] = ledger.to_json();
    if (baseline)
      ctx.summary["boundary_particles"] = {
          {"samples_max", samples_max},
          {"impulse", {boundary_impulse.x(), boundary_impulse.y(), boundary_impulse.z()}},
          {"momentum_initial", {momentum_initial.x(), momentum_initial.y(), momentum_initial.z()}},
          {"momentum_final", {momentum().x(), momentum().y(), momentum().z()}}};
    ctx.summary["speed_bound"] = speed_bound.json();
  });
}
