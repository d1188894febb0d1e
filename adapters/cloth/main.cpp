// drench-cloth: the reference implicit cloth solver as a participant. Per window: x0, backward-Euler
// steps to the candidate x1, then the coupler's corrections applied in place.
#include <drench/participant.hpp>

#include "adapter_support.hpp"
#include "drench/energy/ledger.hpp"
#include "drench/scene/mesh_source.hpp"
#include "solvers/cloth/solver.hpp"

int main(int argc, char** argv) {
  return drench::adapter::run_adapter(argc, argv, "cloth", [](drench::adapter::Context& ctx) {
    const auto& spec = *ctx.spec;
    const auto mesh = drench::scene::build_mesh(spec.mesh);
    const auto pinned = drench::scene::pinned_vertices(spec, mesh, ctx.scene.file);
    drench::cloth::Params params;
    params.areal_density = spec.areal_density;
    params.stretch = spec.stretch;
    params.bend = spec.bend;
    params.damping = spec.damping;
    params.gravity = ctx.scene.gravity;
    params.cg_tolerance = spec.cg_tolerance;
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
    p.declare(drench::Role::cloth, n, cloth.inverse_masses(), triangles);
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
    double contact_mass_ratio_max = 1, contact_mass_ratio_sum = 0;
    long contact_mass_samples = 0;
    // The coupler conserves momentum with the published masses; the cloth's own change is Σ m Δv. Their
    // difference over the published impulses, Σ |m_pub Δv|, per window: what the cloth did not take.
    std::vector<Eigen::Vector3d> v_candidate(n);
    std::vector<double> published(n);
    double momentum_deficit_max = 0, deficit_sum = 0, impulse_sum = 0;
    while (auto w = p.next_window()) {
      drench::State s = p.state(n);
      const drench::cloth::WindowReport r =
          drench::adapter::coupled_window(p, s, cloth.positions(), cloth.velocities(), solver_seconds, [&] {
            auto report = cloth.advance(w->dt, spec.substeps);
            // Node masses may change (wetting); the stiffness is the candidate step's.
            const std::vector<double> inv = cloth.contact_inverse_masses(w->dt, contact_mass);
            std::copy(inv.begin(), inv.end(), s.inv_mass.begin());
            std::copy(cloth.velocities().begin(), cloth.velocities().end(), v_candidate.begin());
            for (size_t i = 0; i < n; ++i) {
              published[i] = inv[i] > 0 ? 1.0 / inv[i] : 0.0;
              if (!(inv[i] > 0)) continue;
              const double ratio = published[i] / cloth.node_masses()[i];
              contact_mass_ratio_max = std::max(contact_mass_ratio_max, ratio);
              contact_mass_ratio_sum += ratio;
              ++contact_mass_samples;
            }
            return report;
          });
      {
        Eigen::Vector3d deficit = Eigen::Vector3d::Zero();
        double impulses = 0;
        for (size_t i = 0; i < n; ++i) {
          const Eigen::Vector3d dv = cloth.velocities()[i] - v_candidate[i];
          deficit += (published[i] - cloth.node_masses()[i]) * dv;
          impulses += published[i] * dv.norm();
        }
        if (impulses > 0) momentum_deficit_max = std::max(momentum_deficit_max, deficit.norm() / impulses);
        deficit_sum += deficit.norm();
        impulse_sum += impulses;
      }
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
    // The published contact masses over the node masses (1 for "lumped").
    ctx.summary["response"] = response;
    ctx.summary["contact_mass_ratio_max"] = contact_mass_ratio_max;
    ctx.summary["momentum_deficit_max"] = momentum_deficit_max;
    ctx.summary["momentum_deficit_mean"] = impulse_sum > 0 ? deficit_sum / impulse_sum : 0.0;
    ctx.summary["contact_mass_ratio_mean"] =
        contact_mass_samples ? contact_mass_ratio_sum / double(contact_mass_samples) : 1.0;
    if (ctx.scene.wetting) {
      double absorbed = 0;
      for (size_t i = 0; i < n; ++i) absorbed += cloth.node_masses()[i] - dry[i];
      ctx.summary["absorbed_mass"] = absorbed;  // what this solver's node masses hold beyond the dry cloth
    }
  });
}
