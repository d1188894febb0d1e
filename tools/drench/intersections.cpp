// drench intersections: the number of intersecting triangle pairs between two OBJ meshes (exact test,
// sort-and-sweep broad phase), the proof that a fluid surface does not cut the cloth.
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "drench/geometry/triangle_triangle.hpp"
#include "drench/io/obj.hpp"

namespace drench::cli {

int intersections(const std::string& a, const std::string& b, bool json) {
  const ObjMesh ma = as_input([&] { return read_mesh_obj(a); }), mb = as_input([&] { return read_mesh_obj(b); });
  const std::size_t n = count_intersecting_pairs(ma.vertices, ma.triangles, mb.vertices, mb.triangles);
  if (json)
    std::cout << nlohmann::json{{"a", a},
                                {"b", b},
                                {"triangles_a", ma.triangles.size()},
                                {"triangles_b", mb.triangles.size()},
                                {"intersecting_pairs", n}}
                     .dump()
              << "\n";
  else
    std::cout << n << "\n";
  return 0;
}

}  // namespace drench::cli
