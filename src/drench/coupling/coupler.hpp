#pragma once
// The coupler: one coupling window between particle bodies (fluid) and mesh bodies (cloth, kinematic
// meshes), following "Boundary Handling at Cloth-Fluid Contact" (Huber et al. 2015) §3.
#include <span>
#include <string>
#include <unordered_set>
#include <vector>

#include "drench/geometry/spatial_hash.hpp"
#include "drench/geometry/vec.hpp"

namespace drench {

enum class CcdMode { always, automatic, off };
enum class Slip { free, no_slip };

CcdMode parse_ccd_mode(const std::string& s);  // "always" | "auto" | "off"; throws std::invalid_argument
Slip parse_slip(const std::string& s);         // "free" | "no-slip"; throws std::invalid_argument
const char* to_string(CcdMode m);
const char* to_string(Slip s);

struct CouplingParams {
  double thickness = 0.001;  // h (m): the cloth's half-thickness that particles keep from its mid-surface
  double stiffness = 1e4;    // k of eq. 4 (N/m)
  CcdMode ccd = CcdMode::always;
  double friction = 0.0;        // mu of eq. 8; 0 = free slip (unless slip is no_slip)
  Slip slip = Slip::free;       // no_slip: relative tangential velocity at contact is removed
  int iterations = 4;           // Gauss-Seidel sweeps of the repulsion impulses
  int ccd_passes = 8;           // CCD passes before the fail-safe takes over
  double ccd_tolerance = 0.01;  // CCD reports a point closer than this * h to a triangle as a hit
  // A CCD hit is an inelastic stop that keeps the pair's start gap; a pair that started closer than
  // this * h is opened to this * h at the window's end (exactly so against a kinematic triangle; a free
  // triangle tilts under the impulse and may end closer, but never within ccd_tolerance * h: the CCD passes
  // go on until no pair comes that close).
  double separation = 0.1;
  double spring_cap = 0.1;        // Bridson's cap: one window's elastic impulse opens at most this * overlap
  bool report_contacts = false;   // fill CouplingResult::contacts (wetting needs them); off costs nothing
  bool report_reactions = false;  // fill CouplingResult::reactions (implicit coupling); off costs nothing
};

// One participant's state for a window: start positions, candidate end positions (what its solver
// would do without contact), inverse masses (0 = pinned / kinematic), and triangles for meshes.
struct BodyView {
  std::span<const Vec3> x0;          // #N start positions
  std::span<const Vec3> x1;          // #N candidate end positions
  std::span<const double> inv_mass;  // #N inverse masses (1/kg), >= 0
  std::span<const Tri> triangles;    // #T vertex indices into this body; empty for a particle body
};

struct PhaseSeconds {
  double broadphase = 0, repulsion = 0, ccd = 0, friction = 0, failsafe = 0;
};

struct CouplingStats {
  PhaseSeconds seconds;
  long candidate_pairs = 0;  // particle-triangle pairs from the broad phase
  int broad_phases = 0;  // 1, plus one for each time impulses moved mesh vertices off their reserved boxes
  long requeried_points =
      0;                     // particles requeried locally after impulses moved them off their reserved boxes
  long proximity_pairs = 0;  // pairs within h at the window start
  long contacts = 0;         // pairs that received a normal impulse
  long ccd_candidate_pairs = 0;  // narrow-phase CCD tests, summed over passes
  long impacts = 0;              // CCD hits answered with an impulse
  int ccd_passes = 0;            // passes run
  long failsafe_zones = 0;       // impact zones formed by the fail-safe
  long failsafe_unresolved = 0;  // hits the fail-safe could not remove (e.g. two kinematic points)
  double momentum_error = 0;     // |sum m dv - external impulse| / sum |m dv|, over points with mass
  double tangential_before = 0;  // sum over contacts of |relative tangential velocity| before correction
  double tangential_after = 0;   // ... after correction
  double min_distance = 0;       // min distance over contacts at the window's end (inf when none)
  double kinematic_work = 0;  // J: work that moving points of inverse mass 0 (moving meshes) did on the rest
};

// Corrected velocity of one touched point.
struct Correction {
  int index;  // point index within its body
  Vec3 velocity;
};

// A particle that was in contact with a mesh triangle in this window: within h of it at the window's
// start (proximity) or hit by the CCD. Indices are local to their bodies.
struct ContactRecord {
  int particle_body, particle;
  int mesh_body;
  Tri vertices;      // the triangle's vertex indices within mesh_body
  Vec3 barycentric;  // weights of the triangle point in contact
};

// The impulse the other points put on one point of inverse mass 0 (N s): what a kinematic point would
// have taken had it been free (implicit coupling iterates a cloth as a kinematic body with these).
struct Reaction {
  int index;  // point index within its body
  Vec3 impulse;
};

struct CouplingResult {
  std::vector<std::vector<Correction>> corrections;  // per body, only the points whose velocity changed
  std::vector<std::vector<Reaction>> reactions;      // with report_reactions: per body, points of inverse
                                                     // mass 0 that got an impulse
  CouplingStats stats;
  std::vector<ContactRecord>
      contacts;  // with CouplingParams::report_contacts: proximity pairs, then CCD hits
};

// Runs one coupling window (DESIGN §1 steps 1-5): broad phase, proximity and repulsion impulses
// (eqs. 1-4), continuous collision passes (eq. 6) and the rigid impact-zone fail-safe, tangential
// boundary condition (eq. 8), with every impulse distributed by barycentric weights so that linear
// momentum is conserved and points of inverse mass 0 never change velocity.
// The solver then sets x(t+dt) = x0 + dt v'. Reuses its buffers between windows.
class Coupler {
 public:
  explicit Coupler(CouplingParams params = {}) : params_(params) {}
  const CouplingParams& params() const { return params_; }

