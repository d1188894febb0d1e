#include "drench/coupling/coupler.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "drench/coupling/parallel.hpp"
#include "drench/geometry/point_triangle_ccd.hpp"
#include "drench/geometry/point_triangle_distance.hpp"

namespace drench {

CcdMode parse_ccd_mode(const std::string& s) {
  if (s == "always") return CcdMode::always;
  if (s == "auto") return CcdMode::automatic;
  if (s == "off") return CcdMode::off;
  throw std::invalid_argument("ccd must be always, auto or off (got \"" + s + "\")");
}
Slip parse_slip(const std::string& s) {
  if (s == "free") return Slip::free;
  if (s == "no-slip") return Slip::no_slip;
  throw std::invalid_argument("slip must be free or no-slip (got \"" + s + "\")");
}
const char* to_string(CcdMode m) {
  return m == CcdMode::always ? "always" : m == CcdMode::automatic ? "auto" : "off";
}
const char* to_string(Slip s) {
  return s == Slip::free ? "free" : "no-slip";
}

namespace {

using Clock = std::chrono::steady_clock;
enum : char { kMiss = 0, kHit = 1, kUntested = 2 };  // Coupler::hit_
double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Union-find over point indices, for the impact zones.
struct Zones {
  std::vector<int> parent;
  explicit Zones(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  bool unite(int a, int b) {
    a = find(a), b = find(b);
    if (a == b) return false;
    parent[std::max(a, b)] = std::min(a, b);
    return true;
  }
};

// v(x) = v_center + omega x (x - center).
struct RigidMotion {
  Vec3 center, v_center, omega;
  Vec3 velocity(const Vec3& x) const { return v_center + omega.cross(x - center); }
};

// The rigid motion that keeps the weighted linear and angular momentum of the points (for unit weights,
// the least-squares rigid fit of their velocities). A pseudo-inverse of the inertia tensor covers
// collinear points, which have no inertia about their axis.
template <class Weight>
RigidMotion rigid_fit(const std::vector<int>& points, const std::vector<Vec3>& x, const std::vector<Vec3>& v,
                      Weight&& weight) {
  double mass = 0;
  Vec3 center = Vec3::Zero(), momentum = Vec3::Zero();
  for (int i : points) {
    const double m = weight(i);
    mass += m;
    center += m * x[i];
    momentum += m * v[i];
  }
  center /= mass;
  Vec3 angular = Vec3::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  for (int i : points) {
    const double m = weight(i);
    const Vec3 r = x[i] - center;
    angular += m * r.cross(v[i]);
    inertia += m * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(inertia);
  const Vec3 ev = eig.eigenvalues();
  Vec3 inv = Vec3::Zero();
  for (int k = 0; k < 3; ++k)
    if (ev[k] > 1e-12 * ev.maxCoeff()) inv[k] = 1.0 / ev[k];
  const Vec3 omega = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() * angular;
  return {center, momentum / mass, omega};
}

}  // namespace

bool Coupler::still_in_reserved_box(int point, double dt) const {
  const Vec3 end = x0_[point] + dt * v_[point];
  const Aabb& r = reserved_[point];
  return (end.array() >= r.lo.array()).all() && (end.array() <= r.hi.array()).all();
}

void Coupler::apply_impulse(int p, int tri, const Vec3& b, const Vec3& impulse) {
  // The particle gets +I, the triangle point -I, spread over its nodes by barycentric weight: node i
  // changes velocity by -b_i w_i I, so the triangle's momentum changes by exactly -I (sum b_i = 1).
  const Tri& t = tris_[tri];
  // Points of inverse mass 0 that move (a moving mesh) do work on the others: force times their velocity.
  v_[p] += w_[p] * impulse;
  Vec3 free_share = w_[p] > 0 ? impulse : Vec3::Zero();
  const bool react = params_.report_reactions;
  if (!(w_[p] > 0)) {
    kinematic_work_ -= impulse.dot(v_[p]);
    if (react) reaction_[p] += impulse;
  }
  for (int i = 0; i < 3; ++i) {
    v_[t[i]] -= (b[i] * w_[t[i]]) * impulse;
    if (w_[t[i]] > 0) {
      free_share -= b[i] * impulse;
    } else {
      kinematic_work_ += b[i] * impulse.dot(v_[t[i]]);
      if (react) reaction_[t[i]] -= b[i] * impulse;
    }
  }
  external_impulse_ += free_share;  // momentum that points of zero inverse mass put in
  changed_in_pass_[p] = pass_;
  moved_in_[p] = epoch_;
  for (int i : t) changed_in_pass_[i] = pass_, moved_in_[i] = epoch_;
  // A point that left its reserved box may meet triangles (particles) the broad phase did not pair it with.
  if (!still_in_reserved_box(p, current_dt_)) requery_.push_back(p);
  for (int i : t)
    if (!still_in_reserved_box(i, current_dt_)) stale_vertices_.push_back(i);
}

bool Coupler::changed_since(const Pair& pr, int pass) const {
  const Tri& t = tris_[pr.tri];
  return changed_in_pass_[pr.particle] >= pass || changed_in_pass_[t[0]] >= pass ||
         changed_in_pass_[t[1]] >= pass || changed_in_pass_[t[2]] >= pass;
}

// The room a point's box leaves around its candidate path, for what impulses change before the point must
// be requeried. A particle that leaves its box is requeried alone, so its room is small: 0.1 (h + path). A
// mesh vertex that leaves its box takes a fresh broad phase, so its room is h + 0.1 path. On a light cloth
// under a jet (examples/jet_on_cloth.json) 0.1 (h + path) took 2.6 broad phases per window, and h + path
// and h + 0.1 path 1.02, with the same results; under heavy rain (bench-coupling --areal-density 0.1),
// where vertices are flung far within a window, h + path gave 580 K pairs per window and h + 0.1 path 69 K.
// A vertex of inverse mass 0 is never moved by an impulse.
Aabb Coupler::reserved_box(int i, double dt) const {
  const Vec3 end = x0_[i] + dt * v_[i];
  Aabb box = swept_box(x0_[i], end);
  const double h = params_.thickness, path = (end - x0_[i]).norm();
  box.inflate(slot_[i] < 0 && w_[i] > 0 ? h + 0.1 * path : 0.1 * (h + path));
  return box;
}

Aabb Coupler::triangle_box(int tri) const {
  const Tri& t = tris_[tri];
  Aabb box = reserved_[t[0]];
  for (int i = 1; i < 3; ++i) {
    box.add(reserved_[t[i]].lo);
    box.add(reserved_[t[i]].hi);
  }
  box.inflate(params_.thickness);  // proximity reaches h beyond the triangle
  return box;
}

// A particle that left its reserved box gets a box that covers its new motion as well; false if it had not
// left.
bool Coupler::renew_reserved_box(int i, double dt) {
  if (still_in_reserved_box(i, dt)) return false;
  Aabb box = reserved_box(i, dt);
  box.add(reserved_[i].lo);
  box.add(reserved_[i].hi);
  reserved_[i] = box;
  return true;
}

void Coupler::add_pair(int p, int tri) {
  const auto [begin, end] = pair_range_[p];
  const auto first = pairs_.begin() + begin, last = pairs_.begin() + end;
  const auto it = std::lower_bound(first, last, tri, [](const Pair& a, int t) { return a.tri < t; });
  if (it != last && it->tri == tri) return;  // from the broad phase (ascending by triangle)
  const uint64_t key = (static_cast<uint64_t>(p) << 32) | static_cast<uint32_t>(tri);
  if (!extra_pairs_.insert(key).second) return;
  pairs_.push_back({p, tri});
  changed_in_pass_[p] = pass_;  // the new pair has not been tested yet
}

// Particles that impulses moved off their reserved boxes: grow the boxes and pair them with the triangles
// the grown boxes reach (the broad phase's hash of the triangles' boxes, which stay as they are until the
// next broad phase), by ascending index.
void Coupler::requery_particles(double dt) {
  std::sort(requery_.begin(), requery_.end());
  requery_.erase(std::unique(requery_.begin(), requery_.end()), requery_.end());
  std::vector<uint32_t> found;
  for (int p : requery_) {
    if (!renew_reserved_box(p, dt)) continue;
    found.clear();
    tri_hash_.query(reserved_[p], [&](uint32_t t) { found.push_back(t); });
    std::sort(found.begin(), found.end());
    for (uint32_t t : found) add_pair(p, static_cast<int>(t));
  }
  requery_.clear();
}

double Coupler::effective_inverse_mass(int p, int tri, const Vec3& b) const {
  const Tri& t = tris_[tri];
  return w_[p] + b[0] * b[0] * w_[t[0]] + b[1] * b[1] * w_[t[1]] + b[2] * b[2] * w_[t[2]];
}

Vec3 Coupler::relative_velocity(int p, int tri, const Vec3& b) const {
  const Tri& t = tris_[tri];
  return v_[p] - (b[0] * v_[t[0]] + b[1] * v_[t[1]] + b[2] * v_[t[2]]);
}

void Coupler::tangential(int p, int tri, const Vec3& b, const Vec3& n, double dvn) {
  if (!tangential_on()) return;
  const double w_eff = effective_inverse_mass(p, tri, b);
  if (!(w_eff > 0)) return;
  const Vec3 vr = relative_velocity(p, tri, b);
  const Vec3 vt = vr - vr.dot(n) * n;
  const double vt_len = vt.norm();
  if (!(vt_len > 0)) return;
  // eq. 8: v_t = max(1 - mu dv_N / |v_t_pre|, 0) v_t_pre; no-slip is the limit mu -> infinity.
  const double scale =
      params_.slip == Slip::no_slip ? 0.0 : std::max(1.0 - params_.friction * dvn / vt_len, 0.0);
  apply_impulse(p, tri, b, ((scale - 1.0) / w_eff) * vt);
}

// Once per window (and again when a mesh vertex leaves its reserved box): reserved boxes, triangle boxes,
// and each particle's triangles.
void Coupler::broad_phase(double dt) {
  const size_t n = x0_.size();
  reserved_.resize(n);
  // Each point may move a little off its candidate path (impulses) before it must be requeried.
  parallel::for_each_index(n, [&](size_t i) { reserved_[i] = reserved_box(static_cast<int>(i), dt); });
  tri_boxes_.resize(tris_.size());
  parallel::for_each_index(tris_.size(),
                           [&](size_t t) { tri_boxes_[t] = triangle_box(static_cast<int>(t)); });
  pairs_.clear();
  requery_.clear();
  stale_vertices_.clear();
  extra_pairs_.clear();
  pair_range_.assign(n, {0, 0});
  pairs_from_broad_phase_ = 0;
  if (tris_.empty() || particles_.empty()) return tri_hash_.build({}, 1.0);
  collect_pairs();
  pairs_from_broad_phase_ = pairs_.size();  // every pair is new to the CCD: changed_in_pass_ is all pass 0
}

// Each particle's triangles, by ascending index, particles in order. The triangles' boxes are hashed afresh
// (they all move; a dense grid of cells 1.5 times a triangle's box wide on average, boxes stored in floats
// in their buckets; coupling/README.md) and each particle that may meet the mesh queries its reserved box,
// which covers a cell or two; its few triangles are then sorted. Chunks of particles run concurrently and
// are joined in chunk order: the pairs are those of one serial loop. (Hashing the particles and letting each
// triangle query them took 1.3-1.5 times as long with this hash at the paper's setting of bench-coupling.)
void Coupler::collect_pairs() {
  Aabb all;  // particles outside every triangle's box meet no triangle
  double extent = 0;
  for (const Aabb& b : tri_boxes_) all.add(b.lo), all.add(b.hi), extent += (b.hi - b.lo).maxCoeff();
  tri_hash_.build(tri_boxes_, std::max(1.5 * extent / tri_boxes_.size(), 1e-12));
  const size_t n = particles_.size();
  const int chunks = parallel::chunks_for(n, 1024);
  chunk_pairs_.resize(chunks);
  parallel::for_chunks(n, chunks, [&](int c, size_t begin, size_t end) {
    std::vector<Pair>& out = chunk_pairs_[c];
    out.clear();
    for (size_t k = begin; k < end; ++k) {
      const int p = particles_[k];
      if (!all.overlaps(reserved_[p])) continue;
      const size_t first = out.size();
      tri_hash_.query(reserved_[p], [&](uint32_t t) { out.push_back({p, static_cast<int>(t)}); });
      std::sort(out.begin() + first, out.end(), [](const Pair& x, const Pair& y) { return x.tri < y.tri; });
    }
  });
  for (const auto& chunk : chunk_pairs_) pairs_.insert(pairs_.end(), chunk.begin(), chunk.end());
  for (size_t k = 0; k < pairs_.size();) {  // each particle's pairs are one run
    size_t e = k + 1;
    while (e < pairs_.size() && pairs_[e].particle == pairs_[k].particle) ++e;
    pair_range_[pairs_[k].particle] = {static_cast<int>(k), static_cast<int>(e)};
    k = e;
  }
}

namespace {

// Distance from p to the plane of triangle (a, b, c) less a generous rounding allowance: never more than
// point_triangle_distance_lower_bound(p, a, b, c) (to rounding far below the allowance); -inf for a
// degenerate triangle.
double plane_distance_lower_bound(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const Vec3 n = ab.cross(ac);
  const double nn = n.norm();
  if (!(nn > 0)) return -std::numeric_limits<double>::infinity();
  const double slack = 256 * kUnitRoundoff * ab.norm() * ac.norm() * ap.norm();
  return (std::abs(n.dot(ap)) - slack) / (nn * (1 + 64 * kUnitRoundoff));
}

}  // namespace

// Proximity at the window's start (eq. 1): the closest-feature distance below h. Pairs are examined
// concurrently in chunks, joined in pair order. Two tests spare a closest-point query where it could only
// find h or more: a particle outside the triangle's start box inflated by h (with room for rounding), and
// one farther than h from the triangle's plane. plane_distance_lower_bound never exceeds the true distance
// to the plane, hence to the triangle, and the query's distance is that from the particle to a point within
// 16 u max|x| of the triangle (weights >= 0 that sum to 1 within 3 u), so an allowance of 128 u times the
// box's largest coordinate keeps every pair the query would keep.
void Coupler::find_proximity() {
  const double h = params_.thickness;
  const size_t n = pairs_.size();
  const int chunks = parallel::chunks_for(n);
  chunk_contacts_.resize(chunks);
  parallel::for_chunks(n, chunks, [&](int c, size_t begin, size_t end) {
    std::vector<Contact>& out = chunk_contacts_[c];
    out.clear();
    for (size_t k = begin; k < end; ++k) {
      const Pair& pr = pairs_[k];
      const Tri& t = tris_[pr.tri];
      const Vec3& xp = x0_[pr.particle];
      Aabb start;
      for (int i : t) start.add(x0_[i]);
      start.inflate(h * (1 + 1e-6) + 64 * kUnitRoundoff * xp.lpNorm<Eigen::Infinity>());
      if (!start.overlaps(swept_box(xp, xp))) continue;
      const double scale = std::max(start.lo.cwiseAbs().maxCoeff(), start.hi.cwiseAbs().maxCoeff());
      if (plane_distance_lower_bound(xp, x0_[t[0]], x0_[t[1]], x0_[t[2]]) >=
          h * (1 + 1e-12) + 128 * kUnitRoundoff * scale)
        continue;
      const ClosestPoint cp = closest_point_on_triangle(xp, x0_[t[0]], x0_[t[1]], x0_[t[2]]);
      if (!(cp.distance < h)) continue;
      Vec3 n;
      if (cp.feature == Feature::face || !(cp.distance > 0)) {
        n = (x0_[t[1]] - x0_[t[0]]).cross(x0_[t[2]] - x0_[t[0]]);
        if (!(n.squaredNorm() > 0)) continue;  // degenerate and touching: left to the CCD
        n.normalize();
        double side = (xp - cp.point).dot(n);
        if (side == 0) side = -relative_velocity(pr.particle, pr.tri, cp.barycentric).dot(n);
        if (side < 0) n = -n;
      } else {
        n = (xp - cp.point) / cp.distance;
      }
      out.push_back({pr.particle, pr.tri, cp.barycentric, n, h - cp.distance});
    }
  });
  contacts_.clear();
  for (const auto& chunk : chunk_contacts_) contacts_.insert(contacts_.end(), chunk.begin(), chunk.end());
}

void Coupler::repulsion(double dt, CouplingStats& stats) {
  find_proximity();
  stats.proximity_pairs = static_cast<long>(contacts_.size());

  // Gauss-Seidel sweeps: normal impulses pair after pair, then the tangential condition on the contacts.
  for (int sweep = 0; sweep < std::max(params_.iterations, 1); ++sweep) {
    for (Contact& c : contacts_) {
      c.dvn = 0;
      const double w_eff = effective_inverse_mass(c.particle, c.tri, c.b);
      if (!(w_eff > 0)) continue;
      const double vn = relative_velocity(c.particle, c.tri, c.b).dot(c.n);
      double dvn = vn < 0 ? -vn : 0.0;  // inelastic: stop the approach (eq. 2)
      // Elastic repulsion for the overlap (eqs. 3-4), once per window, capped as in Bridson et al.
      // 2002 so that it opens at most spring_cap of the overlap within the window.
      if (sweep == 0 && c.overlap > 0) {
        const double cap = params_.spring_cap * c.overlap / dt;
        const double vn_after = vn + dvn;
        if (vn_after < cap) dvn += std::min(dt * params_.stiffness * c.overlap * w_eff, cap - vn_after);
      }
      if (dvn > 0) {
        apply_impulse(c.particle, c.tri, c.b, (dvn / w_eff) * c.n);
        if (!c.active) ++stats.contacts;
        c.active = true;
        c.dvn = dvn;
      }
    }
    if (!tangential_on()) continue;
    const auto t0 = Clock::now();
    for (const Contact& c : contacts_)
      if (c.active) tangential(c.particle, c.tri, c.b, c.n, c.dvn);
    stats.seconds.friction += since(t0);
  }
}

// How far the pair's relative motion can close their distance within the window (ccd auto's bound).
double Coupler::reach_within_window(const Pair& pr, double dt) const {
  const Tri& tr = tris_[pr.tri];
  const Vec3 vp = v_[pr.particle] - v_[tr[0]], vb = v_[tr[1]] - v_[tr[0]], vc = v_[tr[2]] - v_[tr[0]];
  return dt * (vp.norm() + std::max(vb.norm(), vc.norm()));
}

bool Coupler::ccd_hit(const Pair& pr, double dt, double& t) const {
  const Tri& tr = tris_[pr.tri];
  const int p = pr.particle;
  auto motion = [&]() __attribute__((always_inline)) {
    PointTriangleMotion m;
    m.p0 = x0_[p], m.a0 = x0_[tr[0]], m.b0 = x0_[tr[1]], m.c0 = x0_[tr[2]];
    m.p1 = x0_[p] + dt * v_[p];
    m.a1 = x0_[tr[0]] + dt * v_[tr[0]];
    m.b1 = x0_[tr[1]] + dt * v_[tr[1]];
    m.c1 = x0_[tr[2]] + dt * v_[tr[2]];
    return m;
  };
  // Provably apart: the CCD's own first test with the largest tolerance it can be given, so skipping the
  // pair here gives exactly the answer the CCD would. Most pairs end here: the motion the test reads stays
  // in registers and the one the rest reads is built again, with the same values (396 against 436 M
  // instructions over bench-coupling's 60 windows; always_inline, or GCC calls the builder out of line).
  if (point_triangle_boxes_apart(motion(), eta())) return false;
  const PointTriangleMotion m = motion();
  // A pair that starts closer than eta would count as a hit whatever it does; for it the tolerance
  // shrinks to half its start distance, so the CCD reports approach, not the state it started in. The
  // distance to the triangle's plane, less rounding, is a cheaper lower bound: when it is 2 eta or more,
  // so is the rigorous one, and the tolerance is eta either way.
  const double reach = params_.ccd == CcdMode::automatic ? reach_within_window(pr, dt) : 0;
  const double plane = plane_distance_lower_bound(m.p0, m.a0, m.b0, m.c0);
  double tolerance = eta();
  if (!(plane >= 2 * eta()) ||
      (params_.ccd == CcdMode::automatic && !(plane - reach * (1 + 1e-12) > eta()))) {
    const double d = point_triangle_distance_lower_bound(m.p0, m.a0, m.b0, m.c0);
    tolerance = std::min(eta(), 0.5 * std::max(d, 0.0));
    // ccd auto: skip the pair when the relative motion cannot close the gap at the start (conservative).
    if (params_.ccd == CcdMode::automatic && d - reach * (1 + 1e-12) > tolerance) return false;
  } else if (params_.ccd == CcdMode::automatic) {
    return false;  // the plane's bound already proves that the motion cannot close the gap
  }
  const CcdHit hit = point_triangle_ccd(m, tolerance);
  t = hit.t;
  return hit.hit;
}

void Coupler::respond_to_hit(const Pair& pr, double t, double dt) {
  const Tri& tr = tris_[pr.tri];
  const int p = pr.particle;
  const double h = params_.thickness;
  auto at = [&](int i, double s) -> Vec3 { return x0_[i] + (s * dt) * v_[i]; };
  const Vec3 xp = at(p, t), xa = at(tr[0], t), xb = at(tr[1], t), xc = at(tr[2], t);
  const ClosestPoint cp = closest_point_on_triangle(xp, xa, xb, xc);
  const Vec3& b = cp.barycentric;
  const Vec3 vr = relative_velocity(p, pr.tri, b);
  const Vec3 start_gap = x0_[p] - (b[0] * x0_[tr[0]] + b[1] * x0_[tr[1]] + b[2] * x0_[tr[2]]);

  // The impulse acts along the face normal for face contact, along the closest-feature direction at
  // an edge or vertex; oriented towards the side the particle came from.
  Vec3 n = (xb - xa).cross(xc - xa);
  const bool face_ok = n.squaredNorm() > 0;
  if (cp.feature != Feature::face && cp.distance > 0) {
    n = (xp - cp.point) / cp.distance;
  } else if (face_ok) {
    n.normalize();
    double side = start_gap.dot(n);
    if (side == 0) side = -vr.dot(n);
    if (side < 0) n = -n;
  } else if (vr.squaredNorm() > 0) {
    n = -vr.normalized();
  } else {
    return;  // nothing moves relative to the triangle: nothing an impulse could fix
  }
  const double w_eff = effective_inverse_mass(p, pr.tri, b);
  if (!(w_eff > 0)) return;  // both sides immovable: left to the fail-safe's accounting
  // An inelastic stop (eq. 2; Bridson et al. 2002): the relative normal velocity becomes 0 for the whole
  // window, so the pair ends with its start gap along n. Only a pair that started closer than
  // separation * h is opened to it. Aiming every hit at one gap instead stacked the fluid's layers onto one
  // plane at large steps, which the fluid then turned into velocity.
  const double target = std::max(params_.separation * h - start_gap.dot(n), 0.0) / dt;
  const double vn = vr.dot(n);
  double dvn = target - vn;
  if (!(dvn > 0)) dvn = params_.separation * h / dt;  // grazing hit: push apart a little
  apply_impulse(p, pr.tri, b, (dvn / w_eff) * n);
  tangential(p, pr.tri, b, n, dvn);
  contacts_.push_back({p, pr.tri, b, n, 0.0, true, dvn});
}

// Particles that impulses moved off their reserved boxes are requeried locally. A mesh vertex that left
// its box takes a fresh broad phase (as many as passes need): requerying a vertex's triangles locally
// against an index of the particles was tried, and on a light cloth flung about by fast particles the
// pairs that such requeries list outgrew those of a fresh broad phase several times over. The triangles'
// index persists, so a fresh broad phase re-inserts only the triangles that left their fat boxes.
// Returns true after a fresh broad phase.
bool Coupler::refresh_pairs(double dt, CouplingStats& stats) {
  if (stale_vertices_.empty() && requery_.empty()) return false;
  const auto t0 = Clock::now();
  const bool rebuild = !stale_vertices_.empty();
  if (rebuild) {
    broad_phase(dt);
    std::fill(changed_in_pass_.begin(), changed_in_pass_.end(), pass_);  // every pair is new to the CCD
    ++stats.broad_phases;
  } else {
    stats.requeried_points += static_cast<long>(requery_.size());
    requery_particles(dt);
  }
  stats.seconds.broadphase += since(t0);
  return rebuild;
}

bool Coupler::moved_in_epoch(const Pair& pr) const {
  const Tri& t = tris_[pr.tri];
  return moved_in_[pr.particle] == epoch_ || moved_in_[t[0]] == epoch_ || moved_in_[t[1]] == epoch_ ||
         moved_in_[t[2]] == epoch_;
}

namespace {

// Whether precompute_hits tests n pairs ahead. On one thread the serial loop tests each pair when it gets
// there: testing ahead would only add the re-tests of pairs that earlier hits made stale.
bool tests_ahead(size_t n) {
  return parallel::chunks_for(n, 256) >= 2;
}

}  // namespace

// CCD of the pairs `which` (indices into pairs_) with the current velocities, concurrently, into hit_ and
// hit_t_; then a new epoch begins, so that moved_in_epoch() tells which of them an impulse has made stale.
void Coupler::precompute_hits(const std::vector<size_t>& which, double dt) {
  hit_.assign(pairs_.size(), kUntested);
  hit_t_.resize(pairs_.size());
  ++epoch_;
  if (!tests_ahead(which.size())) return;
  parallel::for_each_index(
      which.size(),
      [&](size_t i) {
        const size_t k = which[i];
        hit_[k] = ccd_hit(pairs_[k], dt, hit_t_[k]) ? kHit : kMiss;
      },
      256);
}

bool Coupler::ccd_pass(double dt, CouplingStats& stats) {
  // Pass k tests only pairs with a point whose velocity changed in pass k - 1 or later (the repulsion
  // is pass 0): any other pair was cleared with the very same motion before.
  const int tested_since = pass_;
  ++pass_;
  refresh_pairs(dt, stats);
  std::vector<size_t> candidates;  // listed only where they may be tested ahead (never more than all pairs)
  if (tests_ahead(pairs_.size()))
    for (size_t k = 0; k < pairs_.size(); ++k)
      if (changed_since(pairs_[k], tested_since)) candidates.push_back(k);
  precompute_hits(candidates, dt);
  // Applied in pair order, as one serial loop would: a hit changes velocities, which may make later pairs
  // candidates or change their answer; those are tested again here.
  bool any = false;
  for (size_t k = 0; k < pairs_.size(); ++k) {
    const Pair pr = pairs_[k];
    if (!changed_since(pr, tested_since)) continue;
    ++stats.ccd_candidate_pairs;
    double t = 1.0;
    bool hit;
    if (hit_[k] != kUntested && !moved_in_epoch(pr))
      hit = hit_[k] == kHit, t = hit_t_[k];
    else
      hit = ccd_hit(pr, dt, t);
    if (!hit) continue;
    any = true;
    ++stats.impacts;
    respond_to_hit(pr, t, dt);
  }
  return any;
}

// Rigid impact zones (Provot 1997, Bridson et al. 2002): points of pairs that still collide after the
// CCD passes are merged into zones, and each zone moves as one body. A zone's velocity field
// v(x) = v_cm + omega x (x - x_cm) moves its points by the common affine map I + t [omega]_x, which is
// invertible and never shortens a distance, so no two points of one zone can come into contact within
// the window. Every iteration either finds no hit, merges zones, or retires a hit inside one zone as
// unresolvable; hence the loop ends.
void Coupler::failsafe(double dt, CouplingStats& stats) {
  Zones zones(x0_.size());
  std::vector<char> retired(pairs_.size(), 0);
  // An iteration re-tests only pairs it has not tested with the current velocities: new pairs, and pairs
  // with a point whose zone the previous iteration re-projected. Any other pair was cleared (or retired)
  // with the very same motion before; without this every iteration was a full pass over all pairs.
  std::vector<int> reprojected_in(x0_.size(), 0);
  size_t tested = 0;  // pairs [0, tested) were tested by the previous iteration
  std::vector<size_t> to_test;
  for (int iteration = 1;; ++iteration) {
    if (refresh_pairs(dt, stats)) {
      retired.assign(pairs_.size(), 0);  // a fresh broad phase: every pair is new
      tested = 0;
    } else {
      retired.resize(pairs_.size(), 0);  // requeries append pairs: [0, tested) keep their meaning
    }
    auto needs_test = [&](size_t k) {
      if (k >= tested) return true;
      const Tri& tr = tris_[pairs_[k].tri];
      const int last = iteration - 1;
      return reprojected_in[pairs_[k].particle] == last || reprojected_in[tr[0]] == last ||
             reprojected_in[tr[1]] == last || reprojected_in[tr[2]] == last;
    };
    std::vector<int> touched_roots;
    // A hit is beyond the zones only when its points were one zone, already moving rigidly, before this
    // sweep; points united during the sweep become rigid at its end.
    std::vector<int> root_before(x0_.size());
    for (size_t i = 0; i < x0_.size(); ++i) root_before[i] = zones.find(static_cast<int>(i));
    // Velocities do not change within a sweep: the tests may run concurrently, the zones merge in pair order.
    to_test.clear();
    for (size_t k = 0; k < pairs_.size(); ++k)
      if (!retired[k] && needs_test(k)) to_test.push_back(k);
    precompute_hits(to_test, dt);
    stats.ccd_candidate_pairs += static_cast<long>(to_test.size());
    for (size_t k : to_test) {
      double t;
      if (hit_[k] == kUntested) hit_[k] = ccd_hit(pairs_[k], dt, t) ? kHit : kMiss;
      if (hit_[k] != kHit) continue;
      const Tri& tr = tris_[pairs_[k].tri];
      const int p = pairs_[k].particle;
      const bool one_zone = root_before[p] == root_before[tr[0]] && root_before[p] == root_before[tr[1]] &&
                            root_before[p] == root_before[tr[2]];
      for (int i = 0; i < 3; ++i) zones.unite(p, tr[i]);
      if (one_zone) {
        retired[k] = 1;  // already one rigid zone: nothing more a zone can do
        ++stats.failsafe_unresolved;
        continue;
      }
      touched_roots.push_back(zones.find(p));
    }
    tested = pairs_.size();
    if (touched_roots.empty()) break;
    // Re-project every zone that changed.
    std::vector<char> is_root(x0_.size(), 0);
    for (int r : touched_roots) is_root[zones.find(r)] = 1;
    std::vector<std::vector<int>> groups(x0_.size());
    for (size_t i = 0; i < x0_.size(); ++i) {
      const int r = zones.find(static_cast<int>(i));
      if (is_root[r]) groups[r].push_back(static_cast<int>(i));
    }
    for (size_t r = 0; r < groups.size(); ++r) {
      const auto& g = groups[r];
      if (g.size() < 2) continue;
      std::vector<int> pinned;
      for (int i : g)
        if (!(w_[i] > 0)) pinned.push_back(i);
      if (pinned.empty()) {
        // Free zone: the rigid motion with the zone's linear and angular momentum.
        const RigidMotion r = rigid_fit(g, x0_, v_, [&](int i) { return 1.0 / w_[i]; });
        for (int i : g) v_[i] = r.velocity(x0_[i]);
      } else {
        // Points of zero inverse mass cannot be moved: the zone follows them. A common translation is
        // exact; kinematic points that move differently are followed by their least-squares rigid motion.
        auto momentum = [&] {
          Vec3 sum = Vec3::Zero();
          for (int i : g)
            if (w_[i] > 0) sum += v_[i] / w_[i];
          return sum;
        };
        const Vec3 before = momentum();
        const Vec3 u = v_[pinned[0]];
        bool common = true;
        for (int i : pinned) common &= v_[i] == u;
        const RigidMotion r = common ? RigidMotion{Vec3::Zero(), u, Vec3::Zero()}
                                     : rigid_fit(pinned, x0_, v_, [](int) { return 1.0; });
        for (int i : g)
          if (w_[i] > 0) v_[i] = r.velocity(x0_[i]);
        const Vec3 given = momentum() - before;
        external_impulse_ += given;
        if (params_.report_reactions)
          for (int i : pinned) reaction_[i] -= given / static_cast<double>(pinned.size());
        // The work of the zone's kinematic points: exact for a common translation, with their mean velocity
        // otherwise.
        Vec3 u_mean = Vec3::Zero();
        for (int i : pinned) u_mean += v_[i];
        kinematic_work_ += given.dot(u_mean / static_cast<double>(pinned.size()));
      }
      for (int i : g) {
        reprojected_in[i] = iteration;
        if (!still_in_reserved_box(i, dt)) (slot_[i] >= 0 ? requery_ : stale_vertices_).push_back(i);
      }
    }
  }
  std::vector<int> size(x0_.size(), 0);
  for (size_t i = 0; i < x0_.size(); ++i) ++size[zones.find(static_cast<int>(i))];
  stats.failsafe_zones = std::count_if(size.begin(), size.end(), [](int s) { return s > 1; });
}

// The bodies' points into the global arrays, checked.
void Coupler::gather(std::span<const BodyView> bodies, double dt) {
  size_t points = 0, triangles = 0;
  for (const BodyView& body : bodies) points += body.x0.size(), triangles += body.triangles.size();
  x0_.resize(points), v_.resize(points), w_.resize(points), body_of_.resize(points), slot_.resize(points);
  tris_.clear(), particles_.clear(), offset_.clear();
  tris_.reserve(triangles);
  int off = 0;
  for (size_t b = 0; b < bodies.size(); ++b) {
    const BodyView& body = bodies[b];
    const std::string name = "body " + std::to_string(b);
    if (body.x1.size() != body.x0.size() || body.inv_mass.size() != body.x0.size())
      throw std::invalid_argument(name + ": x0, x1 and inv_mass must have the same length");
    offset_.push_back(off);
    const bool particles = body.triangles.empty();
    for (size_t i = 0; i < body.x0.size(); ++i) {
      if (!body.x0[i].allFinite() || !body.x1[i].allFinite())
        throw std::invalid_argument(name + ": position " + std::to_string(i) + " is not finite");
      if (!(body.inv_mass[i] >= 0) || !std::isfinite(body.inv_mass[i]))
        throw std::invalid_argument(name + ": inverse mass " + std::to_string(i) + " must be >= 0");
      const size_t g = off + i;
      x0_[g] = body.x0[i];
      v_[g] = (body.x1[i] - body.x0[i]) / dt;
      w_[g] = body.inv_mass[i];
      body_of_[g] = static_cast<int>(b);
      slot_[g] = particles ? static_cast<int>(particles_.size() + i) : -1;
    }
    for (const Tri& t : body.triangles) {
      for (int i : t)
        if (i < 0 || i >= static_cast<int>(body.x0.size()))
          throw std::invalid_argument(name + ": triangle index " + std::to_string(i) + " out of range");
      tris_.push_back({t[0] + off, t[1] + off, t[2] + off});
    }
    if (particles)
      for (size_t i = 0; i < body.x0.size(); ++i) particles_.push_back(off + static_cast<int>(i));
    off += static_cast<int>(body.x0.size());
  }
}

CouplingResult Coupler::couple(std::span<const BodyView> bodies, double dt) {
  if (!(dt > 0) || !std::isfinite(dt)) throw std::invalid_argument("window length dt must be positive");
  CouplingResult result;
  CouplingStats& stats = result.stats;
  current_dt_ = dt;
  external_impulse_ = Vec3::Zero();
  kinematic_work_ = 0;

  auto t0 = Clock::now();
  gather(bodies, dt);
  v_in_ = v_;
  if (params_.report_reactions) reaction_.assign(x0_.size(), Vec3::Zero());
  changed_in_pass_.assign(x0_.size(), 0);
  moved_in_.assign(x0_.size(), 0);
  epoch_ = 0;
  pass_ = 0;

  broad_phase(dt);
  stats.broad_phases = 1;
  stats.candidate_pairs = static_cast<long>(pairs_.size());
  stats.seconds.broadphase = since(t0);

  t0 = Clock::now();
  repulsion(dt, stats);
  stats.seconds.repulsion = since(t0) - stats.seconds.friction;

  if (params_.ccd != CcdMode::off) {
    // Broad phases redone inside the CCD passes and the fail-safe count as broad phase, not twice.
    double broadphase_before = stats.seconds.broadphase;
    t0 = Clock::now();
    bool hits = true;
    while (hits && stats.ccd_passes < params_.ccd_passes) {
      hits = ccd_pass(dt, stats);
      ++stats.ccd_passes;
    }
    stats.seconds.ccd = since(t0) - (stats.seconds.broadphase - broadphase_before);
    if (hits) {
      broadphase_before = stats.seconds.broadphase;
      t0 = Clock::now();
      failsafe(dt, stats);
      stats.seconds.failsafe = since(t0) - (stats.seconds.broadphase - broadphase_before);
    }
  }

  // Statistics over the contacts, then the sparse corrections.
  double dp_abs = 0;
  Vec3 dp = Vec3::Zero();
  for (size_t i = 0; i < v_.size(); ++i) {
    if (!(w_[i] > 0)) continue;
    const Vec3 d = (v_[i] - v_in_[i]) / w_[i];
    dp += d;
    dp_abs += d.norm();
  }
  stats.kinematic_work = kinematic_work_;
  stats.momentum_error = dp_abs > 0 ? (dp - external_impulse_).norm() / dp_abs : 0.0;
  stats.min_distance = std::numeric_limits<double>::infinity();
  for (const Contact& c : contacts_) {
    if (!c.active) continue;
    const Tri& t = tris_[c.tri];
    auto end = [&](int i) -> Vec3 { return x0_[i] + dt * v_[i]; };
    stats.min_distance =
        std::min(stats.min_distance,
                 closest_point_on_triangle(end(c.particle), end(t[0]), end(t[1]), end(t[2])).distance);
    auto tangential_speed = [&](const std::vector<Vec3>& v) {
      const Vec3 vr = v[c.particle] - (c.b[0] * v[t[0]] + c.b[1] * v[t[1]] + c.b[2] * v[t[2]]);
      return (vr - vr.dot(c.n) * c.n).norm();
    };
    stats.tangential_before += tangential_speed(v_in_);
    stats.tangential_after += tangential_speed(v_);
  }

  if (params_.report_contacts)
    for (const Contact& c : contacts_) {
      const Tri& t = tris_[c.tri];
      const int mb = body_of_[t[0]], pb = body_of_[c.particle];
      result.contacts.push_back({pb, c.particle - offset_[pb], mb,
                                 Tri{t[0] - offset_[mb], t[1] - offset_[mb], t[2] - offset_[mb]}, c.b});
    }
  result.corrections.resize(bodies.size());
  for (size_t i = 0; i < v_.size(); ++i)
    if (v_[i] != v_in_[i])
      result.corrections[body_of_[i]].push_back({static_cast<int>(i) - offset_[body_of_[i]], v_[i]});
  result.reactions.resize(bodies.size());
  if (params_.report_reactions)
    for (size_t i = 0; i < v_.size(); ++i)
      if (reaction_[i] != Vec3::Zero())
        result.reactions[body_of_[i]].push_back({static_cast<int>(i) - offset_[body_of_[i]], reaction_[i]});
  return result;
}

}  // namespace drench
