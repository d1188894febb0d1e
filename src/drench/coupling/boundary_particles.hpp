#pragma once
// The boundary-particle baseline (scene `coupling.method: boundary_particles`): the approach Huber et al.
// 2015 §3.5 argues against, kept so that both methods can be measured in one run. Each mesh is sampled with
// boundary particles (Akinci et al. 2012) that the fluid counts in its own density and pressure; the
// impulses the fluid puts on the samples come back and are distributed to the mesh's vertices. No
// proximity test, no repulsion, no CCD: a particle that the pressure does not stop within a window passes.
#include <nlohmann/json.hpp>
#include <span>
#include <vector>

#include "drench/coupling/coupler.hpp"
#include "drench/geometry/vec.hpp"

namespace drench {

// Fixed points of one triangle mesh: its vertices, points along each edge and inside each triangle, on a
// lattice no coarser than `spacing` in the shape the mesh had when sampled. A sample is a barycentric
// combination of up to three vertices, so it follows the mesh as it deforms.
class MeshSamples {
 public:
  MeshSamples() = default;
  // x: #N vertex positions (the rest shape), triangles: #T. spacing > 0 (m).
  MeshSamples(std::span<const Vec3> x, std::span<const Tri> triangles, double spacing);

  size_t size() const { return samples_.size(); }
  // Appends #size() x 6 doubles (position, velocity) of every sample to `out`, for vertex positions x (#N)
  // and velocities v (#N).
  void evaluate(std::span<const Vec3> x, std::span<const Vec3> v, std::vector<double>& out) const;
  // Adds each sample's impulse (#size() x 3 doubles, N s) to its vertices by the sample's barycentric
  // weights: `vertex_impulse` (#N) gets sum over samples of b_i J (the weights sum to 1: no impulse is lost).
  void distribute(std::span<const double> impulses, std::span<Vec3> vertex_impulse) const;

 private:
  struct Sample {
    Tri v;   // vertex indices (unused entries repeat v[0] with weight 0)
    Vec3 b;  // barycentric weights, sum 1
  };
  std::vector<Sample> samples_;
};

// One window of the baseline, for the bodies of a session (particle bodies and meshes alike): every mesh
// body gets the impulses the fluids put on its samples in this window, v' = (x1 - x0) / dt + w J_vertex
// for vertices with inverse mass w > 0 (kinematic vertices keep their motion: the impulse goes into the
// mesh's driver, as in the impulse method). Fluid bodies get no corrections: their candidate end state
// already holds the boundary's pressure.
class BoundaryParticleCoupling {
 public:
  explicit BoundaryParticleCoupling(double spacing) : spacing_(spacing) {}

  // Samples the mesh bodies (those with triangles) in their start shape of this window (the first call
  // only; later calls keep the samples).
  void sample_meshes(std::span<const BodyView> bodies);
  // Samples over every mesh body, in body order.
  size_t size() const { return total_; }
  // The samples at the window's end, positions x0 + dt v' and velocities v' (#size() x 6 doubles): what the
  // fluids see during the next window. `result` is this window's coupling.
  void samples_at_end(std::span<const BodyView> bodies, const CouplingResult& result, double dt,
                      std::vector<double>& out);
  // The window's coupling from the impulses (N s, #size() x 3 doubles each) that every fluid put on the
  // samples it was sent (an empty span: the fluid had none this window).
  CouplingResult couple(std::span<const BodyView> bodies, std::span<const std::span<const double>> reactions,
                        double dt);
  // summary.json's "boundary_particles": samples, spacing, and the sums over the run of the impulse the
  // fluids put on the samples and of the impulse the mesh vertices received (free and kinematic).
  nlohmann::json summary() const;

 private:
  double spacing_;
  std::vector<MeshSamples> meshes_;  // per body; empty for particle bodies
  std::vector<std::vector<Vec3>> vertex_impulse_;
  std::vector<Vec3> scratch_v_;
  bool sampled_ = false;
  size_t total_ = 0;
  Vec3 fluid_impulse_ = Vec3::Zero(), vertex_impulse_total_ = Vec3::Zero(), free_impulse_ = Vec3::Zero();
  long windows_with_reactions_ = 0;
};

}  // namespace drench
