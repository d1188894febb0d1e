#include "drench/geometry/triangle_triangle.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <stdexcept>
#include <string>
#include <utility>

#include "drench/geometry/orient.hpp"

namespace drench {
namespace {

using Vec2 = Eigen::Vector2d;
using Tri3 = std::array<Vec3, 3>;
using Tri2 = std::array<Vec2, 3>;

// Drops coordinate `axis`, keeping the other two in cyclic order (y, z), (z, x), (x, y): then orient2d of
// a projected triangle is the sign of component `axis` of its normal (b - a) x (c - a).
Vec2 drop(const Vec3& p, int axis) {
  return {p[(axis + 1) % 3], p[(axis + 2) % 3]};
}

// Sign of normal component `axis` of triangle (a, b, c), exactly.
int projected_orientation(const Vec3& a, const Vec3& b, const Vec3& c, int axis) {
  return orient2d(drop(a, axis), drop(b, axis), drop(c, axis));
}

// Zero area exactly: the normal vanishes iff each of its components does.
bool is_degenerate(const Vec3& a, const Vec3& b, const Vec3& c) {
  for (int axis = 0; axis < 3; ++axis) {
    if (projected_orientation(a, b, c, axis) != 0) return false;
  }
  return true;
}

// The plane of a non-degenerate triangle, projected along an axis whose normal component is exactly
// non-zero, maps one-to-one onto the coordinate plane, so any intersection question within that plane
// has the same answer after projection. Axes are tried in order of the approximate normal's magnitude:
// the dominant one is the best conditioned (orient2d's filter decides there), and the exact sign check
// makes the choice safe even when rounding misjudges which axis dominates.
int projection_axis(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = ((b - a).cross(c - a)).cwiseAbs();
  std::array<int, 3> axes{0, 1, 2};
  std::sort(axes.begin(), axes.end(), [&](int i, int j) { return n[i] > n[j]; });
  for (int axis : axes) {
    if (projected_orientation(a, b, c, axis) != 0) return axis;
  }
  assert(false && "projection_axis needs a non-degenerate triangle");
  return 2;
}

// Projects a triangle along `axis` and orders it counterclockwise; it must not project to zero area.
Tri2 project_ccw(const Vec3& a, const Vec3& b, const Vec3& c, int axis) {
  Tri2 t{drop(a, axis), drop(b, axis), drop(c, axis)};
  const int s = orient2d(t[0], t[1], t[2]);
  assert(s != 0);
  if (s < 0) std::swap(t[1], t[2]);
  return t;
}

// Closed convex polygons are disjoint iff some edge line of one has the other strictly on its outer
// side (the origin lies outside their Minkowski difference, whose edges are parallel to theirs). For
// counterclockwise `t`, outside means strictly to the right.
template <std::size_t N>
bool outside_some_edge(const Tri2& t, const std::array<Vec2, N>& points) {
  for (int i = 0; i < 3; ++i) {
    const Vec2& e0 = t[i];
    const Vec2& e1 = t[(i + 1) % 3];
    if (std::all_of(points.begin(), points.end(), [&](const Vec2& p) { return orient2d(e0, e1, p) < 0; }))
      return true;
  }
  return false;
}

bool triangles_intersect_2d(const Tri2& t, const Tri2& s) {
  return !outside_some_edge(t, s) && !outside_some_edge(s, t);
}

// The segment is a (flat) convex polygon too: besides the triangle's edge lines, its own line may
// separate, with the whole triangle strictly on either side. For a == b that line is undefined, every
// orient2d(a, a, .) is 0, and the test reduces to point-in-triangle, as it should.
bool segment_intersects_triangle_2d(const Vec2& a, const Vec2& b, const Tri2& t) {
  if (outside_some_edge<2>(t, {a, b})) return false;
  const int s0 = orient2d(a, b, t[0]), s1 = orient2d(a, b, t[1]), s2 = orient2d(a, b, t[2]);
  if ((s0 > 0 && s1 > 0 && s2 > 0) || (s0 < 0 && s1 < 0 && s2 < 0)) return false;
  return true;
}

// Closed segments in the plane, either of which may be a point.
bool segments_intersect_2d(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const int o1 = orient2d(a, b, c), o2 = orient2d(a, b, d);
  const int o3 = orient2d(c, d, a), o4 = orient2d(c, d, b);
  if (o1 * o2 > 0 || o3 * o4 > 0) return false;  // one strictly on one side of the other's line
  if (o1 == 0 && o2 == 0 && o3 == 0 && o4 == 0) {
    // All on one line (or points): intervals on that line, which overlap iff their boxes do.
    for (int k = 0; k < 2; ++k) {
      if (std::max(a[k], b[k]) < std::min(c[k], d[k]) || std::max(c[k], d[k]) < std::min(a[k], b[k]))
        return false;
    }
  }
  return true;
}

// Closed segments in space. Coplanar point sets always have a coordinate projection that is one-to-one
// on their affine hull (a plane, a line or a point), and no projection can separate points that meet, so
// the segments meet iff all three projections do; that spares choosing the projection.
bool segments_intersect(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  if (orient3d(a, b, c, d) != 0) return false;
  for (int axis = 0; axis < 3; ++axis) {
    if (!segments_intersect_2d(drop(a, axis), drop(b, axis), drop(c, axis), drop(d, axis))) return false;
  }
  return true;
}

// Closed segment against a closed non-degenerate triangle.
bool segment_intersects_proper_triangle(const Vec3& a, const Vec3& b, const Vec3& t0, const Vec3& t1,
                                        const Vec3& t2) {
  const int sa = orient3d(t0, t1, t2, a), sb = orient3d(t0, t1, t2, b);
  if (sa * sb > 0) return false;  // strictly on one side of the plane
  if (sa == 0 && sb == 0) {
    const int axis = projection_axis(t0, t1, t2);
    return segment_intersects_triangle_2d(drop(a, axis), drop(b, axis), project_ccw(t0, t1, t2, axis));
  }
  // The segment's line crosses the plane at exactly one point X, and X lies on the segment. Each
  // orient3d(a, b, ti, tj) has the sign of X's side of edge (ti, tj) within the plane, times the fixed
  // sign of the line's direction against the normal: X is in the closed triangle iff those three signs
  // do not disagree strictly.
  const int e0 = orient3d(a, b, t0, t1), e1 = orient3d(a, b, t1, t2), e2 = orient3d(a, b, t2, t0);
  const bool some_positive = e0 > 0 || e1 > 0 || e2 > 0;
  const bool some_negative = e0 < 0 || e1 < 0 || e2 < 0;
  return !(some_positive && some_negative);
}

// Index of the vertex that is alone on its side of the other triangle's plane, and the side it is
// treated as being on: either the vertex is strictly on one side and the other two are on the other
// side or on the plane, or it lies on the plane and the other two are strictly on the same side (then it
// counts as being on the opposite one). `s` must not be all zero nor all of one strict sign.
std::pair<int, int> alone_vertex(const std::array<int, 3>& s) {
  for (int k = 0; k < 3; ++k) {
    const int o1 = s[(k + 1) % 3], o2 = s[(k + 2) % 3];
    if (s[k] > 0 && o1 <= 0 && o2 <= 0) return {k, 1};
    if (s[k] < 0 && o1 >= 0 && o2 >= 0) return {k, -1};
  }
  for (int k = 0; k < 3; ++k) {
    const int o1 = s[(k + 1) % 3], o2 = s[(k + 2) % 3];
    if (s[k] == 0 && o1 == o2) return {k, -o1};
  }
  assert(false && "alone_vertex: all signs equal");
  return {0, 1};
}

bool all_strictly_one_side(const std::array<int, 3>& s) {
  return (s[0] > 0 && s[1] > 0 && s[2] > 0) || (s[0] < 0 && s[1] < 0 && s[2] < 0);
}

// Both triangles non-degenerate; dp: sides of P's vertices of Q's plane, dq: sides of Q's vertices of P's
// plane, neither all strictly on one side.
bool proper_triangles_intersect(const Tri3& P, const Tri3& Q, const std::array<int, 3>& dp,
                                const std::array<int, 3>& dq) {
  if (dp[0] == 0 && dp[1] == 0 && dp[2] == 0) {
    const int axis = projection_axis(P[0], P[1], P[2]);
    return triangles_intersect_2d(project_ccw(P[0], P[1], P[2], axis), project_ccw(Q[0], Q[1], Q[2], axis));
  }
  // The paper's canonical form: rotate each triangle so its lone vertex comes first, and reverse the
  // other triangle when that vertex lies on the negative side, so that p1 is on the positive side of Q's
  // plane and p2 on the positive side of P's. Rotations keep a triangle's plane orientation, so dp and dq
  // stay valid for the rotated triangles; a reversal flips only the other triangle's signs.
  const auto [i, side_p] = alone_vertex(dp);
  const auto [j, side_q] = alone_vertex(dq);
  const Vec3& p1 = P[i];
  const Vec3& q1 = P[(i + (side_q > 0 ? 1 : 2)) % 3];
  const Vec3& r1 = P[(i + (side_q > 0 ? 2 : 1)) % 3];
  const Vec3& p2 = Q[j];
  const Vec3& q2 = Q[(j + (side_p > 0 ? 1 : 2)) % 3];
  const Vec3& r2 = Q[(j + (side_p > 0 ? 2 : 1)) % 3];
  // Both triangles now meet the line L where the planes cross, each in an interval; the intervals overlap
  // iff neither ends before the other begins, which is what these two orientations say.
  return orient3d(p1, q1, p2, q2) <= 0 && orient3d(p1, r1, r2, p2) <= 0;
}

void check_indices(const std::vector<Vec3>& v, const std::vector<Tri>& t, const char* mesh) {
  for (std::size_t k = 0; k < t.size(); ++k) {
    for (int index : t[k]) {
      if (index < 0 || static_cast<std::size_t>(index) >= v.size()) {
        throw std::out_of_range("count_intersecting_pairs: triangle " + std::to_string(k) + " of mesh " +
                                mesh + " refers to vertex " + std::to_string(index) + ", but the mesh has " +
                                std::to_string(v.size()) + " vertices");
      }
    }
  }
}

std::vector<Aabb> triangle_boxes(const std::vector<Vec3>& v, const std::vector<Tri>& t) {
  std::vector<Aabb> boxes(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) {
    for (int index : t[k]) boxes[k].add(v[index]);
  }
  return boxes;
}

}  // namespace

bool segment_intersects_triangle(const Vec3& a, const Vec3& b, const Vec3& t0, const Vec3& t1,
                                 const Vec3& t2) {
  if (!is_degenerate(t0, t1, t2)) return segment_intersects_proper_triangle(a, b, t0, t1, t2);
  // A zero-area triangle is the union of its edges.
  return segments_intersect(a, b, t0, t1) || segments_intersect(a, b, t1, t2) ||
         segments_intersect(a, b, t2, t0);
}

bool triangles_intersect(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& q0, const Vec3& q1,
                         const Vec3& q2) {
  // The plane tests come first because they reject most pairs, and they are valid for degenerate input
  // too: a strict sign needs a non-degenerate plane, and a degenerate triangle gives only zeros.
  const std::array<int, 3> dp{orient3d(q0, q1, q2, p0), orient3d(q0, q1, q2, p1), orient3d(q0, q1, q2, p2)};
  if (all_strictly_one_side(dp)) return false;
  const std::array<int, 3> dq{orient3d(p0, p1, p2, q0), orient3d(p0, p1, p2, q1), orient3d(p0, p1, p2, q2)};
  if (all_strictly_one_side(dq)) return false;

  if (is_degenerate(p0, p1, p2)) {
    return segment_intersects_triangle(p0, p1, q0, q1, q2) ||
           segment_intersects_triangle(p1, p2, q0, q1, q2) || segment_intersects_triangle(p2, p0, q0, q1, q2);
  }
  if (is_degenerate(q0, q1, q2)) {
    return segment_intersects_proper_triangle(q0, q1, p0, p1, p2) ||
           segment_intersects_proper_triangle(q1, q2, p0, p1, p2) ||
           segment_intersects_proper_triangle(q2, q0, p0, p1, p2);
  }
  return proper_triangles_intersect({p0, p1, p2}, {q0, q1, q2}, dp, dq);
}

std::size_t count_intersecting_pairs(const std::vector<Vec3>& va, const std::vector<Tri>& ta,
                                     const std::vector<Vec3>& vb, const std::vector<Tri>& tb) {
  check_indices(va, ta, "A");
  check_indices(vb, tb, "B");
  const std::vector<Aabb> boxes_a = triangle_boxes(va, ta);
  const std::vector<Aabb> boxes_b = triangle_boxes(vb, tb);
  if (boxes_a.empty() || boxes_b.empty()) return 0;

  // Sweep along the longest extent: the fewer boxes straddle a sweep position at once, the fewer
  // candidates each box meets.
  Aabb all;
  for (const auto* boxes : {&boxes_a, &boxes_b}) {
    for (const Aabb& box : *boxes) {
      all.add(box.lo);
      all.add(box.hi);
    }
  }
  int axis = 0;
  (all.hi - all.lo).maxCoeff(&axis);

  struct Start {
    double lo;
    int index;
    bool in_a;
  };
  std::vector<Start> starts;
  starts.reserve(boxes_a.size() + boxes_b.size());
  for (std::size_t k = 0; k < boxes_a.size(); ++k)
    starts.push_back({boxes_a[k].lo[axis], static_cast<int>(k), true});
  for (std::size_t k = 0; k < boxes_b.size(); ++k)
    starts.push_back({boxes_b[k].lo[axis], static_cast<int>(k), false});
  std::sort(starts.begin(), starts.end(), [](const Start& x, const Start& y) { return x.lo < y.lo; });

  // Each pair is examined once, when the later-starting box of the two arrives and finds the other in
  // the opposite mesh's active list.
  std::vector<int> active_a, active_b;
  std::size_t count = 0;
  for (const Start& s : starts) {
    std::vector<int>& others = s.in_a ? active_b : active_a;
    const std::vector<Aabb>& other_boxes = s.in_a ? boxes_b : boxes_a;
    // A box that ends before this one starts ends before every later one starts, too.
    std::erase_if(others, [&](int k) { return other_boxes[k].hi[axis] < s.lo; });
    const Aabb& box = s.in_a ? boxes_a[s.index] : boxes_b[s.index];
    for (int k : others) {
      if (!box.overlaps(other_boxes[k])) continue;
      const Tri& a = s.in_a ? ta[s.index] : ta[k];
      const Tri& b = s.in_a ? tb[k] : tb[s.index];
      if (triangles_intersect(va[a[0]], va[a[1]], va[a[2]], vb[b[0]], vb[b[1]], vb[b[2]])) ++count;
    }
    (s.in_a ? active_a : active_b).push_back(s.index);
  }
  return count;
}

}  // namespace drench
