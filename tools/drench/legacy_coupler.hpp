#pragma once
// The coupler as it was at drench 3d045a7: its pairs in the order of the hash's cells, every CCD pass over
// every pair, a full broad phase again whenever a mesh vertex left its reserved box. It uses today's
// SpatialHash (so its broad phase got faster with it). Kept only so that
// `drench bench-coupling --legacy` can report before-and-after figures in one run; it is not part of the
// library and goes when that comparison is no longer wanted.
#include "drench/coupling/coupler.hpp"
#include "drench/geometry/spatial_hash.hpp"

namespace drench::cli {

class LegacyCoupler {
 public:
  explicit LegacyCoupler(CouplingParams params = {}) : params_(params) {}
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

  void broad_phase(double dt);
  void repulsion(double dt, CouplingStats& stats);
  bool ccd_pass(double dt, CouplingStats& stats);
  void refresh_pairs(double dt, CouplingStats& stats);
  bool ccd_hit(const Pair& pair, double dt, double& t) const;
  void respond_to_hit(const Pair& pair, double t, double dt);
  double eta() const { return params_.ccd_tolerance * params_.thickness; }
  bool tangential_on() const { return params_.slip == Slip::no_slip || params_.friction > 0; }
  void failsafe(double dt, CouplingStats& stats);
  void apply_impulse(int p, int tri, const Vec3& b, const Vec3& impulse);
  void tangential(int p, int tri, const Vec3& b, const Vec3& n, double dvn);
  double effective_inverse_mass(int p, int tri, const Vec3& b) const;
  Vec3 relative_velocity(int p, int tri, const Vec3& b) const;
  bool still_in_reserved_box(int point, double dt) const;
  void requery_particles(double dt);
  Aabb reserved_box(int point, double dt) const;
  bool changed_since(const Pair& pair, int pass) const;

  CouplingParams params_;
  // Global arrays over the points of all bodies, rebuilt per window.
  std::vector<Vec3> x0_, v_, v_in_;
  std::vector<double> w_;
  std::vector<int> body_of_, offset_;
  std::vector<Tri> tris_;       // global point indices
  std::vector<int> particles_;  // global indices of particle-body points
  std::vector<Aabb> reserved_;  // per point: the box its motion may use without a new broad phase
  std::vector<Aabb> tri_boxes_;
  std::vector<Pair> pairs_;
  size_t pairs_from_broad_phase_ = 0;
  SpatialHash hash_;
  bool pairs_stale_ = false;                     // a mesh vertex left its reserved box: redo the broad phase
  std::vector<int> requery_;                     // particles that left their reserved boxes
  std::vector<std::pair<int, int>> pair_range_;  // per particle: its pairs in pairs_ from the broad phase
  std::vector<int> changed_in_pass_;             // per point: the last CCD pass that changed its velocity
  int pass_ = 0;                                 // current CCD pass (repulsion counts as pass 0)
  Vec3 external_impulse_ = Vec3::Zero();
  std::vector<Vec3> reaction_;  // per point of inverse mass 0: the impulse it received in this window
  double kinematic_work_ = 0;
  double current_dt_ = 0;
  std::vector<Contact> contacts_;
};

}  // namespace drench::cli
