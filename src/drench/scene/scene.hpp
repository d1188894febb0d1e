#pragma once
// The scene file (DESIGN §5): what `drench run`, drench-coupler and the reference adapters read.
// load_scene validates the whole file before anything starts: unknown keys, wrong types, missing files,
// NaN, zero or negative sizes all throw SceneError naming the key and the file.
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "drench/coupling/coupler.hpp"
#include "drench/geometry/vec.hpp"
#include "drench/scene/cloth_kind.hpp"
#include "drench/scene/mesh_kind.hpp"
#include "drench/scene/sph_kind.hpp"

namespace drench::scene {

struct SceneError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct TimeSpec {
  double dt = 0;          // window length (s)
  double end = 0;         // simulated time (s)
  int frame_every = 10;   // windows between frames
  long windows() const;   // round(end / dt)
};

struct ParticipantSpec {
  std::string name;
  std::string solver;  // its kind (solver_kind.hpp): "sph" | "cloth" | "mesh" | "external" (the user's own)
  std::string role;    // "fluid" | "cloth" | "mesh": the solver's (sph: fluid), or an external's `role`
  // external: the program drench run starts (argv; {uri}, {name} and {scene_dir} replaced), or empty
  // when the user starts it
  std::vector<std::string> command;
  // The solver's own keys, read by its kind: SphSpec (sph), ClothSpec (cloth), KinematicSpec (mesh), none
  // (external: its solver reads its own settings).
  std::variant<std::monostate, SphSpec, ClothSpec, KinematicSpec> settings;
  nlohmann::json raw;  // the participant's object as written (after --set)

  // The settings of the participant's kind, or nullptr for another kind.
  const SphSpec* sph() const { return std::get_if<SphSpec>(&settings); }
  const ClothSpec* cloth() const { return std::get_if<ClothSpec>(&settings); }
  const KinematicSpec* kinematic() const { return std::get_if<KinematicSpec>(&settings); }
};

struct SurfaceSpec {
  double cell_size = 0.004;
  bool contact_aware = true;
  double delta = 0.002;
};

struct WettingSpec {
  double absorption = 1.0, diffusion = 0.01, capacity = 1.0;
  bool drip = false;
};

struct RuntimeSpec {
  int join_timeout_ms = 20'000;   // how long drench-coupler waits for every participant
  int window_timeout_ms = 30'000; // a peer that takes longer for one window is declared unresponsive
  int heartbeat_ms = 1'000;       // a peer whose heartbeat is older than this is dead
  // What a scene may ask for (limits.hpp); one that needs more is refused naming the key to raise.
  long max_particles = 10'000'000;       // fluid and boundary particles, every sph participant together
  long max_cloth_vertices = 1'000'000;   // vertices of every cloth and mesh participant together
  long max_steps = 10'000'000;           // windows x the sub-steps and implicit passes of one window
  long max_surface_cells = 100'000'000;  // the surface grid over the scene's extent
  long max_memory_mb = 16'384;           // the estimate over every process
};

// How the daemon runs a window (coupling.scheme): one pass ("explicit"), or repeated ("implicit") for the
// participants that can repeat one (a cloth): the coupler treats them as kinematic, each repeat gives them
// the impulses it found (Aitken-relaxed) until those change by at most `tolerance` of their size.
struct SchemeSpec {
  enum class Acceleration { iqn_ils, aitken };
  bool implicit = false;
  Acceleration acceleration = Acceleration::iqn_ils;  // coupling.acceleration: "iqn-ils" | "aitken"
  int max_iterations = 20;  // passes per window, the first included
  double tolerance = 1e-3;  // |J_out - J_in| <= tolerance |J_out| over the repeating participants
  double relaxation = 0.05; // the factor of a repeat without enough history (Aitken's first)
};

// coupling.method: the impulse method of Huber et al. 2015 ("impulse", the default) or the boundary-particle
// baseline ("boundary_particles", src/drench/coupling/boundary_particles.hpp): the meshes sampled with
// boundary particles that the fluids count in their density and pressure (Akinci et al. 2012).
enum class CouplingMethod { impulse, boundary_particles };
struct BoundarySpec {
  double spacing = 0;     // coupling.boundary_spacing (m): sample spacing; default the smallest sph spacing
  bool sampling = true;   // coupling.boundary_sampling "surface" | "off" (off: no samples, a positive control)
};

struct Scene {
  std::filesystem::path file;  // where it was read from
  std::string name;
  Vec3 gravity{0, -9.81, 0};
  TimeSpec time;
  CouplingParams coupling;
  SchemeSpec scheme;
  CouplingMethod method = CouplingMethod::impulse;
  BoundarySpec boundary;
  std::vector<ParticipantSpec> participants;
  std::optional<SurfaceSpec> surface;
  std::optional<WettingSpec> wetting;
  RuntimeSpec runtime;
  std::filesystem::path output_dir;  // absolute
  std::string output_particles = "vtk";  // output.particles: particle frames as "vtk" | "ply" | "both"
  nlohmann::json raw;                // the whole file after --set
  const ParticipantSpec* find(const std::string& participant) const;
};

// Throws SceneError "FILE: 'key' why": how every refused scene is reported.
[[noreturn]] void refuse(const std::filesystem::path& file, const std::string& key, const std::string& why);

// Reads and validates a scene (and checks what it asks for, limits.hpp). `overrides` are "key.path=value"
// strings (--set): the value is parsed as JSON when it is valid JSON, else taken as a string; a path step
// into `participants` is a participant's name or index (participants.water.spacing=0.004).
Scene load_scene(const std::filesystem::path& file, const std::vector<std::string>& overrides = {});
// The same from JSON already in memory (file names errors and resolves relative paths).
Scene parse_scene(nlohmann::json j, const std::filesystem::path& file, const std::vector<std::string>& overrides = {});

}  // namespace drench::scene
