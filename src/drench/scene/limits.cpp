#include "drench/scene/limits.hpp"

#include <cmath>

#include "drench/scene/solver_kind.hpp"

namespace drench::scene {
namespace {

// What the scene occupies at the start and what each participant asks for, by its solver kind.
struct Survey {
  Geometry geometry;
  std::vector<ParticipantEstimate> parts;  // per participant
};

Survey survey(const Scene& s) {
  Survey v;
  v.geometry.obj.resize(s.participants.size());
  for (size_t i = 0; i < s.participants.size(); ++i)
    v.parts.push_back(solver_kind(s.participants[i].solver).estimate(s, i, v.geometry));
  return v;
}

// The participants' parts of one resource added up; `total` names the key of the largest part (and, when
// `why` is empty, takes its reason).
void add_up(Demand& total, double& most, const Demand& part) {
  total.amount += part.amount;
  if (!(part.amount <= most)) {
    most = part.amount, total.key = part.key;
    if (!part.why.empty()) total.why = part.why;
  }
}

Demand steps(const Scene& s, const Survey& v) {
  const double windows = s.time.end / s.time.dt;
  double substeps = 1;
  std::string key = "time.dt";
  for (const ParticipantEstimate& p : v.parts)
    if (p.substeps.amount > substeps) substeps = p.substeps.amount, key = p.substeps.key;
  const double passes = s.scheme.implicit ? s.scheme.max_iterations : 1;
  if (!(windows <= double(s.runtime.max_steps)))
    key = "time.dt";
  else if (passes > substeps)
    key = "coupling.max_iterations";
  return {windows * substeps * passes, key, "time.end / time.dt windows x cloth substeps x implicit passes"};
}

Demand surface_cells(const Scene& s, const Geometry& g) {
  if (!s.surface) return {0, "surface.cell_size", ""};
  double n = 1;
  for (int a = 0; a < 3; ++a) n *= std::floor((g.box.hi[a] - g.box.lo[a]) / s.surface->cell_size) + 2;
  return {n, "surface.cell_size", "the scene's extent / cell_size^3"};
}

ResourceEstimate estimate(const Scene& s, const Survey& v) {
  ResourceEstimate e;
  e.particles.why = "no fluid";
  e.mesh_vertices.why = "grid (cells + 1)^2 or the obj's vertices, of cloth and mesh participants";
  double most_particles = -1, most_vertices = -1;
  for (const ParticipantEstimate& p : v.parts) {
    if (p.particles) add_up(e.particles, most_particles, *p.particles);
    if (p.mesh_vertices) add_up(e.mesh_vertices, most_vertices, *p.mesh_vertices);
  }
  e.steps = steps(s, v);
  e.surface_cells = surface_cells(s, v.geometry);
  const double mb[3] = {e.particles.amount * kBytesPerParticle / 1e6,
                        e.mesh_vertices.amount * kBytesPerMeshVertex / 1e6,
                        e.surface_cells.amount * kBytesPerSurfaceCell / 1e6};
  const Demand* by[3] = {&e.particles, &e.mesh_vertices, &e.surface_cells};
  const int top = mb[0] >= mb[1] && mb[0] >= mb[2] ? 0 : mb[1] >= mb[2] ? 1 : 2;
  e.memory_mb = {mb[0] + mb[1] + mb[2], by[top]->key,
                 std::to_string(long(kBytesPerParticle)) + " B per particle, " +
                     std::to_string(long(kBytesPerMeshVertex)) + " B per mesh vertex, " +
                     std::to_string(long(kBytesPerSurfaceCell)) + " B per surface cell"};
  return e;
}

void check_demand(const Scene& s, const Demand& d, long limit, const std::string& limit_key,
                  const std::string& what) {
  if (d.amount <= double(limit)) return;
  refuse(s.file, d.key,
         "asks for about " + approx(d.amount) + " " + what + " (" + d.why + "), more than runtime." +
             limit_key + " = " + std::to_string(limit) + "; raise 'runtime." + limit_key + "' to run it");
}

// How far one window may move the state, in multiples of the scene's extent (a fast jet: 0.05).
constexpr double kMaxWindowMotion = 1000;

// Speeds a run reaches (the fastest start plus free fall over the run) and coordinates it reaches; a
// thickness wider than the scene.
void check_magnitudes(const Scene& s, const Survey& v) {
  const Geometry& g = v.geometry;
  double v0 = 0;
  for (const ParticipantEstimate& p : v.parts) v0 = std::max(v0, p.start_speed);
  const std::string bound = ", more than " + approx(kMaxMagnitude) + " (the state would not stay finite)";
  if (!(g.reach <= kMaxMagnitude))
    refuse(s.file, g.reach_key, "reaches coordinates of " + approx(g.reach) + " m" + bound);
  const double g_abs = s.gravity.norm(), speed = v0 + g_abs * s.time.end;
  if (!((v0 + g_abs * s.time.dt) * s.time.dt + g.reach <= kMaxMagnitude))
    refuse(s.file, "time.dt",
           "moves the state by " + approx((v0 + g_abs * s.time.dt) * s.time.dt) + " m in one window" + bound);
  if (!(speed <= kMaxMagnitude && g.reach + speed * s.time.end <= kMaxMagnitude))
    refuse(s.file, "time.end",
           "lets speeds reach " + approx(speed) + " m/s and coordinates " +
               approx(g.reach + speed * s.time.end) + " m" + bound);
  const double extent = (g.box.hi - g.box.lo).norm();
  // A window's motion far beyond the scene sweeps boxes over that many hash cells: the coupler's broad
  // phase would not end (gravity -9e18 hung window 0 until the participants' window timeout).
  const double step = (v0 + g_abs * s.time.dt) * s.time.dt;
  if (!(step <= kMaxWindowMotion * std::max(extent, s.coupling.thickness)))
    refuse(s.file, g_abs * s.time.dt > v0 ? "gravity" : "time.dt",
           "moves the state by " + approx(step) + " m in one window (time.dt), more than " +
               approx(kMaxWindowMotion) + " times the scene's extent of " + approx(extent) + " m");
  if (!(s.coupling.thickness <= extent))
    refuse(s.file, "coupling.thickness",
           "is " + approx(s.coupling.thickness) + " m, wider than the whole scene (" + approx(extent) +
               " m across its blocks, emitters and meshes)");
}

}  // namespace

ResourceEstimate estimate_resources(const Scene& s) {
  return estimate(s, survey(s));
}

void check_scene_limits(const Scene& s) {
  const Survey v = survey(s);
  const ResourceEstimate e = estimate(s, v);
  const RuntimeSpec& r = s.runtime;
  check_demand(s, e.particles, r.max_particles, "max_particles", "particles");
  check_demand(s, e.mesh_vertices, r.max_cloth_vertices, "max_cloth_vertices", "mesh vertices");
  check_demand(s, e.steps, r.max_steps, "max_steps", "steps");
  check_demand(s, e.surface_cells, r.max_surface_cells, "max_surface_cells", "surface grid cells");
  check_demand(s, e.memory_mb, r.max_memory_mb, "max_memory_mb", "MB of memory");
  check_magnitudes(s, v);
  for (size_t i = 0; i < s.participants.size(); ++i)
    if (const SolverKind& k = solver_kind(s.participants[i].solver); k.check) k.check(s, i, v.geometry);
}

}  // namespace drench::scene