  CouplingResult couple(std::span<const BodyView> bodies, double dt);

 private:
  struct Pair {
    int particle;  // global point index
    int tri;       // global triangle index
  };
  // A particle-triangle pair that is, or was made, a contact in this window.
  struct Contact {
    int particle, tri;
    Vec3 b;          // barycentric weights of the triangle point in contact
    Vec3 n;          // unit normal, pointing from the triangle towards the particle
    double overlap;  // h - distance at the window's start (eq. 3); <= 0 when outside the band
    bool active = false;
    double dvn = 0;  // normal velocity change of the current sweep
  };

  void gather(std::span<const BodyView> bodies, double dt);
  void broad_phase(double dt);
  void collect_pairs();
  void find_proximity();
  void repulsion(double dt, CouplingStats& stats);
  bool ccd_pass(double dt, CouplingStats& stats);
  bool refresh_pairs(double dt, CouplingStats& stats);
  bool ccd_hit(const Pair& pair, double dt, double& t) const;
  double reach_within_window(const Pair& pair, double dt) const;
  void respond_to_hit(const Pair& pair, double t, double dt);
  double eta() const { return params_.ccd_tolerance * params_.thickness; }
  bool tangential_on() const { return params_.slip == Slip::no_slip || params_.friction > 0; }
  void failsafe(double dt, CouplingStats& stats);
  void apply_impulse(int p, int tri, const Vec3& b, const Vec3& impulse);
  void tangential(int p, int tri, const Vec3& b, const Vec3& n, double dvn);
  double effective_inverse_mass(int p, int tri, const Vec3& b) const;
  Vec3 relative_velocity(int p, int tri, const Vec3& b) const;
  bool still_in_reserved_box(int point, double dt) const;
  bool renew_reserved_box(int point, double dt);
  void requery_particles(double dt);
  void add_pair(int p, int tri);
  Aabb reserved_box(int point, double dt) const;
  Aabb triangle_box(int tri) const;
  bool changed_since(const Pair& pair, int pass) const;
  bool moved_in_epoch(const Pair& pair) const;
  void precompute_hits(const std::vector<size_t>& which, double dt);

  CouplingParams params_;
  // Global arrays over the points of all bodies, rebuilt per window.
  std::vector<Vec3> x0_, v_, v_in_;
  std::vector<double> w_;
  std::vector<int> body_of_, offset_;
  std::vector<Tri> tris_;        // global point indices
  std::vector<int> particles_;   // global indices of particle-body points
  std::vector<int> slot_;        // per point: its position in particles_, -1 for a mesh vertex
  std::vector<Aabb> reserved_;   // per point: the box its motion may use without a new query
  std::vector<Aabb> tri_boxes_;  // per triangle: the reserved boxes of its vertices, inflated by h
  std::vector<Pair> pairs_;  // the broad phase's pairs (per particle by ascending triangle), then requeries'
  size_t pairs_from_broad_phase_ = 0;
  // The broad phase's hash of the triangles' boxes, rebuilt per window (collect_pairs; the requeries inside
  // the window use it too), and the pairs that each chunk of particles found.
  SpatialHash tri_hash_;
  std::vector<std::vector<Pair>> chunk_pairs_;
  std::vector<std::vector<Contact>> chunk_contacts_;
  std::unordered_set<uint64_t> extra_pairs_;     // keys of the pairs that requeries added
  std::vector<int> requery_;                     // particles that left their reserved boxes
  std::vector<int> stale_vertices_;              // mesh vertices that left their reserved boxes
  std::vector<std::pair<int, int>> pair_range_;  // per particle: its pairs in pairs_ from the broad phase
  // CCD tests run concurrently with the velocities at the start of a pass and are then applied in pair
  // order; a pair with a point that an earlier hit of the same pass moved is tested again (the serial
  // result, whatever the thread count).
  std::vector<char> hit_;
  std::vector<double> hit_t_;
  std::vector<int> moved_in_;  // per point: the epoch in which an impulse last changed its velocity
  int epoch_ = 0;
  std::vector<int> changed_in_pass_;  // per point: the last CCD pass that changed its velocity
  int pass_ = 0;                      // current CCD pass (repulsion counts as pass 0)
  Vec3 external_impulse_ = Vec3::Zero();
  std::vector<Vec3> reaction_;  // per point of inverse mass 0: the impulse it received in this window
  double kinematic_work_ = 0;
  double current_dt_ = 0;
  std::vector<Contact> contacts_;
};

}  // namespace drench
