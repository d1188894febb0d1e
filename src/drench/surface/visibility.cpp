#include "drench/surface/visibility.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "drench/geometry/point_triangle_distance.hpp"
#include "drench/geometry/triangle_triangle.hpp"

namespace drench {
namespace {

// Where the segment's line passes the triangle, from the signs of det(b - a, ti - a, tj - a) over the three
// edges (the exact test's orient3d(a, b, ti, tj) in floating point), each taken only when far beyond its
// rounding error: signs that disagree put the line outside an edge; all alike put it inside the triangle.
// -1: certainly misses, +1: certainly hits (given that a and b are certainly on opposite sides of the
// plane), 0: too close to call.
int certain_answer(const Vec3& a, const Vec3& b, const Vec3& t0, const Vec3& t1, const Vec3& t2) {
  const Vec3 u = b - a, v0 = t0 - a, v1 = t1 - a, v2 = t2 - a;
  const double nu = u.norm(), n0 = v0.norm(), n1 = v1.norm(), n2 = v2.norm();
  const double e0 = u.dot(v0.cross(v1)), e1 = u.dot(v1.cross(v2)), e2 = u.dot(v2.cross(v0));
  const double tol0 = 1e-10 * nu * n0 * n1, tol1 = 1e-10 * nu * n1 * n2, tol2 = 1e-10 * nu * n2 * n0;
  const bool pos = e0 > tol0 || e1 > tol1 || e2 > tol2;
  const bool neg = e0 < -tol0 || e1 < -tol1 || e2 < -tol2;
  if (pos && neg) return -1;
  const bool all_pos = e0 > tol0 && e1 > tol1 && e2 > tol2, all_neg = e0 < -tol0 && e1 < -tol1 && e2 < -tol2;
  return all_pos || all_neg ? +1 : 0;
}

}  // namespace

ClothVisibility::ClothVisibility(std::span<const Vec3> vertices, std::span<const Tri> triangles,
                                 double cell_size)
    : vertices_(vertices), triangles_(triangles) {
  boxes_.reserve(triangles.size());
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    Aabb box;
    for (int v : triangles[f]) {
      if (v < 0 || std::size_t(v) >= vertices.size())
        throw std::out_of_range("cloth triangle " + std::to_string(f) + " has vertex index " +
                                std::to_string(v) + " outside [0, " + std::to_string(vertices.size()) + ")");
      box.add(vertices[std::size_t(v)]);
    }
    boxes_.push_back(box);
    const Vec3 &a = vertices[std::size_t(triangles[f][0])], &b = vertices[std::size_t(triangles[f][1])],
               &c = vertices[std::size_t(triangles[f][2])];
    const Vec3 n = (b - a).cross(c - a);
    // Rounding of n . (x - a) is a few ulps of |n| |x - a|; 1e-9 leaves a margin of a million for any x
    // within a few cells (the reach of a query) of the triangle.
    const double reach = 4 * cell_size + (box.hi - box.lo).norm();
    planes_.push_back({n, a, 1e-9 * n.norm() * reach});
  }
  hash_.build(boxes_, cell_size);
}

void ClothVisibility::near(const Aabb& box, std::vector<uint32_t>& out) const {
  out.clear();
  if (triangles_.empty()) return;
  hash_.query(box, [&](uint32_t id) { out.push_back(id); });
}

namespace {
// Aabb::overlaps, axis by axis with an early exit: most boxes of a row's list miss a node's box along x.
bool overlap(const Aabb& a, const Aabb& b) {
  return a.lo[0] <= b.hi[0] && b.lo[0] <= a.hi[0] && a.lo[1] <= b.hi[1] && b.lo[1] <= a.hi[1] &&
         a.lo[2] <= b.hi[2] && b.lo[2] <= a.hi[2];
}
}  // namespace

void ClothVisibility::near(const Aabb& box, std::span<const uint32_t> from,
                           std::vector<uint32_t>& out) const {
  out.clear();
  for (uint32_t f : from)
    if (overlap(boxes_[f], box)) out.push_back(f);
}

void ClothVisibility::view(const Vec3& x, std::span<const uint32_t> candidates, NodeView& v) const {
  v.node = x;
  v.triangles.assign(candidates.begin(), candidates.end());
  v.bound2.resize(candidates.size());
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const Aabb& b = boxes_[candidates[k]];
    const Vec3 out = (b.lo - x).cwiseMax(x - b.hi).cwiseMax(0.0);
    v.bound2[k] = out.squaredNorm();
  }
  v.last_hit = 0;
  set_slab(v);
}

void ClothVisibility::set_slab(NodeView& v) const {
  constexpr double inf = std::numeric_limits<double>::infinity();
  v.above = inf;
  v.below = -inf;
  if (v.triangles.empty()) return;
  // Across the nearest triangle's plane: where the cloth within reach is about flat, the slab is thin.
  const std::size_t nearest =
      std::size_t(std::min_element(v.bound2.begin(), v.bound2.end()) - v.bound2.begin());
  const Vec3& normal = planes_[v.triangles[nearest]].normal;
  const double length = normal.norm();
  if (!(length > 0)) return;
  v.axis = normal / length;
  // The candidates' vertices projected on the axis: a triangle lies within its vertices' span. (Their
  // boxes' span is as thick as the cloth is tilted against the axes, and most particles resting on a
  // tilted cloth fell inside it.)
  double lo = inf, hi = -inf, scale = 0;
  for (uint32_t f : v.triangles) {
    for (int i : triangles_[f]) {
      const Vec3& x = vertices_[std::size_t(i)];
      const double t = v.axis.dot(x);
      lo = std::min(lo, t);
      hi = std::max(hi, t);
      scale = std::max(scale, x.cwiseAbs().maxCoeff());
    }
  }
  // Far above the rounding of a dot product of coordinates this large.
  const double margin = 1e-12 * (1 + scale + v.node.cwiseAbs().maxCoeff());
  const double t = v.axis.dot(v.node);
  if (t > hi + 2 * margin) v.above = hi + margin;
  if (t < lo - 2 * margin) v.below = lo - margin;
}

