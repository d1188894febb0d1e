// The "sph" solver kind: a fluid of the reference SPH solver, its blocks, jets and container.
#include <algorithm>
#include <cmath>

#include "drench/scene/solver_kind.hpp"

namespace drench::scene {
namespace {

using nlohmann::json;

// A block's or the container's `max` must lie beyond its `min` on every axis.
void require_extent(Reader& r, const Vec3& min, const Vec3& max) {
  if (!((max - min).array() > 0).all()) r.fail(r.key("max"), "must exceed 'min' on every axis");
}

JetSpec read_jet(Reader& r) {
  r.string("type", "jet", {"jet"});
  JetSpec k;
  k.center = r.vec3("center", Vec3::Zero(), true);
  k.direction = r.vec3("direction", Vec3::Zero(), true);
  // stableNorm: [1e-200, 0, 0] is a direction, [1e308, 1e308, 0] one whose length overflows.
  const double length = k.direction.stableNorm();
  if (!(length > 0)) r.fail(r.key("direction"), "must not be zero");
  if (!std::isfinite(length))
    r.fail(r.key("direction"), "must have a finite length, not " + r.at("direction").dump());
  k.direction /= length;
  k.radius = r.number("radius", k.radius, true);
  k.speed = r.number("speed", k.speed, true);
  k.start = r.number("start", k.start, false, true);
  k.end = r.number("end", k.end);
  if (!(k.end > k.start)) r.fail(r.key("end"), "must be after 'start'");
  return k;
}

// Each element of the array `k` (when present) read by `one` from its own Reader.
template <class One>
void read_each(Reader& p, const std::string& k, One one) {
  if (!p.has(k)) return;
  const json& a = p.at(k);
  if (!a.is_array()) p.fail(p.key(k), "must be an array");
  for (size_t i = 0; i < a.size(); ++i) {
    Reader r(a[i], p.key(k) + "[" + std::to_string(i) + "]", p.file());
    one(r);
  }
}

void read(Reader& p, ParticipantSpec& spec) {
  SphSpec s;
  s.spacing = p.number("spacing", s.spacing, true);
  s.density = p.number("density", s.density, true);
  s.viscosity = p.number("viscosity", s.viscosity, false, true);
  s.kill_below = p.number("kill_below", s.kill_below);
  s.pressure_solver = p.string("pressure_solver", s.pressure_solver, {"dfsph", "pcisph"});
  read_each(p, "blocks", [&](Reader& r) {
    BlockSpec k;
    k.min = r.vec3("min", Vec3::Zero(), true);
    k.max = r.vec3("max", Vec3::Zero(), true);
    k.velocity = r.vec3("velocity", Vec3::Zero());
    require_extent(r, k.min, k.max);
    s.blocks.push_back(k);
  });
  read_each(p, "emitters", [&](Reader& r) { s.emitters.push_back(read_jet(r)); });
  if (p.has("container")) {
    Reader r(p.at("container"), p.key("container"), p.file());
    Aabb box;
    box.lo = r.vec3("min", Vec3::Zero(), true);
    box.hi = r.vec3("max", Vec3::Zero(), true);
    require_extent(r, box.lo, box.hi);
    s.container = box;
  }
  if (s.blocks.empty() && s.emitters.empty())
    p.fail(p.key("blocks"), "an sph participant needs 'blocks' or 'emitters'");
  spec.settings = std::move(s);
}

// Lattice points of a jet's disc (the SPH solver's square lattice of `spacing` inside `radius`).
double disc_points(double radius, double spacing) {
  const double r = radius / spacing;
  if (!(r <= 1e6)) return M_PI * r * r;
  const double r2 = r * r * (1 + 1e-9);
  const long m = static_cast<long>(std::floor(r + 1e-9));
  double n = 0;
  for (long a = -m; a <= m; ++a) n += 2 * std::floor(std::sqrt(std::max(0.0, r2 - double(a * a)))) + 1;
  return n;
}

// The particles the fluid has at its most: every block, every jet's layers until time.end, the container's
// walls. `key` is its largest part.
Demand particles(const Scene& s, size_t i) {
  const SphSpec& p = *s.participants[i].sph();
  const std::string at = participant_key(i);
  const double sp = p.spacing;
  Demand d{0, at + ".spacing",
           "blocks / spacing^3, emitters' rate x duration, container walls, at spacing " + approx(sp) + " m"};
  double most = -1;
  auto part = [&](double n, const std::string& key) {
    d.amount += n;
    if (!(n <= most)) most = n, d.key = key;
  };
  for (size_t b = 0; b < p.blocks.size(); ++b) {
    const Vec3 ext = p.blocks[b].max - p.blocks[b].min;
    double n = 1;
    for (int a = 0; a < 3; ++a) n *= std::floor(ext[a] / sp + 1e-6);
    part(n, at + ".blocks[" + std::to_string(b) + "]");
  }
  for (size_t e = 0; e < p.emitters.size(); ++e) {
    const JetSpec& j = p.emitters[e];
    const double duration = std::min(j.end, s.time.end) - j.start;
    const double layers = duration > 0 ? std::ceil(duration * j.speed / sp - 1e-9) : 0;
    part(layers * disc_points(j.radius, sp), at + ".emitters[" + std::to_string(e) + "]");
  }
  if (p.container) {  // one layer of walls around the box (more where the kernel needs them; an estimate)
    const Vec3 ext = p.container->hi - p.container->lo;
    double inner = 1, outer = 1;
    for (int a = 0; a < 3; ++a) {
      const double n = std::max(1.0, std::round(ext[a] / sp));
      inner *= n;
      outer *= n + 2;
    }
    part(outer - inner, at + ".container");
  }
  return d;
}

ParticipantEstimate estimate(const Scene& s, size_t i, Geometry& g) {
  const SphSpec& p = *s.participants[i].sph();
  const std::string k = participant_key(i);
  ParticipantEstimate e;
  for (size_t b = 0; b < p.blocks.size(); ++b) {
    for (const Vec3& v : {p.blocks[b].min, p.blocks[b].max})
      g.add(v, k + ".blocks[" + std::to_string(b) + "]");
    e.start_speed = std::max(e.start_speed, p.blocks[b].velocity.norm());
  }
  for (size_t j = 0; j < p.emitters.size(); ++j) {
    for (double side : {-1.0, 1.0})
      g.add(p.emitters[j].center + Vec3::Constant(side * p.emitters[j].radius),
            k + ".emitters[" + std::to_string(j) + "]");
    e.start_speed = std::max(e.start_speed, p.emitters[j].speed);
  }
  if (p.container)
    for (const Vec3& v : {p.container->lo, p.container->hi}) g.add(v, k + ".container");
  e.particles = particles(s, i);
  return e;
}

// A fluid without a particle, or a block that holds none, is a spacing larger than the scene meant; a
// particle's mass must stay in range.
void check(const Scene& s, size_t i, const Geometry&) {
  const SphSpec& p = *s.participants[i].sph();
  const std::string k = participant_key(i);
  for (size_t b = 0; b < p.blocks.size(); ++b)
    if (((p.blocks[b].max - p.blocks[b].min).array() < p.spacing * (1 - 1e-6)).any())
      refuse(s.file, k + ".blocks[" + std::to_string(b) + "]",
             "holds no particle: it is thinner than the spacing " + approx(p.spacing) + " m on some axis");
  if (!(particles(s, i).amount >= 1))
    refuse(s.file, k + ".spacing", "leaves the fluid without particles (no emitter runs before time.end)");
  const double mass = p.density * std::pow(p.spacing, 3);
  if (!in_range(mass))
    refuse(s.file, k + ".density",
           "gives particles of " + approx(mass) + " kg (density x spacing^3), outside [" +
               approx(1 / kMaxMagnitude) + ", " + approx(kMaxMagnitude) +
               "] kg: the state would not stay finite");
}

}  // namespace

SolverKind sph_kind() {
  return {"sph", "fluid", read, estimate, check};
}

}  // namespace drench::scene
