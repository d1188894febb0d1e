#include "drench/coupling/boundary_particles.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>
#include <utility>

namespace drench {
namespace {

// Segments an edge of length `len` is cut into so that no two samples along it are more than `spacing`
// apart (Akinci et al. 2012 sample boundaries no coarser than the fluid).
int segments(double len, double spacing) {
  return std::max(1, static_cast<int>(std::ceil(len / spacing - 1e-9)));
}

Vec3 row(std::span<const double> a, size_t k) {
  return {a[3 * k], a[3 * k + 1], a[3 * k + 2]};
}

}  // namespace

MeshSamples::MeshSamples(std::span<const Vec3> x, std::span<const Tri> triangles, double spacing) {
  assert(spacing > 0);
  std::vector<char> used(x.size(), 0);
  for (const Tri& t : triangles)
    for (int v : t) used[v] = 1;
  for (size_t v = 0; v < x.size(); ++v)
    if (used[v]) samples_.push_back({{int(v), int(v), int(v)}, {1, 0, 0}});
  // Each edge once (shared by two triangles), its inner points at equal steps.
  std::map<std::pair<int, int>, int> edge_segments;
  for (const Tri& t : triangles)
    for (int e = 0; e < 3; ++e) {
      const int a = std::min(t[e], t[(e + 1) % 3]), b = std::max(t[e], t[(e + 1) % 3]);
      edge_segments.emplace(std::make_pair(a, b), segments((x[a] - x[b]).norm(), spacing));
    }
  for (const auto& [edge, k] : edge_segments)
    for (int m = 1; m < k; ++m) {
      const double s = double(m) / k;
      samples_.push_back({{edge.first, edge.second, edge.first}, {1 - s, s, 0}});
    }
  // Inside each triangle: the lattice of its longest edge's step, points off the edges only.
  for (const Tri& t : triangles) {
    int k = 1;
    for (int e = 0; e < 3; ++e)
      k = std::max(k, edge_segments.at({std::min(t[e], t[(e + 1) % 3]), std::max(t[e], t[(e + 1) % 3])}));
    for (int i = 1; i < k; ++i)
      for (int j = 1; i + j < k; ++j) {
        const double bi = double(i) / k, bj = double(j) / k;
        samples_.push_back({t, {1 - bi - bj, bi, bj}});
      }
  }
}

void MeshSamples::evaluate(std::span<const Vec3> x, std::span<const Vec3> v, std::vector<double>& out) const {
  for (const Sample& s : samples_) {
    const Vec3 p = s.b[0] * x[s.v[0]] + s.b[1] * x[s.v[1]] + s.b[2] * x[s.v[2]];
    const Vec3 u = s.b[0] * v[s.v[0]] + s.b[1] * v[s.v[1]] + s.b[2] * v[s.v[2]];
    out.insert(out.end(), {p.x(), p.y(), p.z(), u.x(), u.y(), u.z()});
  }
}

void MeshSamples::distribute(std::span<const double> impulses, std::span<Vec3> vertex_impulse) const {
  assert(impulses.size() == 3 * samples_.size());
  for (size_t k = 0; k < samples_.size(); ++k) {
    const Vec3 J = row(impulses, k);
    for (int c = 0; c < 3; ++c)
      if (samples_[k].b[c] != 0) vertex_impulse[samples_[k].v[c]] += samples_[k].b[c] * J;
  }
}

void BoundaryParticleCoupling::sample_meshes(std::span<const BodyView> bodies) {
  if (sampled_) return;
  sampled_ = true;
  meshes_.resize(bodies.size());
  vertex_impulse_.resize(bodies.size());
  total_ = 0;
  for (size_t i = 0; i < bodies.size(); ++i) {
    if (bodies[i].triangles.empty()) continue;
    meshes_[i] = MeshSamples(bodies[i].x0, bodies[i].triangles, spacing_);
    total_ += meshes_[i].size();
  }
}

void BoundaryParticleCoupling::samples_at_end(std::span<const BodyView> bodies, const CouplingResult& result,
                                              double dt, std::vector<double>& out) {
  out.clear();
  out.reserve(6 * total_);
  std::vector<Vec3> x;
  for (size_t i = 0; i < bodies.size(); ++i) {
    if (meshes_[i].size() == 0) continue;
    const BodyView& b = bodies[i];
    scratch_v_.resize(b.x0.size());
    for (size_t p = 0; p < b.x0.size(); ++p) scratch_v_[p] = (b.x1[p] - b.x0[p]) / dt;
    for (const Correction& c : result.corrections[i]) scratch_v_[c.index] = c.velocity;
    x.resize(b.x0.size());
    for (size_t p = 0; p < b.x0.size(); ++p) x[p] = b.x0[p] + dt * scratch_v_[p];
    meshes_[i].evaluate(x, scratch_v_, out);
  }
}

CouplingResult BoundaryParticleCoupling::couple(std::span<const BodyView> bodies,
                                                std::span<const std::span<const double>> reactions,
                                                double dt) {
  sample_meshes(bodies);
  CouplingResult r;
  r.corrections.resize(bodies.size());
  r.stats.min_distance = INFINITY;
  // Every fluid's impulses on the samples, summed per sample, then per vertex.
  std::vector<double> J(3 * total_, 0.0);
  bool any = false;
  for (std::span<const double> f : reactions) {
    if (f.empty()) continue;
    assert(f.size() == J.size());
    for (size_t k = 0; k < J.size(); ++k) {
      J[k] += f[k];
      any = any || f[k] != 0;
    }
  }
  windows_with_reactions_ += any ? 1 : 0;
  Vec3 fluids = Vec3::Zero();  // what the fluids put on the samples in this window
  for (size_t k = 0; k < total_; ++k) fluids += row(J, k);
  fluid_impulse_ += fluids;
  double moved = 0;  // sum of |m dv| over the free vertices
  Vec3 momentum = Vec3::Zero(), external = Vec3::Zero();
  size_t first = 0;
  for (size_t i = 0; i < bodies.size(); ++i) {
    const size_t m = meshes_[i].size();
    if (m == 0) continue;
    const BodyView& b = bodies[i];
    std::vector<Vec3>& I = vertex_impulse_[i];
    I.assign(b.x0.size(), Vec3::Zero());
    meshes_[i].distribute(std::span<const double>(J).subspan(3 * first, 3 * m), I);
    first += m;
    for (size_t p = 0; p < b.x0.size(); ++p) {
      vertex_impulse_total_ += I[p];
      if (I[p].isZero(0.0)) continue;
      ++r.stats.contacts;
      if (b.inv_mass[p] == 0) {  // a kinematic vertex: the impulse goes into the mesh's driver
        external += I[p];
        continue;
      }
      const Vec3 dv = b.inv_mass[p] * I[p];
      r.corrections[i].push_back({static_cast<int>(p), (b.x1[p] - b.x0[p]) / dt + dv});
      momentum += dv / b.inv_mass[p];
      moved += (dv / b.inv_mass[p]).norm();
      free_impulse_ += I[p];
    }
  }
  // What the meshes received, free and kinematic, against what the fluids put on the samples.
  r.stats.momentum_error = moved > 0 ? (momentum + external - fluids).norm() / moved : 0.0;
  return r;
}

nlohmann::json BoundaryParticleCoupling::summary() const {
  auto vec = [](const Vec3& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  return {{"samples", total_},
          {"spacing", spacing_},
          {"windows_with_reactions", windows_with_reactions_},
          {"fluid_impulse", vec(fluid_impulse_)},
          {"vertex_impulse", vec(vertex_impulse_total_)},
          {"free_vertex_impulse", vec(free_impulse_)}};
}

}  // namespace drench
