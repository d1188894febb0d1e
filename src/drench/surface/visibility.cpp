#include "drench/surface/visibility.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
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
  planes_.reserve(triangles.size());
  corners_.reserve(triangles.size());
  edges_.reserve(triangles.size());
  magnitude_.reserve(triangles.size());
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
    corners_.push_back({a, b, c});
    edges_.push_back({Line{b - a, a.cross(b)}, Line{c - b, b.cross(c)}, Line{a - c, c.cross(a)}});
    magnitude_.push_back(
        std::max({a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff(), c.cwiseAbs().maxCoeff()}));
    scale_ = std::max(scale_, magnitude_.back());
  }
  hash_.build(boxes_, cell_size);
  build_neighbours();
}

void ClothVisibility::build_neighbours() {
  // Edges 3 f + e grouped by their smaller vertex (a counting sort): an edge's other triangle is among the
  // few edges of that vertex, the one with the same larger vertex.
  const uint32_t edges = uint32_t(3 * triangles_.size());
  std::vector<uint32_t> low(edges), high(edges);
  for (uint32_t e = 0; e < edges; ++e) {
    const Tri& t = triangles_[e / 3];
    const uint32_t a = uint32_t(t[e % 3]), b = uint32_t(t[(e % 3 + 1) % 3]);
    low[e] = std::min(a, b);
    high[e] = std::max(a, b);
  }
  std::vector<uint32_t> start(vertices_.size() + 1, 0), of(edges);
  for (uint32_t e = 0; e < edges; ++e) ++start[low[e] + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  for (uint32_t e = 0; e < edges; ++e) of[fill[low[e]]++] = e;
  neighbour_.assign(edges, NodeView::kNone);
  for (std::size_t v = 0; v + 1 < start.size(); ++v)
    for (uint32_t i = start[v]; i < start[v + 1]; ++i) {
      uint32_t other = NodeView::kNone, shared = 0;
      for (uint32_t j = start[v]; j < start[v + 1]; ++j)
        if (j != i && high[of[j]] == high[of[i]]) {
          other = of[j] / 3;
          ++shared;
        }
      if (shared == 1) neighbour_[of[i]] = other;
    }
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

void ClothVisibility::row_view(double x0, double x1, double y, double z, double R,
                               std::span<const uint32_t> from, RowView& row) const {
  row.y = y;
  row.z = z;
  row.R = R;
  // Room for all of `from`, written in place: four push_backs per triangle (each checking and moving its
  // vector's end) cost more than the rest of the loop. Grown only, never shrunk, as the node views.
  if (row.triangles.size() < from.size()) {
    row.triangles.resize(from.size());
    row.lo_x.resize(from.size());
    row.hi_x.resize(from.size());
    row.yz2.resize(from.size());
  }
  // The bounds Aabb::inflate gives a node's box: in y and z the same for every node of the row.
  const Aabb box{Vec3(x0 - R, y - R, z - R), Vec3(x1 + R, y + R, z + R)};
  std::size_t n = 0;
  for (uint32_t f : from) {
    const Aabb& b = boxes_[f];
    // overlap(b, box) with y first: `from` is cut to the row's plane (its x and z within a hair of the
    // row's), so y is what mostly decides.
    if (!(b.lo[1] <= box.hi[1] && box.lo[1] <= b.hi[1] && overlap(b, box))) continue;
    const double dy = std::max({b.lo[1] - y, y - b.hi[1], 0.0}),
                 dz = std::max({b.lo[2] - z, z - b.hi[2], 0.0});
    row.triangles[n] = f;
    row.lo_x[n] = b.lo[0];
    row.hi_x[n] = b.hi[0];
    row.yz2[n++] = dy * dy + dz * dz;
  }
  row.count = n;
}

bool ClothVisibility::view(double x, const RowView& row, double keep, NodeView& v) const {
  const double R = row.R;
  v.node = Vec3(x, row.y, row.z);
  v.reach = Aabb{Vec3(x - R, row.y - R, row.z - R), Vec3(x + R, row.y + R, row.z + R)};
  // Room for every triangle of the row, never shrunk (resizing down and up again would clear it each time).
  if (v.triangles.size() < row.count) {
    v.triangles.resize(row.count);
    v.bound2.resize(row.count);
  }
  v.last_hit = NodeView::kNone;
  // The row's triangles already meet the node's box in y and z: x decides whether one is a candidate.
  const double lo = v.reach.lo[0], hi = v.reach.hi[0], keep2 = keep * keep * (1 + 1e-6) + 1e-24;
  bool any = false;
  std::size_t kept = 0, nearest = 0;
  for (std::size_t k = 0; k < row.count; ++k) {
    if (!(row.lo_x[k] <= hi && lo <= row.hi_x[k])) continue;
    any = true;
    const double dx = std::max({row.lo_x[k] - x, x - row.hi_x[k], 0.0}), b2 = dx * dx + row.yz2[k];
    if (b2 > keep2) continue;
    if (kept > 0 && b2 < v.bound2[nearest]) nearest = kept;
    v.triangles[kept] = row.triangles[k];
    v.bound2[kept++] = b2;
  }
  v.count = kept;
  v.nearest = kept == 0 ? NodeView::kNone : v.triangles[nearest];
  // No slab until slab(): nothing is seen without a test.
  v.above = std::numeric_limits<double>::infinity();
  v.below = -std::numeric_limits<double>::infinity();
  return any;
}

void ClothVisibility::slab(NodeView& v) const {
  constexpr double inf = std::numeric_limits<double>::infinity();
  v.above = inf;
  v.below = -inf;
  if (v.count == 0) return;
  // Across the nearest triangle's plane: where the cloth within reach is about flat, the slab is thin.
  const Vec3& normal = planes_[v.nearest].normal;
  const double length = normal.norm();
  if (!(length > 0)) return;
  v.axis = normal / length;
  // The candidates' vertices projected on the axis: a triangle lies within its vertices' span. (Their
  // boxes' span is as thick as the cloth is tilted against the axes, and most particles resting on a
  // tilted cloth fell inside it.)
  double lo = inf, hi = -inf;
  for (uint32_t f : v.kept()) {
    for (const Vec3& x : corners_[f]) {
      const double t = v.axis.dot(x);
      lo = std::min(lo, t);
      hi = std::max(hi, t);
    }
  }
  // Far above the rounding of a dot product of coordinates this large.
  const double margin = 1e-12 * (1 + scale_ + v.node.cwiseAbs().maxCoeff());
  v.level = v.axis.dot(v.node);
  v.bottom = lo - margin;
  v.top = hi + margin;
  v.slack = 1e3 * margin;
  if (v.level > hi + 2 * margin) v.above = v.top;
  if (v.level < lo - 2 * margin) v.below = v.bottom;
}

Aabb ClothVisibility::crossing(const NodeView& v, const Vec3& particle, double tp) const {
  if (std::isinf(v.above) && std::isinf(v.below)) return swept_box(v.node, particle);
  // Along the segment axis . x = level + s (tp - level): the part within the slab grown by the slack, s in
  // [s0, s1]. The node lies outside the slab and the particle not on its side, so tp != level.
  const double ta = v.level, m = v.slack, top = v.top + m, bottom = v.bottom - m;
  double s0, s1 = 1;
  if (ta > v.above) {
    s0 = (ta - top) / (ta - tp);
    if (tp < bottom) s1 = (ta - bottom) / (ta - tp);
  } else {
    s0 = (bottom - ta) / (tp - ta);
    if (tp > top) s1 = (top - ta) / (tp - ta);
  }
  const Vec3 d = particle - v.node;
  Aabb box;
  box.add(v.node + std::max(0.0, s0) * d);
  box.add(v.node + std::min(1.0, s1) * d);
  box.inflate(m);  // the rounding of the two ends
  return box;
}

uint32_t ClothVisibility::walk(const NodeView& v, const Vec3& particle, uint32_t f) const {
  // orient3d(node, particle, ti, tj) over the edges, as in certain_answer, from the lines' Plücker
  // coordinates: u . (ti x tj) + (tj - ti) . (node x particle). Their sum is u . n: where the segment's line
  // passes through the triangle all three have its sign, else it passes outside the edges of the other
  // sign (the most so is crossed). Only a guide: the triangle it ends on is tested as hides() does.
  const Vec3 u = particle - v.node, w = v.node.cross(particle);
  const double m = std::max(v.node.cwiseAbs().maxCoeff(), particle.cwiseAbs().maxCoeff());
  for (int step = 0; step < 8 && f != NodeView::kNone; ++step) {
    const auto& l = edges_[f];
    double e[3] = {u.dot(l[0].moment) + w.dot(l[0].direction), u.dot(l[1].moment) + w.dot(l[1].direction),
                   u.dot(l[2].moment) + w.dot(l[2].direction)};
    if (e[0] + e[1] + e[2] < 0)
      for (double& x : e) x = -x;
    const int edge = int(std::min_element(e, e + 3) - e);
    if (!(e[edge] < 0)) {
      if (!overlap(boxes_[f], v.reach)) return NodeView::kNone;
      const Plane& pl = planes_[f];
      const double sn = pl.normal.dot(v.node - pl.origin), sp = pl.normal.dot(particle - pl.origin);
      // The rounding of each e (sums of products of three coordinates, those of the node and the particle
      // at most m, the triangle's at most s) is below 1e-14 m s (s + m): far above it, the line certainly
      // passes inside the triangle, and with the ends certainly on both sides of its plane the segment
      // meets it. Else the exact test decides.
      const double s = magnitude_[f], tol = 1e-11 * m * s * (s + m);
      const bool inside = e[0] > tol && e[1] > tol && e[2] > tol;
      const bool crosses =
          (sn > pl.tolerance && sp < -pl.tolerance) || (sn < -pl.tolerance && sp > pl.tolerance);
      return (inside && crosses) || hides(f, sn, v.node, particle) ? f : NodeView::kNone;
    }
    f = neighbour_[3 * f + uint32_t(edge)];
  }
  return NodeView::kNone;
}

bool ClothVisibility::occluded_past(NodeView& v, const Vec3& particle, double tp, uint32_t& hint) const {
  if (v.count == 0) return false;
  // A particle behind the cloth is mostly hidden from the next node of a row by the same triangle or one
  // next to it, and neighbouring particles too: a short walk from there finds most hiding triangles.
  const uint32_t start = hint != NodeView::kNone         ? hint
                         : v.last_hit != NodeView::kNone ? v.last_hit
                                                         : v.nearest;
  const uint32_t found = walk(v, particle, start);
  if (found != NodeView::kNone) {
    v.last_hit = hint = found;
    return true;
  }
  // A kept candidate that meets the segment lies in the slab, so it meets the segment's part there (and no
  // other candidate can meet it).
  const Aabb part = crossing(v, particle, tp);
  for (uint32_t f : v.kept()) {
    if (overlap(boxes_[f], part) &&
        hides(f, planes_[f].normal.dot(v.node - planes_[f].origin), v.node, particle)) {
      v.last_hit = hint = f;
      return true;
    }
  }
  return false;
}

bool ClothVisibility::within(const NodeView& v, double delta) const {
  const double reach2 = delta * delta * (1 + 1e-6);
  for (std::size_t k = 0; k < v.count; ++k) {
    if (v.bound2[k] > reach2) continue;
    const auto& t = corners_[v.triangles[k]];
    if (closest_point_on_triangle(v.node, t[0], t[1], t[2]).distance <= delta) return true;
  }
  return false;
}

bool ClothVisibility::hides(uint32_t f, double sn, const Vec3& node, const Vec3& particle) const {
  // Cheap and conservative first: both ends certainly on one side of the triangle's plane.
  const Plane& pl = planes_[f];
  const double sp = pl.normal.dot(particle - pl.origin);
  if ((sn > pl.tolerance && sp > pl.tolerance) || (sn < -pl.tolerance && sp < -pl.tolerance)) return false;
  const auto& t = corners_[f];
  const int certain = certain_answer(node, particle, t[0], t[1], t[2]);
  if (certain < 0) return false;
  const bool crosses = (sn > pl.tolerance && sp < -pl.tolerance) || (sn < -pl.tolerance && sp > pl.tolerance);
  if (certain > 0 && crosses) return true;
  return segment_intersects_triangle(node, particle, t[0], t[1], t[2]);
}

bool ClothVisibility::occluded(const Vec3& node, const Vec3& particle,
                               std::span<const uint32_t> candidates) const {
  const Aabb seg = swept_box(node, particle);
  for (uint32_t f : candidates)
    if (boxes_[f].overlaps(seg) && hides(f, planes_[f].normal.dot(node - planes_[f].origin), node, particle))
      return true;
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
