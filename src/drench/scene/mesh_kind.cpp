// The `mesh` key (a grid or an obj file) of cloth and mesh participants, and the "mesh" solver kind: a
// kinematic mesh that moves with `motion`.
#include <cmath>

#include "drench/scene/solver_kind.hpp"

namespace drench::scene {
namespace {

using nlohmann::json;

GridSpec read_grid(Reader& g) {
  GridSpec s;
  s.center = g.vec3("center", Vec3::Zero());
  if (g.has("size")) {
    const json& v = g.at("size");
    if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number() ||
        !(v[0].get<double>() > 0) || !(v[1].get<double>() > 0) || !std::isfinite(v[0].get<double>()) ||
        !std::isfinite(v[1].get<double>()))
      g.fail(g.key("size"), "must be 2 positive numbers, not " + v.dump());
    s.size[0] = v[0].get<double>();
    s.size[1] = v[1].get<double>();
  }
  if (g.has("cells")) {
    const json& v = g.at("cells");
    if (!v.is_array() || v.size() != 2)
      g.fail(g.key("cells"), "must be 2 integers in [1, 4096], not " + v.dump());
    for (int a = 0; a < 2; ++a) s.cells[a] = static_cast<int>(g.integer_value(v[a], g.key("cells"), 1, 4096));
  }
  const std::string n = g.string("normal", "y", {"x", "y", "z"});
  s.normal = n[0] - 'x';
  return s;
}

void read(Reader& p, ParticipantSpec& spec) {
  KinematicSpec s;
  s.mesh = read_mesh_key(p, "mesh");
  if (p.has("motion")) {
    Reader m(p.at("motion"), p.key("motion"), p.file());
    s.motion_velocity = m.vec3("velocity", Vec3::Zero());
  }
  spec.settings = std::move(s);
}

ParticipantEstimate estimate(const Scene& s, size_t i, Geometry& g) {
  const KinematicSpec& k = *s.participants[i].kinematic();
  ParticipantEstimate e = mesh_estimate(k.mesh, i, g);
  e.start_speed = k.motion_velocity.norm();
  return e;
}

}  // namespace

MeshSpec read_mesh_key(Reader& p, const std::string& solver) {
  MeshSpec m;
  if (!p.has("mesh")) p.fail(p.key("mesh"), "is required for a " + solver + " participant");
  Reader r(p.at("mesh"), p.key("mesh"), p.file());
  const bool grid = r.has("grid"), obj = r.has("obj");
  if (grid == obj) r.fail(p.key("mesh"), "needs exactly one of 'grid' or 'obj'");
  if (grid) {
    Reader g(r.at("grid"), r.key("grid"), p.file());
    m.grid = read_grid(g);
  } else {
    const std::string f = r.string("obj", "");
    std::filesystem::path path = f;
    if (path.is_relative()) path = p.file().parent_path() / path;
    std::error_code ec;
    if (f.empty() || !std::filesystem::is_regular_file(path, ec))
      r.fail(r.key("obj"), "names a file that does not exist: " + path.string());
    m.obj = std::filesystem::absolute(path);
  }
  return m;
}

ParticipantEstimate mesh_estimate(const MeshSpec& m, size_t i, Geometry& g) {
  const std::string k = participant_key(i);
  ParticipantEstimate e;
  if (m.grid) {
    GridSpec corners = *m.grid;  // a grid's box is its one-cell version's
    corners.cells[0] = corners.cells[1] = 1;
    for (const Vec3& v : make_grid(corners).vertices) g.add(v, k + ".mesh.grid");
    e.mesh_vertices =
        Demand{double(m.grid->cells[0] + 1) * double(m.grid->cells[1] + 1), k + ".mesh.grid.cells", ""};
  } else {
    g.obj[i] = read_obj(m.obj);
    for (const Vec3& v : g.obj[i]->vertices) g.add(v, k + ".mesh.obj");
    e.mesh_vertices = Demand{double(g.obj[i]->vertices.size()), k + ".mesh.obj", ""};
  }
  return e;
}

SolverKind mesh_kind() {
  return {"mesh", "mesh", read, estimate, nullptr};
}

}  // namespace drench::scene
