#pragma once
// The triangle meshes a scene's `mesh` key describes: a `grid` rectangle or an `obj` file.
#include <filesystem>
#include <string>
#include <vector>

#include "drench/geometry/vec.hpp"
#include "drench/scene/scene.hpp"

namespace drench::scene {

struct TriangleMesh {
  std::vector<Vec3> vertices;  // #V positions
  std::vector<Tri> triangles;  // #T vertex indices, counter-clockwise seen from the grid's normal
};

// A rectangle of cells[0] x cells[1] quads (two triangles each) centred at `center`, facing `normal`:
// normal y spans x (size[0]) and z (size[1]); normal x spans y and z; normal z spans x and y.
TriangleMesh make_grid(const GridSpec& g);
// An OBJ file (io/obj.hpp); throws SceneError naming the file and line for anything malformed.
TriangleMesh read_obj(const std::filesystem::path& file);
TriangleMesh build_mesh(const MeshSpec& m);
// The vertices the cloth participant `name` pins: its grid's four corners, none, or its list (checked in
// range).
std::vector<int> pinned_vertices(const ClothSpec& cloth, const std::string& name, const TriangleMesh& mesh,
                                 const std::filesystem::path& scene_file);

}  // namespace drench::scene
