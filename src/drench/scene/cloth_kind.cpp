// The "cloth" solver kind: a mesh of the reference cloth solver, its pinned vertices and material.
#include <algorithm>
#include <limits>

#include "drench/scene/solver_kind.hpp"

namespace drench::scene {
namespace {

using nlohmann::json;

void read(Reader& p, ParticipantSpec& spec) {
  ClothSpec s;
  s.mesh = read_mesh_key(p, "cloth");
  if (p.has("pinned")) {
    const json& v = p.at("pinned");
    if (v.is_string()) {
      s.pinned = p.string("pinned", "none", {"corners", "none"});
    } else if (v.is_array()) {
      s.pinned = "list";
      for (const json& i : v)  // 4294967296 pinned vertex 0 when it was converted unchecked
        s.pinned_vertices.push_back(static_cast<int>(p.integer_value(i, p.key("pinned"), 0)));
    } else {
      p.fail(p.key("pinned"), "must be \"corners\", \"none\" or a list of vertex indices");
    }
  }
  s.areal_density = p.number("areal_density", s.areal_density, true);
  s.stretch = p.number("stretch", s.stretch, true);
  s.bend = p.number("bend", s.bend, false, true);
  s.damping = p.number("damping", s.damping, false, true);
  s.substeps = static_cast<int>(p.integer("substeps", s.substeps, 1));
  s.cg_tolerance = p.number("cg_tolerance", s.cg_tolerance, true);
  // The masses the cloth gives the coupler for its impulses (read by the cloth adapter from `raw`; see
  // drench::cloth::ContactMass): its stiffness for the window included, one ring of neighbours giving
  // way ("one_ring", the default) or none ("diagonal"); or the node masses alone ("lumped": unstable for
  // a light cloth under heavy water).
  p.string("response", "one_ring", {"one_ring", "diagonal", "lumped"});
  spec.settings = std::move(s);
}

ParticipantEstimate estimate(const Scene& s, size_t i, Geometry& g) {
  const ClothSpec& c = *s.participants[i].cloth();
  ParticipantEstimate e = mesh_estimate(c.mesh, i, g);
  e.substeps = {double(c.substeps), participant_key(i) + ".substeps", ""};
  return e;
}

// Every cloth triangle has an area (its membrane needs a rest shape) and nodes of a mass in range; pinned
// vertices exist.
void check(const Scene& s, size_t i, const Geometry& g) {
  const ParticipantSpec& p = s.participants[i];
  const ClothSpec& c = *p.cloth();
  const TriangleMesh m = g.obj[i] ? *g.obj[i] : build_mesh(c.mesh);
  const std::string key = participant_key(i) + (c.mesh.grid ? ".mesh.grid" : ".mesh.obj");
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
  const double node = c.areal_density * smallest / 3;
  if (!in_range(node))
    refuse(s.file, participant_key(i) + ".areal_density",
           "gives cloth nodes of " + approx(node) + " kg, outside [" + approx(1 / kMaxMagnitude) + ", " +
               approx(kMaxMagnitude) + "] kg");
  pinned_vertices(c, p.name, m, s.file);
}

}  // namespace

SolverKind cloth_kind() {
  return {"cloth", "cloth", read, estimate, check};
}

}  // namespace drench::scene