bool ClothVisibility::occluded(NodeView& v, const Vec3& particle, double d2) const {
  // The segment stays on the node's side of the slab that holds every candidate.
  if (v.axis.dot(particle) > v.above || v.axis.dot(particle) < v.below) return false;
  // A margin far above the rounding of either squared distance: the cut never drops a triangle that hides.
  const double reach2 = d2 * (1 + 1e-6) + 1e-24;
  const Aabb seg = swept_box(v.node, particle);
  auto hit = [&](std::size_t k) {
    const uint32_t f = v.triangles[k];
    // What is left is mostly segments across the cloth: the box test rejects more than the plane test.
    if (v.bound2[k] > reach2 || !overlap(boxes_[f], seg)) return false;
    return hides(f, planes_[f].normal.dot(v.node - planes_[f].origin), v.node, particle, seg);
  };
  // Neighbouring particles behind the cloth are mostly hidden by the same triangle, or by one next to it:
  // try it first, then outwards from it (candidates are in mesh order, which keeps neighbours close).
  const std::size_t n = v.triangles.size(), start = v.last_hit < n ? v.last_hit : 0;
  if (n == 0) return false;
  if (hit(start)) return true;
  for (std::size_t d = 1; d <= std::max(start, n - 1 - start); ++d) {
    if (start + d < n && hit(start + d)) {
      v.last_hit = start + d;
      return true;
    }
    if (d <= start && hit(start - d)) {
      v.last_hit = start - d;
      return true;
    }
  }
  return false;
}

bool ClothVisibility::within(const NodeView& v, double delta) const {
  const double reach2 = delta * delta * (1 + 1e-6);
  for (std::size_t k = 0; k < v.triangles.size(); ++k) {
    if (v.bound2[k] > reach2) continue;
    const Tri& t = triangles_[v.triangles[k]];
    if (closest_point_on_triangle(v.node, vertices_[std::size_t(t[0])], vertices_[std::size_t(t[1])],
                                  vertices_[std::size_t(t[2])])
            .distance <= delta)
      return true;
  }
  return false;
}

bool ClothVisibility::hides(uint32_t f, double sn, const Vec3& node, const Vec3& particle,
                            const Aabb& seg) const {
  // Cheap and conservative first: both ends certainly on one side of the triangle's plane.
  const Plane& pl = planes_[f];
  const double sp = pl.normal.dot(particle - pl.origin);
  if ((sn > pl.tolerance && sp > pl.tolerance) || (sn < -pl.tolerance && sp < -pl.tolerance)) return false;
  if (!boxes_[f].overlaps(seg)) return false;
  const Tri& t = triangles_[f];
  const int certain = certain_answer(node, particle, vertices_[std::size_t(t[0])],
                                     vertices_[std::size_t(t[1])], vertices_[std::size_t(t[2])]);
  if (certain < 0) return false;
  const bool crosses = (sn > pl.tolerance && sp < -pl.tolerance) || (sn < -pl.tolerance && sp > pl.tolerance);
  if (certain > 0 && crosses) return true;
  return segment_intersects_triangle(node, particle, vertices_[std::size_t(t[0])],
                                     vertices_[std::size_t(t[1])], vertices_[std::size_t(t[2])]);
}

bool ClothVisibility::occluded(const Vec3& node, const Vec3& particle,
                               std::span<const uint32_t> candidates) const {
  const Aabb seg = swept_box(node, particle);
  for (uint32_t f : candidates)
    if (hides(f, planes_[f].normal.dot(node - planes_[f].origin), node, particle, seg)) return true;
  return false;
}

double ClothVisibility::distance(const Vec3& x, std::span<const uint32_t> candidates) const {
  double d = std::numeric_limits<double>::infinity();
  for (uint32_t f : candidates) {
    const Tri& t = triangles_[f];
    d = std::min(d, closest_point_on_triangle(x, vertices_[std::size_t(t[0])], vertices_[std::size_t(t[1])],
                                              vertices_[std::size_t(t[2])])
                        .distance);
  }
  return d;
}

bool ClothVisibility::intersects(const Vec3& a, const Vec3& b, const Vec3& c,
                                 std::span<const uint32_t> candidates) const {
  Aabb box;
  box.add(a);
  box.add(b);
  box.add(c);
  for (uint32_t f : candidates) {
    if (!boxes_[f].overlaps(box)) continue;
    const Tri& t = triangles_[f];
    if (triangles_intersect(a, b, c, vertices_[std::size_t(t[0])], vertices_[std::size_t(t[1])],
                            vertices_[std::size_t(t[2])]))
      return true;
  }
  return false;
}

}  // namespace drench
