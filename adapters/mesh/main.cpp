// drench-mesh: a kinematic mesh participant (inverse mass 0): a `grid` or `obj` mesh that stays put or
// moves with the scene's constant `motion.velocity`. It is never pushed back by the fluid.
#include <drench/participant.hpp>

#include "adapter_support.hpp"
#include "drench/scene/mesh_source.hpp"

int main(int argc, char** argv) {
  return drench::adapter::run_adapter(argc, argv, "mesh", [](drench::adapter::Context& ctx) {
    using drench::Vec3;
    const auto& spec = *ctx.spec->kinematic();
    const auto mesh = drench::scene::build_mesh(spec.mesh);
    const Vec3 velocity = spec.motion_velocity;
    const size_t n = mesh.vertices.size();
    std::vector<std::array<int32_t, 3>> triangles(mesh.triangles.begin(), mesh.triangles.end());
    const std::vector<double> inv_mass(n, 0.0);
    drench::Participant p(ctx.spec->name, ctx.uri);
    p.declare(drench::Role::kinematic, n, inv_mass, triangles);
    std::vector<Vec3> x = mesh.vertices;
    auto at = [&](double t, size_t i) -> Vec3 { return mesh.vertices[i] + t * velocity; };
    if (ctx.frames) ctx.frames->write_mesh(0, 0.0, x, mesh.triangles);
    uint64_t windows = 0;
    while (auto w = p.next_window()) {
      drench::State s = p.state(n);
      for (size_t i = 0; i < n; ++i) {
        const Vec3 a = at(w->t, i), b = at(w->t + w->dt, i);
        for (int k = 0; k < 3; ++k) s.x0[3 * i + k] = a[k], s.x1[3 * i + k] = b[k];
        x[i] = b;
      }
      p.advance();  // a kinematic mesh takes no corrections
      if (ctx.frame_due(w->index)) ctx.frames->write_mesh(ctx.frame_of(w->index), w->t + w->dt, x, mesh.triangles);
      ++windows;
    }
    p.finalize();
    ctx.summary["windows"] = windows;
    ctx.summary["vertices"] = n;
    ctx.summary["triangles"] = mesh.triangles.size();
  });
}
