#pragma once
// The solver kinds a participant's "solver" names, each the owner of its keys: how it reads and checks
// them (into its spec of ParticipantSpec::settings) and what it asks of the machine (limits.hpp). A new
// kind is one more file like sph_kind.cpp and one more entry in solver_kinds().
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "drench/scene/limits.hpp"
#include "drench/scene/mesh_source.hpp"
#include "drench/scene/reader.hpp"
#include "drench/scene/scene.hpp"

namespace drench::scene {

// What the scene occupies at the start, and its obj meshes read once (grids are built only after the
// vertex count passed).
struct Geometry {
  Aabb box;
  double reach = 0;                              // the largest |coordinate| in the box
  std::string reach_key;                         // the key that put it there
  std::vector<std::optional<TriangleMesh>> obj;  // per participant
  void add(const Vec3& p, const std::string& key);
};

// What one participant asks for, at its largest.
struct ParticipantEstimate {
  std::optional<Demand> particles;      // fluid and boundary particles, when it has any
  std::optional<Demand> mesh_vertices;  // when it is a mesh
  Demand substeps{1, "", ""};           // steps of one window (1: one per window)
  double start_speed = 0;               // the fastest speed it starts with or moves at (m/s)
};

struct SolverKind {
  const char* solver;  // the participant's "solver"
  const char* role;    // the coupler's role ("fluid" | "cloth" | "mesh"); nullptr: `read` sets it
  // Reads and checks the participant's own keys (name and solver are read) into s.settings; `p` refuses the
  // keys it did not ask for.
  void (*read)(Reader& p, ParticipantSpec& s);
  // Adds what participant i occupies at the start to `g` and says what it asks for.
  ParticipantEstimate (*estimate)(const Scene& s, size_t i, Geometry& g);
  // Refuses a start its solver cannot use (a fluid without particles, a cloth triangle without area);
  // called once the scene's limits and magnitudes passed. nullptr: nothing to check.
  void (*check)(const Scene& s, size_t i, const Geometry& g);
};

// sph, cloth, mesh, external, in the order a refused "solver" lists them.
std::span<const SolverKind> solver_kinds();
// The kind of a solver name that solver_kinds() lists.
const SolverKind& solver_kind(const std::string& solver);

// The entries of solver_kinds(), one per *_kind.cpp.
SolverKind sph_kind();
SolverKind cloth_kind();
SolverKind mesh_kind();
SolverKind external_kind();

// What the kinds share.
std::string participant_key(size_t i);  // "participants[i]"
std::string approx(double x);           // "%.3g"
// Within [1 / kMaxMagnitude, kMaxMagnitude] (limits.hpp).
bool in_range(double x);
// The `mesh` key of a participant of `solver` "cloth" or "mesh" (required there).
MeshSpec read_mesh_key(Reader& p, const std::string& solver);
// A mesh participant's start geometry (its obj read into g.obj[i]) and its vertex count.
ParticipantEstimate mesh_estimate(const MeshSpec& m, size_t i, Geometry& g);

}  // namespace drench::scene
