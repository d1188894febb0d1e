#include "wetting_stage.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "drench/scene/mesh_source.hpp"

namespace drench::daemon {
namespace tr = transport;

WettingStage::WettingStage(const scene::Scene& s, const std::vector<tr::Role>& roles)
    : roles_(roles), rest_mass_(roles.size(), 0.0), mass_(roles.size()), gravity_(s.gravity),
      thickness_(s.coupling.thickness) {
  wetting::Params p;
  p.absorption = s.wetting->absorption;
  p.diffusion = s.wetting->diffusion;
  p.capacity = s.wetting->capacity;
  p.drip = drip_ = s.wetting->drip;
  for (size_t b = 0; b < roles.size(); ++b) {
    const scene::ParticipantSpec& spec = s.participants[b];
    // An external participant's keys are its own: an external fluid's particles are taken at the reference
    // SPH's defaults; an external cloth has no mesh in the scene, which build_mesh refuses.
    if (roles[b] == tr::Role::fluid) {
      const scene::SphSpec fluid = spec.sph() ? *spec.sph() : scene::SphSpec{};
      rest_mass_[b] = fluid.density * fluid.spacing * fluid.spacing * fluid.spacing;
    }
    if (roles[b] != tr::Role::cloth) continue;
    const scene::ClothSpec cloth = spec.cloth() ? *spec.cloth() : scene::ClothSpec{};
    const scene::TriangleMesh mesh = scene::build_mesh(cloth.mesh);
    const std::vector<double> dry =
        wetting::lumped_masses(mesh.vertices, mesh.triangles, cloth.areal_density);
    cloths_.push_back({static_cast<int>(b), wetting::Model(p, mesh.vertices, mesh.triangles, dry), dry});
  }
}

void WettingStage::check_applied(const std::vector<BodyView>& bodies) {
  for (const Cloth& c : cloths_) {
    const auto w = bodies[c.body].inv_mass;
    for (size_t i = 0; i < w.size() && i < c.sent.size(); ++i)
      // A cloth may publish more than its node mass (its stiffness for the window, adapters/cloth), never
      // less.
      if (w[i] > 0) mismatch_ = std::max(mismatch_, (c.sent[i] - 1.0 / w[i]) / c.sent[i]);
  }
}

void WettingStage::run(const std::vector<BodyView>& bodies, const CouplingResult& r, double dt,
                       std::vector<std::vector<tr::WireCorrection>>& wire) {
  const auto t0 = std::chrono::steady_clock::now();
  double before = 0, after = 0;
  int fluid = -1;  // the body that receives drips
  for (size_t b = 0; b < bodies.size() && fluid < 0; ++b)
    if (roles_[b] == tr::Role::fluid) fluid = static_cast<int>(b);
  uint64_t emitted = 0;
  for (size_t b = 0; b < bodies.size(); ++b) {
    if (roles_[b] != tr::Role::fluid) continue;
    const auto w = bodies[b].inv_mass;
    mass_[b].resize(w.size());
    for (size_t i = 0; i < w.size(); ++i) before += mass_[b][i] = w[i] > 0 ? 1.0 / w[i] : 0.0;  // w = 0: not absorbed
  }
  for (Cloth& c : cloths_) {
    before += c.model.total_absorbed();
    for (size_t b = 0; b < bodies.size(); ++b) {
      if (roles_[b] != tr::Role::fluid) continue;
      mine_.clear();
      for (const ContactRecord& k : r.contacts)
        if (k.mesh_body == c.body && k.particle_body == static_cast<int>(b)) mine_.push_back(k);
      c.model.absorb(mine_, mass_[b], rest_mass_[b], dt);
    }
    substeps_max_ = std::max(substeps_max_, c.model.diffuse(dt));
    if (drip_ && fluid >= 0 && emitted < tr::kMaxEmitsPerWindow) {
      // Drips go to the scene's first fluid, as new points after its n: emit, velocity and mass records.
      const BodyView& b = bodies[c.body];
      x_end_.resize(b.x0.size());
      v_end_.resize(b.x0.size());
      for (size_t i = 0; i < b.x0.size(); ++i) v_end_[i] = (b.x1[i] - b.x0[i]) / dt;
      for (const Correction& k : r.corrections[c.body]) v_end_[k.index] = k.velocity;
      for (size_t i = 0; i < b.x0.size(); ++i) x_end_[i] = b.x0[i] + dt * v_end_[i];
      for (const wetting::Drip& d : c.model.drip(x_end_, v_end_, gravity_, rest_mass_[fluid], 2 * thickness_,
                                                 tr::kMaxEmitsPerWindow - emitted)) {
        const auto index = static_cast<uint32_t>(bodies[fluid].x0.size() + emitted++);
        auto& w = wire[fluid];
        w.push_back({index, static_cast<uint32_t>(tr::CorrectionKind::emit), {d.position[0], d.position[1], d.position[2]}});
        w.push_back({index, static_cast<uint32_t>(tr::CorrectionKind::velocity), {d.velocity[0], d.velocity[1], d.velocity[2]}});
        w.push_back({index, static_cast<uint32_t>(tr::CorrectionKind::mass), {d.mass, 0, 0}});
        after += d.mass;
        ++drips_;
      }
    }
    after += c.model.total_absorbed();
    for (size_t i = 0; i < c.sent.size(); ++i) {
      const double m = c.model.node_mass(i);
      if (m == c.sent[i]) continue;
      c.sent[i] = m;
      wire[c.body].push_back({static_cast<uint32_t>(i), static_cast<uint32_t>(tr::CorrectionKind::mass), {m, 0, 0}});
    }
  }
  for (size_t b = 0; b < bodies.size(); ++b) {
    if (roles_[b] != tr::Role::fluid) continue;
    const auto w = bodies[b].inv_mass;
    for (size_t i = 0; i < w.size(); ++i) {
      const double m = mass_[b][i];
      after += m;
      if (!(w[i] > 0) || m == 1.0 / w[i]) continue;
      if (m == 0) ++particles_removed_;
      wire[b].push_back({static_cast<uint32_t>(i), static_cast<uint32_t>(tr::CorrectionKind::mass), {m, 0, 0}});
    }
  }
  if (before > 0) transfer_error_ = std::max(transfer_error_, std::abs(after - before) / before);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  seconds_ += s;
  ms_.push_back(1e3 * s);
}

nlohmann::json WettingStage::summary() const {
  double absorbed = 0, saturation_max = 0;
  for (const Cloth& c : cloths_) {
    absorbed += c.model.total_absorbed();
    for (size_t i = 0; i < c.model.size(); ++i) saturation_max = std::max(saturation_max, c.model.saturation(i));
  }
  std::vector<double> ms = ms_;
  std::sort(ms.begin(), ms.end());
  return {{"absorbed_mass", absorbed},
          {"saturation_max", saturation_max},
          {"particles_absorbed", particles_removed_},
          {"drips", drips_},
          {"transfer_error", transfer_error_},
          {"cloth_mass_mismatch", mismatch_},
          {"diffusion_substeps_max", substeps_max_},
          {"seconds_total", seconds_},
          {"ms_per_window_median", ms.empty() ? 0.0 : ms[ms.size() / 2]}};
}

}  // namespace drench::daemon
