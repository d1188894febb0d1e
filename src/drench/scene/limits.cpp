#include "drench/scene/limits.hpp"

#include <cmath>
#include <cstdio>
#include <optional>

#include "drench/scene/mesh_source.hpp"

namespace drench::scene {
namespace {

std::string approx(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

std::string where(size_t participant) {
  return "participants[" + std::to_string(participant) + "]";
}

// What the scene occupies at the start, and its obj meshes read once (grids are built only after the
// vertex count passed).
struct Geometry {
  Aabb box;
  double reach = 0;                              // the largest |coordinate| in the box
  std::string reach_key;                         // the key that put it there
  std::vector<std::optional<TriangleMesh>> obj;  // per participant

  void add(const Vec3& p, const std::string& key) {
    box.add(p);
    if (!(p.cwiseAbs().maxCoeff() <= reach)) {
      reach = p.cwiseAbs().maxCoeff();
      reach_key = key;
    }
  }
};

Geometry read_geometry(const Scene& s) {
  Geometry g;
  g.obj.resize(s.participants.size());
  for (size_t i = 0; i < s.participants.size(); ++i) {
    const ParticipantSpec& p = s.participants[i];
    const std::string k = where(i);
    for (size_t b = 0; b < p.blocks.size(); ++b)
      for (const Vec3& v : {p.blocks[b].min, p.blocks[b].max})
        g.add(v, k + ".blocks[" + std::to_string(b) + "]");
    for (size_t e = 0; e < p.emitters.size(); ++e)
      for (double side : {-1.0, 1.0})
        g.add(p.emitters[e].center + Vec3::Constant(side * p.emitters[e].radius),
              k + ".emitters[" + std::to_string(e) + "]");
    if (p.container)
      for (const Vec3& v : {p.container->lo, p.container->hi}) g.add(v, k + ".container");
    if (p.mesh.grid) {
      GridSpec corners = *p.mesh.grid;  // a grid's box is its one-cell version's
      corners.cells[0] = corners.cells[1] = 1;
      for (const Vec3& v : make_grid(corners).vertices) g.add(v, k + ".mesh.grid");
    } else if (!p.mesh.obj.empty()) {
      g.obj[i] = read_obj(p.mesh.obj);
      for (const Vec3& v : g.obj[i]->vertices) g.add(v, k + ".mesh.obj");
    }
  }
  return g;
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

// The particles one sph participant has at its most: every block, every jet's layers until time.end,
// the container's walls. `key` is its largest part.
Demand fluid_particles(const Scene& s, size_t i) {
  const ParticipantSpec& p = s.participants[i];
  const double sp = p.spacing;
  Demand d{0, where(i) + ".spacing",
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
    part(n, where(i) + ".blocks[" + std::to_string(b) + "]");
  }
  for (size_t e = 0; e < p.emitters.size(); ++e) {
    const JetSpec& j = p.emitters[e];
    const double duration = std::min(j.end, s.time.end) - j.start;
    const double layers = duration > 0 ? std::ceil(duration * j.speed / sp - 1e-9) : 0;
    part(layers * disc_points(j.radius, sp), where(i) + ".emitters[" + std::to_string(e) + "]");
  }
  if (p.container) {  // one layer of walls around the box (more where the kernel needs them; an estimate)
    const Vec3 ext = p.container->hi - p.container->lo;
    double inner = 1, outer = 1;
    for (int a = 0; a < 3; ++a) {
      const double n = std::max(1.0, std::round(ext[a] / sp));
      inner *= n;
      outer *= n + 2;
    }
    part(outer - inner, where(i) + ".container");
  }
  return d;
}

Demand mesh_vertices(const Scene& s, const Geometry& g) {
  Demand d{0, "", "grid (cells + 1)^2 or the obj's vertices, of cloth and mesh participants"};
  double most = -1;
  for (size_t i = 0; i < s.participants.size(); ++i) {
    const ParticipantSpec& p = s.participants[i];
    double n = 0;
    if (p.mesh.grid)
      n = double(p.mesh.grid->cells[0] + 1) * double(p.mesh.grid->cells[1] + 1);
    else if (g.obj[i])
      n = double(g.obj[i]->vertices.size());
    else
      continue;
    d.amount += n;
    if (n > most) most = n, d.key = where(i) + (p.mesh.grid ? ".mesh.grid.cells" : ".mesh.obj");
  }
  return d;
}

Demand steps(const Scene& s) {
  const double windows = s.time.end / s.time.dt;
  double substeps = 1;
  std::string key = "time.dt";
  for (size_t i = 0; i < s.participants.size(); ++i)
    if (s.participants[i].solver == "cloth" && s.participants[i].substeps > substeps)
      substeps = s.participants[i].substeps, key = where(i) + ".substeps";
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

ResourceEstimate estimate(const Scene& s, const Geometry& g) {
  ResourceEstimate e;
  e.particles.why = "no fluid";
  double most = -1;
  for (size_t i = 0; i < s.participants.size(); ++i) {
    if (s.participants[i].solver != "sph") continue;
    const Demand d = fluid_particles(s, i);
    e.particles.amount += d.amount;
    if (!(d.amount <= most)) most = d.amount, e.particles.key = d.key, e.particles.why = d.why;
  }
  e.mesh_vertices = mesh_vertices(s, g);
  e.steps = steps(s);
  e.surface_cells = surface_cells(s, g);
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

// A fluid without a particle, or a block that holds none, is a spacing larger than the scene meant.
void check_fluids_hold_particles(const Scene& s) {
  for (size_t i = 0; i < s.participants.size(); ++i) {
    const ParticipantSpec& p = s.participants[i];
    if (p.solver != "sph") continue;
    for (size_t b = 0; b < p.blocks.size(); ++b)
      if (((p.blocks[b].max - p.blocks[b].min).array() < p.spacing * (1 - 1e-6)).any())
        refuse(s.file, where(i) + ".blocks[" + std::to_string(b) + "]",
               "holds no particle: it is thinner than the spacing " + approx(p.spacing) + " m on some axis");
    if (!(fluid_particles(s, i).amount >= 1))
      refuse(s.file, where(i) + ".spacing",
             "leaves the fluid without particles (no emitter runs before time.end)");
  }
}

// How far one window may move the state, in multiples of the scene's extent (a fast jet: 0.05).
constexpr double kMaxWindowMotion = 1000;

bool in_range(double x) {
  return x >= 1 / kMaxMagnitude && x <= kMaxMagnitude;
}

// Speeds a run reaches (the fastest start plus free fall over the run) and coordinates it reaches; particle
// masses; a thickness wider than the scene.
void check_magnitudes(const Scene& s, const Geometry& g) {
  double v0 = 0;
  for (size_t i = 0; i < s.participants.size(); ++i) {
    const ParticipantSpec& p = s.participants[i];
    v0 = std::max(v0, p.motion_velocity.norm());
    for (const BlockSpec& b : p.blocks) v0 = std::max(v0, b.velocity.norm());
    for (const JetSpec& j : p.emitters) v0 = std::max(v0, j.speed);
    const double mass = p.density * std::pow(p.spacing, 3);
    if (p.solver == "sph" && !in_range(mass))
      refuse(s.file, where(i) + ".density",
             "gives particles of " + approx(mass) + " kg (density x spacing^3), outside [" +
                 approx(1 / kMaxMagnitude) + ", " + approx(kMaxMagnitude) +
                 "] kg: the state would not stay finite");
  }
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

// Every cloth triangle has an area (its membrane needs a rest shape) and nodes of a mass in range; pinned
// vertices exist.
void check_cloth_mesh(const Scene& s, size_t i, const TriangleMesh& m) {
  const ParticipantSpec& p = s.participants[i];
  const std::string key = where(i) + (p.mesh.grid ? ".mesh.grid" : ".mesh.obj");
  double smallest = std::numeric_limits<double>::infinity();
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Tri& f = m.triangles[t];
    const Vec3 a = m.vertices[f[1]] - m.vertices[f[0]], b = m.vertices[f[2]] - m.vertices[f[0]];
    const double area = 0.5 * a.cross(b).norm(),
                 edge2 = std::max({a.squaredNorm(), b.squaredNorm(), (b - a).squaredNorm()});
    if (!(area > 1e-12 * edge2))
      refuse(s.file, key,
             "triangle " + std::to_string(t) + " (vertices " + std::to_string(f[0]) + ", " +
                 std::to_string(f[1]) + ", " + std::to_string(f[2]) +
                 ") has zero area: a cloth needs every triangle's rest shape");
    smallest = std::min(smallest, area);
  }
  const double node = p.areal_density * smallest / 3;
  if (!in_range(node))
    refuse(s.file, where(i) + ".areal_density",
           "gives cloth nodes of " + approx(node) + " kg, outside [" + approx(1 / kMaxMagnitude) + ", " +
               approx(kMaxMagnitude) + "] kg");
  pinned_vertices(p, m, s.file);
}

}  // namespace

ResourceEstimate estimate_resources(const Scene& s) {
  return estimate(s, read_geometry(s));
}

void check_scene_limits(const Scene& s) {
  const Geometry g = read_geometry(s);
  const ResourceEstimate e = estimate(s, g);
  const RuntimeSpec& r = s.runtime;
  check_demand(s, e.particles, r.max_particles, "max_particles", "particles");
  check_demand(s, e.mesh_vertices, r.max_cloth_vertices, "max_cloth_vertices", "mesh vertices");
  check_demand(s, e.steps, r.max_steps, "max_steps", "steps");
  check_demand(s, e.surface_cells, r.max_surface_cells, "max_surface_cells", "surface grid cells");
  check_demand(s, e.memory_mb, r.max_memory_mb, "max_memory_mb", "MB of memory");
  check_fluids_hold_particles(s);
  check_magnitudes(s, g);
  for (size_t i = 0; i < s.participants.size(); ++i)
    if (s.participants[i].solver == "cloth")
      check_cloth_mesh(s, i, g.obj[i] ? *g.obj[i] : build_mesh(s.participants[i].mesh));
}

}  // namespace drench::scene
