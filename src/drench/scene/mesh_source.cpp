#include "drench/scene/mesh_source.hpp"

#include "drench/io/obj.hpp"

namespace drench::scene {

TriangleMesh make_grid(const GridSpec& g) {
  const int a = g.normal == 0 ? 1 : 0;  // the in-plane axes: x -> (y, z), y -> (x, z), z -> (x, y)
  const int b = g.normal == 2 ? 1 : 2;
  const int nx = g.cells[0], ny = g.cells[1];
  TriangleMesh m;
  m.vertices.reserve(size_t(nx + 1) * (ny + 1));
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      Vec3 p = g.center;
      p[a] += g.size[0] * (double(i) / nx - 0.5);
      p[b] += g.size[1] * (double(j) / ny - 0.5);
      m.vertices.push_back(p);
    }
  // (a, b, normal) is right-handed for normal x (y, z) and z (x, y); for y, (x, z) gives -y: flip then.
  const bool flip = g.normal == 1;
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int v00 = id(i, j), v10 = id(i + 1, j), v01 = id(i, j + 1), v11 = id(i + 1, j + 1);
      if (flip) {
        m.triangles.push_back({v00, v11, v10});
        m.triangles.push_back({v00, v01, v11});
      } else {
        m.triangles.push_back({v00, v10, v11});
        m.triangles.push_back({v00, v11, v01});
      }
    }
  return m;
}

TriangleMesh read_obj(const std::filesystem::path& file) {
  try {
    ObjMesh m = read_mesh_obj(file);
    if (m.triangles.empty()) throw SceneError(file.string() + ": the mesh has no faces");
    return TriangleMesh{std::move(m.vertices), std::move(m.triangles)};
  } catch (const SceneError&) {
    throw;
  } catch (const std::exception& e) {
    throw SceneError(e.what());
  }
}

TriangleMesh build_mesh(const MeshSpec& m) { return m.grid ? make_grid(*m.grid) : read_obj(m.obj); }

std::vector<int> pinned_vertices(const ClothSpec& p, const std::string& name, const TriangleMesh& mesh,
                                 const std::filesystem::path& scene_file) {
  if (p.pinned == "none") return {};
  if (p.pinned == "corners") {
    if (!p.mesh.grid)
      throw SceneError(scene_file.string() + ": '" + name + ".pinned' \"corners\" needs a grid mesh; list the vertices instead");
    const int nx = p.mesh.grid->cells[0], ny = p.mesh.grid->cells[1];
    return {0, nx, ny * (nx + 1), (ny + 1) * (nx + 1) - 1};
  }
  for (int v : p.pinned_vertices)
    if (v < 0 || size_t(v) >= mesh.vertices.size())
      throw SceneError(scene_file.string() + ": '" + name + ".pinned' lists vertex " + std::to_string(v) +
                       " of a mesh with " + std::to_string(mesh.vertices.size()));
  return p.pinned_vertices;
}

}  // namespace drench::scene
